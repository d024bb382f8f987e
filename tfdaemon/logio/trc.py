"""PEAK ``.trc`` logs: tfdaemon's own reader, frame for frame what python-can's gives.

:func:`iter_trc` reads every TRC version python-can's ``TRCReader`` (4.6) reads
-- 1.0 (also any file without ``$FILEVERSION``, or with one python-can does not
know), 1.1, 1.3, 2.0 and 2.1 -- and gives the same frames and the same counted
skips as the python-can path (:func:`tfdaemon.logio.pycan.iter_text` with
``"trc"``), which tests/test_logio_trc.py checks on written, hand-made and
random files. Times, channels and flags therefore mean what
:mod:`tfdaemon.logio.pycan` says: ``$STARTTIME`` (days since 1899-12-30, UTC)
plus the offset in ms (v1.0: the offset alone), bus N is ``"can<N-1>"``
(``"can0"`` where the file has no bus), a 2.x type FB/FE sets BRS, FE/BI ESI.

How. The header is read as python-can reads it: the ``;`` lines before the first
other line, of which ``$FILEVERSION``, ``$STARTTIME`` and ``$COLUMNS`` count.
Then the common line takes a fast path: one ``str.split`` (2.x: at most as
many fields as ``$COLUMNS`` names, so the data is one field for
``bytes.fromhex``), ``float``, ``int``, and ``tuple.__new__`` -- the same
operations python-can applies, without its ``Message`` and generator. Every
line the fast path does not take whole (a malformed field, a frame that is
not valid, a line cut short, FD lengths above 8, the first line after a
header, a file whose ``$COLUMNS`` lack what the fast path indexes) goes to
python-can's own line parser, ``TRCReader._parse_line``, on a reader holding
the same state, and is then judged exactly as the python-can path judges it.
When python-can raises on a line, that path starts a fresh reader, which reads
``;`` lines that follow as header again; this reader does the same, and gives
up after the same 100 identical failures in a row.

Known python-can quirk kept for equality: a 2.x CAN FD frame of more than 8
bytes is read with its DLC code (9-15) as its length, so it is a ``bad_length``
skip, on both paths.
"""

from __future__ import annotations

import io
import zlib
from binascii import unhexlify
from collections.abc import Callable, Collection, Iterable, Iterator
from datetime import datetime, timedelta, timezone
from typing import Any, Final, cast

from tfdaemon.errors import LogFormatError
from tfdaemon.logio.frame import (
    BAD_SYNTAX,
    BLANK,
    CAN_EFF_MASK,
    CAN_SFF_MASK,
    COMMENT,
    NON_FRAME,
    OTHER_CHANNEL,
    TRUNCATED,
    LogFrame,
    LogStats,
    OnSkip,
    SkipCounter,
    channel_set,
)
from tfdaemon.logio.pycan import (
    _MAX_REPEATS,
    _TRC_FRAME_TYPES,
    _Channels,
    _classify_trc,
    _read_error,
    record_frame,
)

__all__ = ["iter_trc"]

# python-can's TRCFileVersion values (its enum is built only for the slow path).
V_UNKNOWN: Final = 0
V1_1: Final = 101
V1_3: Final = 103
V2_0: Final = 200
_VERSIONS: Final = {"1.1": 101, "1.3": 103, "2.0": 200, "2.1": 201}
# What the fast path does with a line: nothing (every line to python-can), or the layout.
_SLOW: Final = 0
_FAST_V1_0: Final = 1
_FAST_V1_1: Final = 2
_FAST_V1_3: Final = 3
_FAST_V2: Final = 4
_EPOCH_1899: Final = datetime(1899, 12, 30, tzinfo=timezone.utc)
# int(token, 16) of every 4-digit 11-bit ID in upper and lower case, int(token) of the
# lengths 0-8: a dict lookup is ~100 ns cheaper than int(); other tokens still get int().
_SFF4: Final = {f"{i:04X}": i for i in range(CAN_SFF_MASK + 1)} | {
    f"{i:04x}": i for i in range(CAN_SFF_MASK + 1)
}
_LENGTHS: Final = {str(n): n for n in range(9)}
# Final: mypyc keeps these in C statics instead of looking them up by name at each use.
_new: Final = tuple.__new__
_fromhex: Final = bytes.fromhex
_LogFrame: Final = LogFrame
_READ_ERRORS = (EOFError, OSError, zlib.error, UnicodeDecodeError)


