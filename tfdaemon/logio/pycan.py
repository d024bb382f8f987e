"""Vector ``.asc`` / ``.blf``, PEAK ``.trc`` and python-can ``.csv``, through python-can.

python-can's readers (4.6) are wrapped so that they behave like the candump
parser: every line is a frame or a counted skip, and nothing raises a bare
traceback.

``open_log`` reads ``.trc`` with :func:`tfdaemon.logio.trc.iter_trc`, which is
faster and gives exactly what ``iter_text("trc", ...)`` here gives (the tests
compare the two). The TRC path here is its reference, and the lines iter_trc
does not parse itself still go through the pieces it uses (python-can's
``TRCReader._parse_line``, :func:`_classify_trc`, :func:`_to_frame`).

* Text formats (ASC, TRC, CSV) are fed through :class:`_LineFeed`, which
  numbers lines and sees each line python-can reads. A line python-can reads
  without yielding a frame is classified (blank, comment, header/event line,
  or a frame line python-can could not read). When python-can *raises* on a
  line, the line is a counted skip (``strict=False``) and a fresh reader
  carrying the old one's state goes on from the next line; with
  ``strict=True`` it is a :class:`~tfdaemon.errors.LogFormatError`
  ``"file:line: ..."``.
* BLF is binary and compressed in containers: python-can cannot resume
  inside one, so a reader error is always a ``LogFormatError`` naming the
  record and byte offset. A file shorter than its header says (copied while
  being written) is a ``truncated`` skip at the end, or an error if strict.

Time and channel semantics (what ``LogFrame.t_s`` and ``.channel`` are):

* ASC stores times relative to the measurement start ("Begin Triggerblock"),
  whose absolute date has only millisecond precision and no time zone.
  Files written by :func:`write_asc` carry the first frame's exact absolute
  time in a comment ``// tfdaemon-logio t0=<float>``; for them ``t_s`` is
  absolute (the same as the .log and .blf of the same frames, within 1 us).
  For other ASC files ``t_s`` is seconds since the measurement start.
* BLF stores nanoseconds relative to a header start time that python-can
  truncates to the millisecond, and drops entirely before 1990 (timestamps
  since boot, as in the RAV4 log). :func:`write_blf` records the exact start
  in the header's reserved bytes (offset 128: ``b"tfdlogio"`` + float64);
  with it ``t_s`` is absolute. Other BLF files: python-can's timestamp
  (absolute if the header has a date after 1990, else since the start).
* TRC: python-can's timestamp ($STARTTIME + offset; v1.0: since start).
  CSV: the timestamp column as written.
* The writers store ``t_s`` rounded to the microsecond, as candump does, so
  the same frames written as .log, .asc and .blf read back with the same
  ``t_s``: the microsecond-rounded time, to float precision (the three agree
  within 1e-9 s for times since boot, within one float step, 0.24 us, at Unix
  epoch magnitude).
* ASC and BLF number channels from 1 and python-can maps them to 0-based
  integers: ASC/BLF channel N is ``"can<N-1>"``. TRC numbers buses from 1
  and python-can does not subtract one: TRC bus N is also ``"can<N-1>"``.
  CSV has no channel column: every frame is ``"can0"``. Hence the ASC/BLF
  writers accept only channel names ``can<k>`` (and write channel k+1).
* python-can's ASC reader calls an empty CAN FD frame a remote frame; CAN FD
  has no remote frames, so it is read as the empty FD data frame it is.
* When python-can fails the same way on 100 lines in a row with no frame
  between (a reader-wide problem, e.g. a TRC 2.x header without
  ``$COLUMNS``), reading stops with a ``LogFormatError``.
* ASC error frames carry no error class or data; :func:`write_asc` records
  them in a comment ``// tfdaemon-logio errorframe id=<hex> data=<hex>`` on
  the line before, which the reader restores. Foreign ASC error frames have
  class 0 and no data.
"""

from __future__ import annotations

