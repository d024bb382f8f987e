"""candump ``-L`` log files: a fast streaming parser and the writer.

The format (can-utils ``lib.c``, ``sprint_canframe``; ``candump.c``)::

    (1436509052.249713) can0 123#DEADBEEF       classic, 11-bit ID (3 hex digits)
    (1436509052.249713) can0 12345678#DEAD      classic, 29-bit ID (8 hex digits)
    (1436509052.249713) can0 123#R              remote, DLC 0;  123#R8  remote, DLC 8
    (1436509052.249713) can0 123##1DEADBEEF     CAN FD; the nibble after ## is the
                                                flags (BRS 1, ESI 2, FDF 4)
    (1436509052.249713) can0 20000080#0000...   error frame: CAN_ERR_FLAG in the ID
    (1436509052.249713) can0 123#1122334455667788_C   classic 8 bytes, raw DLC 12
    (1436509052.249713) can0 123#11 R           candump -x adds the direction (R/T)

Lines that are not frames are counted skips, never errors: blank lines,
``#`` comments and ``DROPCOUNT:`` notices (whose dropped-frame counts go to
``LogStats.dropped_frames``). CAN XL frames (``###``) are skipped as
``unsupported``.

Speed. :func:`iter_candump` takes a fast path for the common line
(``(ts) iface ID#hex`` with a 3- or 8-digit ID): one ``str.split``, a dict
lookup for 11-bit IDs, ``binascii.unhexlify`` (strict, and about 4x faster
than ``bytes.fromhex``) and ``tuple.__new__``. Anything else goes to
:func:`parse_candump_line`, the complete and strict parser, which the tests
check agrees with the fast path on arbitrary input.
"""

from __future__ import annotations

import itertools
import math
import re
import zlib
from binascii import unhexlify
from collections.abc import Callable, Collection, Iterable, Iterator
from typing import IO

from tfdaemon.errors import LogFormatError
from tfdaemon.logio.frame import (
    BAD_DATA,
    BAD_ID,
    BAD_LENGTH,
    BAD_SYNTAX,
    BAD_TIMESTAMP,
    BLANK,
    CAN_EFF_MASK,
    CAN_ERR_FLAG,
    CAN_ERR_MASK,
    CAN_SFF_MASK,
    COMMENT,
    DROPCOUNT,
    FD_LENGTHS,
    MALFORMED_REASONS,
    OTHER_CHANNEL,
    TRUNCATED,
    UNSUPPORTED,
    LogFrame,
    LogStats,
    OnSkip,
    Skip,
    SkipCounter,
    channel_set,
    check_frame,
)

__all__ = [
    "format_candump_line",
    "iter_candump",
    "parse_candump_line",
    "write_candump",
]

_HEX = frozenset("0123456789abcdefABCDEF")
# Every 3-digit 11-bit ID in upper and lower case -> its value: a dict lookup both
# validates and converts (mixed case falls through to the slow path, which accepts it).
_SFF: dict[str, int] = {}
for _i in range(CAN_SFF_MASK + 1):
    _SFF[f"{_i:03X}"] = _i
    _SFF[f"{_i:03x}"] = _i
del _i
_DROPPED_RE = re.compile(r"dropped\s+(\d+)")
_new = tuple.__new__


def _is_hex(s: str) -> bool:
    return bool(s) and _HEX.issuperset(s)