class _State:
    """What python-can's TRCReader knows after a header, and the fast path's layout."""

    def __init__(self) -> None:
        self.version = V_UNKNOWN
        self.start = 0.0
        self.columns: dict[str, int] = {}
        self.ncols = -1
        self.mode = _SLOW
        # 2.x column indices (-1: absent); the fast path needs T, O, I, d, l or L, and D
        # last, so that only the data field can hold the rest of the line.
        self.i_t = -1
        self.i_o = -1
        self.i_i = -1
        self.i_b = -1
        self.i_len = -1  # "l" (a byte count) if present, else "L" (a DLC)
        self.i_d = -1
        self.need = 0  # the largest index, D aside, that a frame line must have
        self._reader: Any = None

    def header_line(self, line: str) -> None:
        """One stripped ``;`` header line, as python-can's ``_extract_header`` takes it.

        :raises ValueError, OverflowError: where python-can raises (a bad $STARTTIME).
        """
        if line.startswith(";$FILEVERSION"):
            parts = line.split("=")
            if len(parts) > 1:
                self.version = _VERSIONS.get(parts[1], V_UNKNOWN)
        elif line.startswith(";$STARTTIME"):
            parts = line.split("=")
            if len(parts) > 1:
                self.start = (_EPOCH_1899 + timedelta(days=float(parts[1]))).timestamp()
        elif line.startswith(";$COLUMNS"):
            parts = line.split("=")
            if len(parts) > 1:
                columns = parts[1].split(",")
                self.columns = {c: columns.index(c) for c in columns}
                self.ncols = len(columns) - 1

    def end_header(self) -> None:
        """The header is over: pick the fast path's layout (python-can's checks first).

        :raises ValueError: as python-can does for a 2.x header without $COLUMNS.
        """
        if self.version >= V2_0 and not self.columns:
            raise ValueError("File has no column information")
        self._reader = None  # python-can's state changed: a new reader for the slow path
        self.mode = _SLOW
        v = self.version
        if v < V2_0:
            if self.ncols == -1:  # no $COLUMNS: python-can splits v1.x lines whole
                self.mode = _FAST_V1_1 if v == V1_1 else _FAST_V1_3 if v == V1_3 else _FAST_V1_0
            return
        cols = self.columns
        last = self.ncols
        self.i_t = cols.get("T", -1)
        self.i_o = cols.get("O", -1)
        self.i_i = cols.get("I", -1)
        self.i_b = cols.get("B", -1)
        self.i_len = cols.get("l", -1) if "l" in cols else cols.get("L", -1)
        self.i_d = cols.get("D", -1)
        i_dir = cols.get("d", -1)
        used = [self.i_t, self.i_o, self.i_i, self.i_len, i_dir]
        if min(used) < 0 or self.i_d != last or max([*used, self.i_b]) >= last:
            return
        self.need = max([*used, self.i_b])
        self.mode = _FAST_V2

    def reader(self) -> Any:
        """A python-can TRCReader in this state, for the lines the fast path leaves."""
        if self._reader is None:
            from can.io.trc import TRCFileVersion, TRCReader

            r: Any = TRCReader(io.StringIO())
            r.file_version = TRCFileVersion(self.version)
            r.columns = self.columns
            r._num_columns = self.ncols
            r._start_time = self.start
            v = self.version
            if v == V1_1:
                r._parse_cols = r._parse_cols_v1_1
            elif v == V1_3:
                r._parse_cols = r._parse_cols_v1_3
            elif v >= V2_0:
                r._parse_cols = r._parse_cols_v2_x
            else:
                r._parse_cols = r._parse_msg_v1_0
            self._reader = r
        return self._reader


class _Feed:
    """Stands in for pycan's _LineFeed where _classify_trc looks at the reader."""

    def __init__(self, reader: Any) -> None:
        self.reader = reader


def _chan(names: dict[str, str], tok: str) -> str:
    """``can<N-1>`` for bus token ``tok`` (python-can: ``int(tok)``); ValueError if not one."""
    name = names.get(tok)
    if name is None:
        name = f"can{int(tok) - 1}"
        names[tok] = name
    return name