import math
import re
import struct
import zlib
from collections.abc import Callable, Collection, Iterable, Iterator
from typing import IO, Any, BinaryIO, TextIO, cast

from tfdaemon.errors import LogFormatError
from tfdaemon.logio.frame import (
    BAD_ID,
    BAD_LENGTH,
    BAD_SYNTAX,
    BAD_TIMESTAMP,
    BLANK,
    CAN_EFF_MASK,
    CAN_ERR_MASK,
    CAN_SFF_MASK,
    COMMENT,
    FD_LENGTHS,
    NON_FRAME,
    OTHER_CHANNEL,
    TRUNCATED,
    LogFrame,
    LogStats,
    OnSkip,
    Skip,
    SkipCounter,
    channel_set,
    check_frame,
)

__all__ = ["BLF_META_MAGIC", "BLF_META_OFFSET", "iter_blf", "iter_text", "write_asc", "write_blf"]

META = "// tfdaemon-logio "
BLF_META_OFFSET = 128
BLF_META_MAGIC = b"tfdlogio"
_BLF_META = struct.Struct("<8sd")
_BLF_HEADER_SIZE = 144
_ASC_FRAME_LIKE = re.compile(r"\d+\.\d+\s+(?:\d+\s+[0-9A-Fa-f]+x?(?:\s|$)|CANFD(?:\s|$))")
_CAN_NAME = re.compile(r"can(\d{1,5})")
#: The same python-can error on this many lines in a row, with no frame between: give up.
_MAX_REPEATS = 100
_TRC_FRAME_TYPES = frozenset(("DT", "FD", "FB", "FE", "BI", "RR"))
_new = tuple.__new__