def parse_candump_line(line: str, lineno: int = 0) -> LogFrame | Skip:
    """Parse one candump ``-L`` line (its terminator, if any, is ignored).

    Returns the frame, or a :class:`Skip` saying why the line is not one.
    Never raises for any ``str``.
    """
    s = line.strip()
    if not s:
        return Skip(BLANK, "blank line")
    if s[0] == "#":
        return Skip(COMMENT, "comment")
    if s.startswith("DROPCOUNT"):
        return Skip(DROPCOUNT, s)
    if not s.isascii():
        return Skip(BAD_SYNTAX, "non-ASCII characters in a frame line")
    parts = s.split()
    if len(parts) == 4 and parts[3] in ("R", "T"):
        del parts[3]  # candump -x: direction of the frame, not needed here
    if len(parts) != 3:
        return Skip(
            BAD_SYNTAX, f"expected '(timestamp) interface ID#data', got {len(parts)} fields"
        )
    p0, chan, fr = parts
    if len(p0) < 3 or p0[0] != "(" or p0[-1] != ")":
        return Skip(BAD_TIMESTAMP, f"timestamp {p0[:40]!r} is not '(seconds)'")
    try:
        t = float(p0[1:-1])
    except ValueError:
        return Skip(BAD_TIMESTAMP, f"timestamp {p0[:40]!r} is not a number")
    if not math.isfinite(t):
        return Skip(BAD_TIMESTAMP, f"timestamp {p0[:40]!r} is not finite")
    idh, sep, rest = fr.partition("#")
    if not sep:
        return Skip(BAD_SYNTAX, f"frame {fr[:40]!r} has no '#'")
    if len(idh) not in (3, 8) or not _is_hex(idh):
        return Skip(BAD_ID, f"CAN ID {idh[:40]!r} is not 3 or 8 hex digits")
    cid = int(idh, 16)
    is_ext = len(idh) == 8
    is_err = False
    if is_ext:
        if cid & CAN_ERR_FLAG:
            is_err = True
            is_ext = False
            if cid & ~(CAN_ERR_FLAG | CAN_ERR_MASK):
                return Skip(BAD_ID, f"error frame ID {idh} has flag bits other than 0x20000000")
            cid &= CAN_ERR_MASK
        elif cid > CAN_EFF_MASK:
            return Skip(BAD_ID, f"29-bit CAN ID {idh} exceeds 0x1FFFFFFF")
    elif cid > CAN_SFF_MASK:
        return Skip(BAD_ID, f"11-bit CAN ID {idh} exceeds 0x7FF")

    if rest[:2] == "##":
        return Skip(UNSUPPORTED, "CAN XL frame")
    if rest[:1] == "#":  # CAN FD: ##<flags nibble><data>
        if is_err:
            return Skip(BAD_SYNTAX, "an error frame cannot be CAN FD")
        if len(rest) < 2 or rest[1] not in _HEX:
            return Skip(BAD_DATA, "CAN FD frame lacks its flags hex digit after '##'")
        flags = int(rest[1], 16)
        hexdata = rest[2:]
        data = _unhex(hexdata)
        if data is None:
            return Skip(BAD_DATA, _bad_hex(hexdata))
        if len(data) not in FD_LENGTHS:
            return Skip(BAD_LENGTH, f"{len(data)} bytes is not a CAN FD length")
        return _new(
            LogFrame, (t, chan, cid, data, is_ext, True, False, False, lineno, flags & 3, 0)
        )
    if rest[:1] == "R":  # remote: R, R<len 0..8>, R8<raw DLC 9..F>
        if is_err:
            return Skip(BAD_SYNTAX, "an error frame cannot be a remote frame")
        r = rest[1:]
        if r == "":
            rdlc = 0
        elif len(r) == 1 and r in "012345678":
            rdlc = int(r)
        elif len(r) == 2 and r[0] == "8" and r[1] in "9ABCDEFabcdef":
            rdlc = 8
        else:
            return Skip(BAD_LENGTH, f"remote frame length {r[:40]!r} is not 0..8")
        return _new(LogFrame, (t, chan, cid, b"", is_ext, False, True, False, lineno, 0, rdlc))
    hexdata, us, raw_dlc = rest.partition("_")
    if "." in hexdata:  # cansend-style byte separators: 11.22.33
        hexdata = hexdata.replace(".", "")
    data = _unhex(hexdata)
    if data is None:
        return Skip(BAD_DATA, _bad_hex(hexdata))
    if len(data) > 8:
        return Skip(BAD_LENGTH, f"{len(data)} data bytes in a classic CAN frame (max 8)")
    if us and (len(data) != 8 or len(raw_dlc) != 1 or raw_dlc not in "9ABCDEFabcdef"):
        return Skip(BAD_LENGTH, f"raw DLC suffix '_{raw_dlc[:8]}' needs 8 bytes and 9..F")
    return _new(LogFrame, (t, chan, cid, data, is_ext, False, False, is_err, lineno, 0, 0))


def _unhex(h: str) -> bytes | None:
    try:
        return unhexlify(h)
    except ValueError:
        return None


def _bad_hex(h: str) -> str:
    if len(h) % 2:
        return f"data {h[:40]!r} has an odd number of hex digits"
    return f"data {h[:40]!r} is not hex"