def _frame(
    t: float,
    ch: str,
    idtok: str,
    data: bytes,
    fd: bool,
    remote: bool,
    line: int,
    flags: int,
    dlc: int,
) -> LogFrame | None:
    """The frame python-can's Message would make through pycan._to_frame, if valid.

    None where _to_frame would skip it: the caller sends the line down the slow path.
    """
    if t - t != 0.0:  # inf or nan
        return None
    cid = _SFF4.get(idtok, -1)
    if cid >= 0:
        ext = False
    else:
        cid = int(idtok, 16)
        ext = len(idtok) > 4
    if cid < 0 or cid > (CAN_EFF_MASK if ext else CAN_SFF_MASK):
        return None
    return _new(_LogFrame, (t, ch, cid, data, ext, fd, remote, False, line, flags, dlc))


def _v1_data(cols: list[str], first: int, dlc: int) -> bytes | None:
    """The ``dlc`` one-byte hex fields from ``first``, or None (python-can reads each
    with ``int(field, 16)``, which takes two hex digits the same way)."""
    if dlc < 0 or dlc > 8 or len(cols) < first + dlc:
        return None
    for k in range(first, first + dlc):
        if len(cols[k]) != 2:
            return None
    return unhexlify("".join(cols[first : first + dlc]))


def _fast_v1(
    cols: list[str], mode: int, start: float, line: int, names: dict[str, str]
) -> LogFrame | None:
    """A v1.x frame line (``cols``: the line split whole), or None for the slow path."""
    if mode == _FAST_V1_0:
        o, i_id, i_dlc, ch, t0 = 1, 2, 3, "can0", 0.0  # v1.0: no start time, bus 1
    elif mode == _FAST_V1_1:
        o, i_id, i_dlc, ch, t0 = 1, 3, 4, "can0", start
    else:
        o, i_id, i_dlc, ch, t0 = 1, 4, 6, _chan(names, cols[2]), start
    tok = cols[i_dlc]
    dlc = _LENGTHS.get(tok, -1)
    if dlc < 0:
        dlc = int(tok)
    t = float(cols[o]) / 1000 + t0
    first = i_dlc + 1
    if len(cols) > first and cols[first] == "RTR":
        if dlc < 0 or dlc > 8:
            return None
        return _frame(t, ch, cols[i_id], b"", False, True, line, 0, dlc)
    data = _v1_data(cols, first, dlc)
    if data is None:
        return None
    return _frame(t, ch, cols[i_id], data, False, False, line, 0, 0)


def _fast_v2(
    cols: list[str], typ: str, st: _State, line: int, names: dict[str, str]
) -> LogFrame | None:
    """A 2.x frame line of type ``typ`` (DT, RR, FD, FB, FE, BI), or None for the slow path."""
    tok = cols[st.i_len]
    n = _LENGTHS.get(tok, -1)
    if n < 0:
        n = int(tok)
    if n < 0 or n > 8:  # python-can: len2dlc of a byte count above 8 is a DLC code
        return None
    t = float(cols[st.i_o]) / 1000 + st.start
    ch = _chan(names, cols[st.i_b]) if st.i_b >= 0 else "can0"
    if typ == "RR":
        return _frame(t, ch, cols[st.i_i], b"", False, True, line, 0, n)
    if n == 0:
        data = b""
    elif len(cols) > st.i_d:
        data = _fromhex(cols[st.i_d])  # the rest of the line: trailing space is ignored
        if len(data) != n:
            return None
    else:
        return None
    if typ == "DT":
        return _frame(t, ch, cols[st.i_i], data, False, False, line, 0, 0)
    flags = (1 if typ == "FB" or typ == "FE" else 0) | (2 if typ == "FE" or typ == "BI" else 0)
    return _frame(t, ch, cols[st.i_i], data, True, False, line, flags, 0)


class _Passthrough(Exception):
    """An exception of ``on_skip``'s (or strict's), carried past the read-error handler."""

    def __init__(self, exc: Exception) -> None:
        super().__init__(str(exc))
        self.exc = exc


class _Report:
    """SkipCounter, with what it raises wrapped: a read error is then only the file's."""

    def __init__(self, skip: SkipCounter) -> None:
        self._skip = skip

    def __call__(self, line: int, reason: str, detail: str) -> None:
        try:
            self._skip(line, reason, detail)
        except Exception as exc:
            raise _Passthrough(exc) from exc