class _SourceError(Exception):
    """The file under python-can could not be read (not python-can's fault)."""

    def __init__(self, reason: str | None, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason
        self.detail = detail


class _Passthrough(Exception):
    """Carries an exception of ours (strict error, on_skip's) through python-can."""

    def __init__(self, exc: Exception) -> None:
        super().__init__(str(exc))
        self.exc = exc


def _read_error(exc: BaseException) -> _SourceError:
    if isinstance(exc, EOFError):
        return _SourceError(TRUNCATED, f"compressed data ends early: {exc}")
    return _SourceError(None, f"cannot read: {type(exc).__name__}: {exc}")


# -- text formats --------------------------------------------------------------


class _LineFeed:
    """The line iterator a python-can text reader reads from.

    It numbers lines, remembers the current one, and classifies each line
    that python-can passed over without yielding a frame (``claimed`` stays
    False) when python-can asks for the next.
    """

    def __init__(
        self,
        f: Iterable[str],
        classify: Callable[[_LineFeed, int, str], Skip | None],
        skip: SkipCounter,
        max_line: int | None = None,
    ) -> None:
        self._it = iter(f)
        self._max_line = max_line
        self._classify = classify
        self._skip = skip
        self._inject: list[str] = []
        self.lineno = 0
        self.line = ""
        self.claimed = True
        self.reader: Any = None
        self.t0: float | None = None  # ASC: // tfdaemon-logio t0=
        self.err_meta: tuple[int, int, bytes] | None = None  # ASC: (line, class, data)

    def __iter__(self) -> _LineFeed:
        return self

    def __next__(self) -> str:
        if self._inject:
            return self._inject.pop()
        self.finish()
        line = self._pull()
        self.lineno += 1
        limit = self._max_line
        while limit is not None and len(line) >= limit and line[-1] != "\n":
            while len(line) >= limit and line[-1] != "\n":  # drop the rest of it
                line = self._pull(eof_ok=True)
            self._report(Skip(BAD_SYNTAX, f"line longer than {limit} characters"))
            line = self._pull()
            self.lineno += 1
        self.line = line
        self.claimed = False
        return line

    def _pull(self, eof_ok: bool = False) -> str:
        try:
            return next(self._it)
        except StopIteration:
            if eof_ok:
                return ""
            raise
        except (EOFError, OSError, zlib.error, UnicodeDecodeError) as exc:
            raise _read_error(exc) from exc

    def _report(self, res: Skip) -> None:
        try:
            self._skip(self.lineno, res.reason, res.detail)
        except Exception as exc:
            raise _Passthrough(exc) from exc

    def readline(self) -> str:
        try:
            return next(self)
        except StopIteration:
            return ""

    def inject(self, line: str) -> None:
        """Hand python-can one synthetic line (not counted) before the next real one."""
        self._inject.append(line)

    def finish(self) -> None:
        """Classify the current line if python-can passed over it."""
        if self.claimed:
            return
        self.claimed = True
        res = self._classify(self, self.lineno, self.line)
        if res is not None:
            self._report(res)

    def close(self) -> None:
        """python-can's reader closes its file at the end; the owner closes ours."""


def _classify_asc(feed: _LineFeed, lineno: int, line: str) -> Skip | None:
    s = line.strip()
    if not s:
        return Skip(BLANK, "blank line")
    if s.startswith("//"):
        if line.startswith(META):
            _asc_meta(feed, lineno, line[len(META) :].split())
        return Skip(COMMENT, "comment")
    if _ASC_FRAME_LIKE.match(s):
        if not line.endswith("\n"):
            return Skip(TRUNCATED, "last line has no newline: write cut short")
        return Skip(BAD_SYNTAX, f"python-can's ASC reader could not read frame {s[:60]!r}")
    return Skip(NON_FRAME, "ASC header or event line")


def _asc_meta(feed: _LineFeed, lineno: int, words: list[str]) -> None:
    kv = dict(w.partition("=")[::2] for w in words[1:])
    try:
        if words and words[0].startswith("t0="):
            feed.t0 = float(words[0][3:])
        elif words and words[0] == "errorframe":
            feed.err_meta = (lineno, int(kv["id"], 16), bytes.fromhex(kv.get("data", "")))
    except (KeyError, ValueError):
        pass  # a damaged annotation: the frame reads as foreign ASC would


def _classify_trc(feed: _LineFeed, lineno: int, line: str) -> Skip | None:
    s = line.strip()
    if not s:
        return Skip(BLANK, "blank line")
    if s.startswith(";"):
        return Skip(COMMENT, "comment or header")
    from can.io.trc import TRCFileVersion

    reader = feed.reader
    cols = s.split()
    version = getattr(reader, "file_version", TRCFileVersion.UNKNOWN)
    try:
        if version >= TRCFileVersion.V2_0:
            frame_like = cols[reader.columns["T"]] in _TRC_FRAME_TYPES
        elif version == TRCFileVersion.V1_3:
            frame_like = cols[3] in ("Rx", "Tx")
        elif version == TRCFileVersion.V1_1:
            frame_like = cols[2] in ("Rx", "Tx")
        else:
            frame_like = cols[2] != "FFFFFFFF"
    except (IndexError, KeyError, AttributeError, TypeError):
        frame_like = True
    if not frame_like:
        return Skip(NON_FRAME, "TRC event line")
    if not line.endswith("\n"):
        return Skip(TRUNCATED, "last line has no newline: write cut short")
    return Skip(BAD_SYNTAX, f"python-can's TRC reader could not read frame {s[:60]!r}")


def _classify_csv(feed: _LineFeed, lineno: int, line: str) -> Skip | None:
    if lineno == 1:
        return Skip(NON_FRAME, "CSV header")
    if not line.strip():
        return Skip(BLANK, "blank line")
    return Skip(BAD_SYNTAX, f"python-can's CSV reader could not read {line.strip()[:60]!r}")


def _make_reader(fmt: str, feed: _LineFeed, old: Any = None) -> Any:
    """A python-can reader on ``feed``; with ``old``, resuming after a failed line."""
    import can

    if fmt == "asc":
        reader: Any = can.ASCReader(cast("TextIO", feed), relative_timestamp=True)
        if old is not None:
            reader.base = old.base
            reader._converted_base = old._converted_base
            reader.start_time = old.start_time
            reader.date = old.date
            reader.timestamps_format = old.timestamps_format
            feed.inject("internal events logged\n")  # ends _extract_header at once
    elif fmt == "trc":
        reader = can.TRCReader(cast("TextIO", feed))
        if old is not None:
            reader.file_version = old.file_version
            reader.columns = old.columns
            reader._num_columns = old._num_columns
            reader._start_time = old._start_time
    elif fmt == "csv":
        reader = can.CSVReader(cast("TextIO", feed))
        if old is not None:
            feed.inject("timestamp,arbitration_id,extended,remote,error,dlc,data\n")
    else:  # pragma: no cover - guarded by the caller
        raise ValueError(fmt)
    feed.reader = reader
    return reader


_CLASSIFY = {"asc": _classify_asc, "trc": _classify_trc, "csv": _classify_csv}


class _Channels:
    """python-can channel (int, str or None) -> LogFrame channel name, cached."""

    def __init__(self, base: int) -> None:
        self._base = base  # TRC buses are 1-based in python-can, ASC/BLF 0-based
        self._cache: dict[object, str] = {}

    def __call__(self, ch: object) -> str:
        name = self._cache.get(ch)
        if name is None:
            if ch is None:
                name = "can0"
            elif isinstance(ch, int):
                name = f"can{ch - self._base}"
            else:
                name = str(ch)
            self._cache[ch] = name
        return name


def _to_frame(msg: Any, line: int, channel: str, t_off: float) -> LogFrame | Skip:
    """A python-can Message as a LogFrame, or why it is not a valid frame."""
    t = msg.timestamp + t_off
    if not math.isfinite(t):
        return Skip(BAD_TIMESTAMP, f"timestamp {t!r} is not finite")
    cid = msg.arbitration_id
    data = bytes(msg.data) if msg.data is not None else b""
    if msg.is_error_frame:
        if len(data) > 8:
            return Skip(BAD_LENGTH, f"error frame with {len(data)} bytes")
        return _new(
            LogFrame, (t, channel, cid & CAN_ERR_MASK, data, False, False, False, True, line, 0, 0)
        )
    ext = bool(msg.is_extended_id)
    if not 0 <= cid <= (CAN_EFF_MASK if ext else CAN_SFF_MASK):
        return Skip(BAD_ID, f"CAN ID 0x{cid:X} out of range (extended={ext})")
    if msg.is_remote_frame and not msg.is_fd:  # FD has no remote frames: python-can's
        # ASC reader calls an empty CAN FD frame remote
        if not 0 <= msg.dlc <= 8:
            return Skip(BAD_LENGTH, f"remote frame DLC {msg.dlc}")
        return _new(LogFrame, (t, channel, cid, b"", ext, False, True, False, line, 0, msg.dlc))
    if msg.is_fd:
        if len(data) not in FD_LENGTHS or len(data) != msg.dlc:
            return Skip(BAD_LENGTH, f"CAN FD length {msg.dlc} with {len(data)} data bytes")
        flags = (1 if msg.bitrate_switch else 0) | (2 if msg.error_state_indicator else 0)
        return _new(LogFrame, (t, channel, cid, data, ext, True, False, False, line, flags, 0))
    if len(data) != min(msg.dlc, 8):
        return Skip(BAD_LENGTH, f"DLC {msg.dlc} but {len(data)} data bytes")
    return _new(LogFrame, (t, channel, cid, data, ext, False, False, False, line, 0, 0))


def iter_text(
    fmt: str,
    f: Iterable[str],
    *,
    source: str,
    channels: Collection[str] | None = None,
    on_skip: OnSkip | None = None,
    strict: bool = False,
    stats: LogStats | None = None,
    on_end: Callable[[], object] | None = None,
    max_line: int | None = None,
) -> Iterator[LogFrame]:
    """Frames of an ASC (``fmt="asc"``), TRC or CSV text stream via python-can.

    ``max_line`` as for :func:`~tfdaemon.logio.candump.iter_candump`.

    :raises LogFormatError: ``"source:line: ..."`` if the file cannot be read,
        or if strict and a line is malformed.
    """
    st = stats if stats is not None else LogStats(path=source)
    skip = SkipCounter(source, st, on_skip, strict)
    keep = channel_set(channels)
    feed = _LineFeed(f, _CLASSIFY[fmt], skip, max_line)
    chan = _Channels(1 if fmt == "trc" else 0)
    frames = 0
    try:
        reader = _make_reader(fmt, feed)
        gen = iter(reader)
        failed_at = -1
        last_why = ""
        repeats = 0
        while True:
            try:
                msg = next(gen)
            except StopIteration:
                feed.finish()
                break
            except _Passthrough as p:
                raise p.exc from None
            except _SourceError as e:
                if e.reason == TRUNCATED:
                    skip(feed.lineno + 1, TRUNCATED, e.detail)
                    break
                raise LogFormatError(f"{source}:{feed.lineno + 1}: {e.detail}") from e
            except Exception as exc:  # python-can failed on feed.line
                where = f"{source}:{feed.lineno}"
                why = f"{type(exc).__name__}: {exc}"
                same_again = why == last_why
                repeats = repeats + 1 if same_again else 1
                last_why = why
                if feed.lineno == failed_at or feed.claimed or repeats > _MAX_REPEATS:
                    # no progress, or a reader-wide problem (e.g. a TRC 2.x header
                    # without $COLUMNS fails every line the same way): give up, loudly
                    raise LogFormatError(
                        f"{where}: python-can's {type(reader).__name__} failed"
                        + (f" {repeats - 1} lines in a row" if repeats > 1 else "")
                        + f": {why}"
                    ) from exc
                failed_at = feed.lineno
                feed.claimed = True
                res = _CLASSIFY[fmt](feed, feed.lineno, feed.line)
                if not feed.line.endswith("\n"):
                    res = Skip(TRUNCATED, f"last line has no newline: write cut short ({exc})")
                elif res is None or res.reason not in (BLANK, COMMENT):
                    res = Skip(
                        BAD_SYNTAX, f"{type(exc).__name__}: {exc}: {feed.line.strip()[:60]!r}"
                    )
                skip(feed.lineno, res.reason, res.detail)
                reader = _make_reader(fmt, feed, old=reader)
                gen = iter(reader)
                continue
            feed.claimed = True
            last_why = ""
            lineno = feed.lineno
            if not feed.line.endswith("\n"):
                skip(lineno, TRUNCATED, "last line has no newline: write cut short")
                continue
            res2 = _to_frame(msg, lineno, chan(msg.channel), feed.t0 or 0.0)
            if isinstance(res2, Skip):
                skip(lineno, res2.reason, res2.detail)
                continue
            if res2.is_error and feed.err_meta is not None and feed.err_meta[0] == lineno - 1:
                res2 = res2._replace(arbitration_id=feed.err_meta[1], data=feed.err_meta[2])
            if keep is not None and res2.channel not in keep:
                skip(lineno, OTHER_CHANNEL, f"channel {res2.channel}")
                continue
            frames += 1
            yield res2
    finally:
        st.lines += feed.lineno
        st.frames += frames
        if on_end is not None:
            on_end()


# -- BLF -----------------------------------------------------------------------


class _CountingReader:
    """Binary file under BLFReader: counts bytes, notices EOF, is not closed by it."""

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f
        self.pos = 0
        self.eof = False

    def read(self, n: int = -1) -> bytes:
        try:
            b = self._f.read(n)
        except (EOFError, OSError, zlib.error) as exc:
            raise _read_error(exc) from exc
        self.pos += len(b)
        if n < 0 or len(b) < n:
            self.eof = True
        return b

    def close(self) -> None:
        pass


def read_blf_meta(head: bytes) -> float | None:
    """The exact start time :func:`write_blf` stored in a BLF header, if any."""
    if len(head) < BLF_META_OFFSET + _BLF_META.size:
        return None
    magic, start = _BLF_META.unpack_from(head, BLF_META_OFFSET)
    return start if magic == BLF_META_MAGIC and math.isfinite(start) else None


def iter_blf(
    f: IO[bytes],
    *,
    source: str,
    channels: Collection[str] | None = None,
    on_skip: OnSkip | None = None,
    strict: bool = False,
    stats: LogStats | None = None,
    on_end: Callable[[], object] | None = None,
) -> Iterator[LogFrame]:
    """Frames of a BLF file (``f`` binary, at offset 0); ``line`` is the record index.

    The header is read at once (so a file that is not BLF fails here).

    :raises LogFormatError: naming the record and byte offset where python-can failed.
    """
    import can

    st = stats if stats is not None else LogStats(path=source)
    skip = SkipCounter(source, st, on_skip, strict)
    keep = channel_set(channels)
    raw = _CountingReader(f)
    try:
        head = f.read(_BLF_HEADER_SIZE)
        f.seek(0)
        reader = can.BLFReader(cast("BinaryIO", raw))
    except _SourceError as e:
        raise LogFormatError(f"{source}: BLF header: {e.detail}") from e
    except Exception as exc:
        raise LogFormatError(f"{source}: not a BLF file: {type(exc).__name__}: {exc}") from exc
    start = read_blf_meta(head)
    t_off = start - reader.start_timestamp if start is not None else 0.0
    return _blf_frames(reader, raw, source, skip, st, keep, t_off, strict, on_end)


def record_frame(msg: Any, rec: int, chan: _Channels, t_off: float,
                 skip: Callable[[int, str, str], None],
                 keep: frozenset[str] | None) -> LogFrame | None:
    """Record (or line) ``rec`` of a log python-can reads (a Message) as a LogFrame,
    or None after counting why it is none with ``skip`` (no valid frame, or on a
    channel not kept)."""
    res = _to_frame(msg, rec, chan(msg.channel), t_off)
    if isinstance(res, Skip):
        skip(rec, res.reason, res.detail)
        return None
    if keep is not None and res.channel not in keep:
        skip(rec, OTHER_CHANNEL, f"channel {res.channel}")
        return None
    return res


def _blf_frames(
    reader: Any,
    raw: _CountingReader,
    source: str,
    skip: SkipCounter,
    st: LogStats,
    keep: frozenset[str] | None,
    t_off: float,
    strict: bool,
    on_end: Callable[[], object] | None,
) -> Iterator[LogFrame]:
    chan = _Channels(0)
    rec = 0
    frames = 0
    cut = False
    gen = iter(reader)
    try:
        while True:
            try:
                msg = next(gen)
            except StopIteration:
                break
            except Exception as exc:
                where = f"{source}: record {rec + 1} near byte {raw.pos}"
                if isinstance(exc, _SourceError):
                    if exc.reason == TRUNCATED:
                        cut = True
                        skip(rec + 1, TRUNCATED, f"record {rec + 1}: {exc.detail}")
                        break
                    raise LogFormatError(f"{where}: {exc.detail}") from exc
                if raw.eof:  # python-can ran off the end of a cut file
                    cut = True
                    skip(rec + 1, TRUNCATED, f"file ends inside record {rec + 1}: {exc}")
                    break
                raise LogFormatError(f"{where}: {type(exc).__name__}: {exc}") from exc
            rec += 1
            res = record_frame(msg, rec, chan, t_off, skip, keep)
            if res is not None:
                frames += 1
                yield res
        declared = getattr(reader, "file_size", 0) or 0
        if not cut and (raw.pos < declared or bool(getattr(reader, "_tail", b""))):
            skip(
                rec + 1,
                TRUNCATED,
                f"file ends at byte {raw.pos} but its header says {declared} bytes",
            )
    finally:
        st.lines += rec
        st.frames += frames
        if on_end is not None:
            on_end()


# -- writers -------------------------------------------------------------------


def channel_number(name: str) -> int:
    """The 0-based channel number of ``can<k>`` for formats that number channels.

    :raises ValueError: for any other name.
    """
    m = _CAN_NAME.fullmatch(name)
    if m is None or int(m.group(1)) > 65534:
        raise ValueError(
            f"channel {name!r}: .asc and .blf number their channels; "
            "name channels can0, can1, ... to write these formats"
        )
    return int(m.group(1))


def _messages(frames: Iterable[LogFrame], fmt: str) -> Iterator[tuple[LogFrame, Any]]:
    """Check frames and pair each with its python-can Message."""
    import can

    numbers: dict[str, int] = {}
    t0: float | None = None
    for i, fr in enumerate(frames, 1):
        try:
            check_frame(fr)
            k = numbers.get(fr.channel)
            if k is None:
                k = numbers[fr.channel] = channel_number(fr.channel)
        except ValueError as exc:
            raise ValueError(f"frame {i} (line {fr.line}): {exc}") from exc
        if t0 is None:
            t0 = fr.t_s
        elif fr.t_s < t0:
            raise ValueError(
                f"frame {i}: t_s={fr.t_s!r} is before the first frame's {t0!r}; "
                f"{fmt} stores times relative to the first frame (sort the frames)"
            )
        if fr.is_remote:
            data, dlc = b"", fr.remote_dlc
        else:
            data, dlc = bytes(fr.data), len(fr.data)
        msg = can.Message(
            timestamp=round(fr.t_s * 1e6) / 1e6,  # the microsecond, as candump: see module doc
            arbitration_id=fr.arbitration_id,
            is_extended_id=fr.is_extended,
            is_remote_frame=fr.is_remote,
            is_error_frame=fr.is_error,
            is_fd=fr.is_fd,
            bitrate_switch=bool(fr.fd_flags & 1),
            error_state_indicator=bool(fr.fd_flags & 2),
            channel=k,
            dlc=dlc,
            data=data,
            is_rx=True,
            check=False,
        )
        yield fr, msg


def write_asc(file: IO[str], frames: Iterable[LogFrame]) -> int:
    """Write frames as Vector ASC through ``can.ASCWriter``; returns the count.

    Adds the ``// tfdaemon-logio`` comments that make ``t_s`` and error
    frames round-trip (see the module docstring). Closes ``file``.

    :raises ValueError: for a frame that cannot be written, or one earlier
        than the first frame (ASC times are relative to the first).
    """
    import can

    writer = can.ASCWriter(cast("TextIO", file))
    n = 0
    try:
        for fr, msg in _messages(frames, "ASC"):
            if n == 0:
                file.write(f"{META}t0={fr.t_s!r}\n")
            if fr.is_error:
                hexdata = bytes(fr.data).hex().upper()
                file.write(f"{META}errorframe id={fr.arbitration_id:X} data={hexdata}\n")
            writer.on_message_received(msg)
            n += 1
    finally:
        writer.stop()
    return n


def write_blf(path: str, frames: Iterable[LogFrame]) -> int:
    """Write frames to a new BLF file at ``path`` through ``can.BLFWriter``.

    Then stores the writer's exact start time in the header's reserved bytes
    so that absolute ``t_s`` survives (python-can keeps it only to the
    millisecond, and not at all before 1990).

    :raises ValueError: as :func:`write_asc`.
    """
    import can

    writer = can.BLFWriter(path)
    n = 0
    try:
        for _fr, msg in _messages(frames, "BLF"):
            writer.on_message_received(msg)
            n += 1
    finally:
        writer.stop()
    start = writer.start_timestamp
    if start is not None:
        with open(path, "r+b") as out:
            out.seek(BLF_META_OFFSET)
            out.write(_BLF_META.pack(BLF_META_MAGIC, float(start)))
    return n