def iter_candump(
    lines: Iterable[str],
    *,
    source: str = "<candump>",
    channels: Collection[str] | None = None,
    on_skip: OnSkip | None = None,
    strict: bool = False,
    stats: LogStats | None = None,
    on_end: Callable[[], object] | None = None,
    max_line: int | None = None,
) -> Iterator[LogFrame]:
    """Frames of candump ``-L`` text, one line at a time (constant memory).

    ``lines`` are text lines with their terminators, as a text file yields
    them. A line without ``\\n`` that is the last one is a write cut short:
    a ``truncated`` skip even if what is left parses.

    :raises LogFormatError: if ``strict`` and a line is malformed (or
        truncated); the message is ``"source:line: what is wrong"``.

    ``on_end`` (e.g. the file's ``close``) is called when the stream ends,
    is closed, or raises. ``max_line``: the lines come from
    ``readline(max_line)``, so a line that long without ``\n`` is a piece of
    a longer one; the pieces are dropped together as one ``bad_syntax`` line
    (this bounds memory on a corrupt file with no newlines).
    """
    st = stats if stats is not None else LogStats(path=source)
    skip = SkipCounter(source, st, on_skip, strict)
    keep = channel_set(channels)
    sff = _SFF
    unhex = unhexlify
    new = _new
    frame_t = LogFrame
    from_bytes = int.from_bytes
    slow = parse_candump_line
    base: Iterator[str] = iter(lines)
    it = base
    lineno = 0
    skipped_before = st.total_skipped
    try:
        while True:
            for line in it:
                lineno += 1
                frame = None
                try:
                    p0, chan, fr = line.split()
                    if p0[0] == "(" and p0[-1] == ")" and line[-1] == "\n" and line.isascii():
                        t = float(p0[1:-1])
                        if fr[3] == "#":
                            frame = new(
                                frame_t,
                                (t, chan, sff[fr[:3]], unhex(fr[4:]), False, False,
                                 False, False, lineno, 0, 0),
                            )  # fmt: skip
                        elif fr[8] == "#":
                            cid = from_bytes(unhex(fr[:8]), "big")
                            if cid <= CAN_EFF_MASK:
                                frame = new(
                                    frame_t,
                                    (t, chan, cid, unhex(fr[9:]), True, False,
                                     False, False, lineno, 0, 0),
                                )  # fmt: skip
                        if frame is not None and (len(frame[3]) > 8 or t - t != 0.0):
                            frame = None
                except (ValueError, KeyError, IndexError):
                    frame = None
                if frame is not None:
                    if keep is None or chan in keep:
                        yield frame
                    else:
                        skip(lineno, OTHER_CHANNEL, f"channel {chan}")
                    continue
                # Slow path: everything the fast path does not take, parsed strictly.
                restart = False
                cut = None
                if max_line is not None and len(line) >= max_line and line[-1:] != "\n":
                    piece: str | None = line
                    while piece is not None and len(piece) >= max_line and piece[-1] != "\n":
                        piece = next(it, None)
                    skip(lineno, BAD_SYNTAX, f"line longer than {max_line} characters")
                    continue
                if line[-1:] != "\n":
                    # No terminator: a cut write if this is the last line; otherwise the
                    # caller's lines simply lack terminators (peek one line ahead).
                    try:
                        nxt = next(it, None)
                    except EOFError as exc:  # the stream ends inside this very line
                        nxt, cut = None, exc
                    res = slow(line, lineno)
                    if nxt is not None:
                        it = itertools.chain((nxt,), base)  # one level, never nested
                        restart = True
                    elif cut is not None:
                        res = Skip(TRUNCATED, f"compressed data ends early ({cut})")
                    elif isinstance(res, LogFrame) or res.reason in MALFORMED_REASONS:
                        why = "" if isinstance(res, LogFrame) else f" ({res.detail})"
                        res = Skip(TRUNCATED, f"last line has no newline: write cut short{why}")
                else:
                    res = slow(line, lineno)
                if not isinstance(res, LogFrame):
                    _count(skip, st, lineno, res)
                elif keep is None or res[1] in keep:
                    yield res
                else:
                    skip(lineno, OTHER_CHANNEL, f"channel {res[1]}")
                if restart:
                    break  # go on with the chained iterator
                if cut is not None:
                    return  # reading on would only raise the same EOFError again
            else:
                break
    except EOFError as exc:  # gzip: "Compressed file ended before the end-of-stream marker"
        lineno += 1  # the partial line lost with the stream's end
        skip(lineno, TRUNCATED, f"compressed data ends early ({exc})")
    except (OSError, zlib.error) as exc:
        raise LogFormatError(
            f"{source}:{lineno + 1}: cannot read: {type(exc).__name__}: {exc}"
        ) from exc
    finally:
        st.lines += lineno
        st.frames += lineno - (st.total_skipped - skipped_before)
        if on_end is not None:
            on_end()


def _count(skip: SkipCounter, st: LogStats, lineno: int, res: Skip) -> None:
    if res.reason == DROPCOUNT:
        m = _DROPPED_RE.search(res.detail)
        if m:
            st.dropped_frames += int(m.group(1))
    skip(lineno, res.reason, res.detail)


# -- writing -----------------------------------------------------------------


def format_candump_line(frame: LogFrame) -> str:
    """One candump ``-L`` line (with ``\\n``), as candump itself prints it.

    The timestamp is rounded to the microsecond and printed ``%010u.%06u``.

    :raises ValueError: if the frame cannot be written (ID or length out of range).
    """
    check_frame(frame)
    us = round(frame.t_s * 1e6)
    sign = "-" if us < 0 else ""
    sec, frac = divmod(abs(us), 1_000_000)
    cid = frame.arbitration_id
    hexdata = bytes(frame.data).hex().upper()
    if frame.is_error:
        body = f"{CAN_ERR_FLAG | cid:08X}#{hexdata}"
    else:
        ids = f"{cid:08X}" if frame.is_extended else f"{cid:03X}"
        if frame.is_fd:
            body = f"{ids}##{frame.fd_flags & 3:X}{hexdata}"
        elif frame.is_remote:
            body = f"{ids}#R{frame.remote_dlc or ''}"
        else:
            body = f"{ids}#{hexdata}"
    return f"({sign}{sec:010d}.{frac:06d}) {frame.channel} {body}\n"


def write_candump(file: IO[str], frames: Iterable[LogFrame]) -> int:
    """Write frames to an open text file in candump ``-L`` format; returns the count.

    :raises ValueError: for a frame that cannot be written (see :func:`format_candump_line`).
    """
    n = 0
    write = file.write
    for n, frame in enumerate(frames, 1):  # noqa: B007
        write(format_candump_line(frame))
    return n