class _Failures:
    """python-can raised on a line: count it as the python-can path does, or give up."""

    def __init__(self, source: str, skip: _Report) -> None:
        self.source = source
        self.skip = skip
        self.failed_at = -1
        self.last_why = ""
        self.repeats = 0

    def __call__(self, exc: Exception, lineno: int, line: str, claimed: bool) -> None:
        """Count ``line``'s failure (``claimed``: it was already counted, at the end).

        :raises LogFormatError: for no progress, or the same failure too often in a row.
        """
        why = f"{type(exc).__name__}: {exc}"
        self.repeats = self.repeats + 1 if why == self.last_why else 1
        self.last_why = why
        if lineno == self.failed_at or claimed or self.repeats > _MAX_REPEATS:
            raise LogFormatError(
                f"{self.source}:{lineno}: python-can's TRCReader failed"
                + (f" {self.repeats - 1} lines in a row" if self.repeats > 1 else "")
                + f": {why}"
            ) from exc
        self.failed_at = lineno
        s = line.strip()
        if not line.endswith("\n"):
            self.skip(lineno, TRUNCATED, f"last line has no newline: write cut short ({exc})")
        elif not s:
            self.skip(lineno, BLANK, "blank line")
        elif s[0] == ";":
            self.skip(lineno, COMMENT, "comment or header")
        else:
            self.skip(lineno, BAD_SYNTAX, f"{why}: {s[:60]!r}")


def iter_trc(
    lines: Iterable[str],
    *,
    source: str = "<trc>",
    channels: Collection[str] | None = None,
    on_skip: OnSkip | None = None,
    strict: bool = False,
    stats: LogStats | None = None,
    on_end: Callable[[], object] | None = None,
    max_line: int | None = None,
) -> Iterator[LogFrame]:
    """Frames of a PEAK TRC text stream: what ``iter_text("trc", ...)`` gives, faster.

    Arguments as for :func:`~tfdaemon.logio.candump.iter_candump`.

    :raises LogFormatError: ``"source:line: ..."`` if the file cannot be read, if
        python-can's reader would give up on it, or if strict and a line is malformed.
    """
    st = stats if stats is not None else LogStats(path=source)
    counter = SkipCounter(source, st, on_skip, strict)
    skip = _Report(counter)
    fail = _Failures(source, skip)
    keep = channel_set(channels)
    state = _State()
    names: dict[str, str] = {}
    slow_chan = _Channels(1)
    frame_types = _TRC_FRAME_TYPES
    it = iter(lines)
    lineno = 0
    frames = 0
    in_header = True  # reading ";" lines as python-can's _extract_header does
    header_last = ""  # the last header line this "reader" took, stripped
    last_line = ""  # the last line handed on (pycan._LineFeed.line)
    try:
        while True:
            # One pass of the for loop per frame: the yield stays outside the try, so that
            # a read error (raised by the iterator) is told from what a consumer throws.
            out: LogFrame | None = None
            try:
                for line in it:
                    lineno += 1
                    # -- a line too long: dropped in pieces, as pycan._LineFeed does ------
                    if max_line is not None and len(line) >= max_line and line[-1] != "\n":
                        nxt: str | None = line
                        while nxt is not None and len(nxt) >= max_line and nxt[-1] != "\n":
                            while len(nxt) >= max_line and nxt[-1] != "\n":  # drop the rest
                                nxt = next(it, "")
                            skip(lineno, BAD_SYNTAX, f"line longer than {max_line} characters")
                            nxt = next(it, None)
                            if nxt is not None:
                                lineno += 1
                        if nxt is None:
                            break
                        line = nxt
                    last_line = line

                    # -- the fast path: a whole frame line in the state the header set ----
                    mode = state.mode
                    if not in_header and mode != _SLOW and line[-1] == "\n":
                        cols = line.split(None, state.ncols)
                        if not cols:
                            skip(lineno, BLANK, "blank line")
                            continue
                        if cols[0][0] == ";":
                            skip(lineno, COMMENT, "comment or header")
                            continue
                        event = False
                        try:
                            if mode == _FAST_V2:
                                if len(cols) > state.need:
                                    typ = cols[state.i_t]
                                    if typ == "DT" or typ in frame_types:
                                        out = _fast_v2(cols, typ, state, lineno, names)
                                    else:
                                        event = True
                            elif mode == _FAST_V1_0:
                                if len(cols) > 3:  # N) O I L [D...]; bus info has I FFFFFFFF
                                    if cols[2] == "FFFFFFFF":
                                        event = True
                                    else:
                                        out = _fast_v1(cols, mode, state.start, lineno, names)
                            elif len(cols) > (4 if mode == _FAST_V1_1 else 6):
                                # 1.1: N) O d I L [D...]; 1.3: N) O B d I - L [D...]
                                d = cols[2] if mode == _FAST_V1_1 else cols[3]
                                if d == "Rx" or d == "Tx":
                                    out = _fast_v1(cols, mode, state.start, lineno, names)
                                else:
                                    event = True
                        except ValueError:
                            out = None
                        if event:
                            skip(lineno, NON_FRAME, "TRC event line")
                            continue
                        if out is not None:
                            fail.last_why = ""
                            if keep is None or out[1] in keep:
                                break  # to the yield
                            skip(lineno, OTHER_CHANNEL, f"channel {out[1]}")
                            out = None
                            continue
                        s = line.strip()
                    else:
                        s = line.strip()
                        if in_header:
                            if s.startswith(";"):
                                header_last = s
                                try:
                                    state.header_line(s)
                                except Exception as exc:
                                    fail(exc, lineno, line, False)
                                    header_last = ""  # python-can goes on with a fresh reader
                                    continue
                                skip(lineno, COMMENT, "comment or header")
                                continue
                            in_header = False
                            try:
                                state.end_header()
                            except Exception as exc:
                                fail(exc, lineno, line, False)
                                in_header, header_last = True, ""
                                continue
                            # the line that ends a header goes to python-can even if blank
                        else:
                            if not s:
                                skip(lineno, BLANK, "blank line")
                                continue
                            if s[0] == ";":
                                skip(lineno, COMMENT, "comment or header")
                                continue

                    # -- the slow path: python-can's parser, judged as pycan.iter_text does
                    try:
                        msg = state.reader()._parse_line(s)
                    except Exception as exc:
                        fail(exc, lineno, line, False)
                        in_header, header_last = True, ""
                        continue
                    if msg is None:
                        res = _classify_trc(cast(Any, _Feed(state.reader())), lineno, line)
                        if res is not None:
                            skip(lineno, res.reason, res.detail)
                        continue
                    out = _judge(msg, lineno, line, slow_chan, keep, skip, fail)
                    if out is not None:
                        break  # to the yield
            except _Passthrough as p:
                raise p.exc from None
            except _READ_ERRORS as exc:
                e = _read_error(exc)
                if e.reason == TRUNCATED:
                    counter(lineno + 1, TRUNCATED, e.detail)  # not inside the try: unwrapped
                    return
                raise LogFormatError(f"{source}:{lineno + 1}: {e.detail}") from e
            if out is None:
                break  # the end of the lines
            frames += 1
            yield out

        # -- the end, inside a header: python-can parses the last header line it read
        if in_header:
            try:
                try:
                    state.end_header()
                    msg = state.reader()._parse_line(header_last)
                except Exception as exc:
                    fail(exc, lineno, "", True)  # raises
                    raise  # pragma: no cover - fail() has raised
                if msg is not None:
                    out = _judge(msg, lineno, last_line, slow_chan, keep, skip, fail)
            except _Passthrough as p:
                raise p.exc from None
            if out is not None:
                frames += 1
                yield out
    finally:
        st.lines += lineno
        st.frames += frames
        if on_end is not None:
            on_end()


def _judge(
    msg: Any,
    lineno: int,
    line: str,
    chan: _Channels,
    keep: frozenset[str] | None,
    skip: _Report,
    fail: _Failures,
) -> LogFrame | None:
    """A python-can Message from ``line``: the frame, or None once its skip is counted."""
    fail.last_why = ""
    if not line.endswith("\n"):
        skip(lineno, TRUNCATED, "last line has no newline: write cut short")
        return None
    return record_frame(msg, lineno, chan, 0.0, skip, keep)
