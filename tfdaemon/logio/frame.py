"""The frame record and the bookkeeping shared by every log reader.

A :class:`LogFrame` is a plain tuple subclass (a ``NamedTuple``): it is built
on the replay hot path once per logged frame, and a tuple is the cheapest
Python object with named fields (about 0.25 us to build, against about 0.4 us
for a slots dataclass).

Every input line is accounted for: it becomes a frame or a *counted skip*
with one of the reasons below, so ``stats.lines == stats.frames +
stats.total_skipped`` once a stream is exhausted.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Final, NamedTuple

from tfdaemon.errors import LogFormatError

#: ``flag`` bit of an error frame's CAN ID in SocketCAN (``linux/can.h``).
CAN_ERR_FLAG: Final = 0x20000000
#: The error class bits of an error frame's CAN ID.
CAN_ERR_MASK: Final = 0x1FFFFFFF
#: Largest 29-bit and 11-bit identifiers.
CAN_EFF_MASK: Final = 0x1FFFFFFF
CAN_SFF_MASK: Final = 0x7FF
#: ``LogFrame.fd_flags`` bits, as candump prints them after ``##``.
FD_BRS: Final = 0x1
FD_ESI: Final = 0x2
#: Payload lengths a CAN FD frame can have.
FD_LENGTHS = frozenset((0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64))


class LogFrame(NamedTuple):
    """One logged CAN frame.

    ``t_s`` is the log's own time base in seconds (see each reader for what
    zero means); ``line`` is the 1-based source line, or the 1-based record
    index for binary formats. ``data`` is empty for remote frames, whose
    requested length is ``remote_dlc``. For error frames ``arbitration_id``
    holds the SocketCAN error class (``can_id & CAN_ERR_MASK``), ``data`` the
    8 error bytes, and ``is_extended`` is False. ``fd_flags`` carries
    ``FD_BRS | FD_ESI`` of a CAN FD frame.
    """

    t_s: float
    channel: str
    arbitration_id: int
    data: bytes
    is_extended: bool
    is_fd: bool
    is_remote: bool
    is_error: bool
    line: int
    fd_flags: int = 0
    remote_dlc: int = 0


# -- skip reasons ------------------------------------------------------------
# Benign: expected in a healthy log; counted, never raised, even when strict.
BLANK = "blank"
COMMENT = "comment"
DROPCOUNT = "dropcount"
OTHER_CHANNEL = "other_channel"
NON_FRAME = "non_frame"  # an ASC/TRC header, marker or bus event line, not a frame
UNSUPPORTED = "unsupported"  # a well-formed frame tfdaemon cannot represent (CAN XL)
# Malformed: counted and skipped when strict=False, LogFormatError when strict=True.
BAD_SYNTAX = "bad_syntax"
BAD_TIMESTAMP = "bad_timestamp"
BAD_ID = "bad_id"
BAD_DATA = "bad_data"
BAD_LENGTH = "bad_length"
TRUNCATED = "truncated"

BENIGN_REASONS = frozenset((BLANK, COMMENT, DROPCOUNT, OTHER_CHANNEL, NON_FRAME, UNSUPPORTED))
MALFORMED_REASONS = frozenset((BAD_SYNTAX, BAD_TIMESTAMP, BAD_ID, BAD_DATA, BAD_LENGTH, TRUNCATED))
ALL_REASONS = BENIGN_REASONS | MALFORMED_REASONS

#: ``on_skip(line, reason)``: called once per skipped line (or record).
OnSkip = Callable[[int, str], object]


class Skip(NamedTuple):
    """Why one line is not a frame: a reason from :data:`ALL_REASONS` and a sentence."""

    reason: str
    detail: str


@dataclass
class LogStats:
    """Counters of one read. Final once the stream is exhausted or closed.

    ``skipped`` counts by reason (live); ``lines`` and ``frames`` are filled in
    when the stream ends. ``dropped_frames`` sums the losses that candump's
    ``DROPCOUNT:`` lines report (frames the recorder never saw: gaps in time).
    ``first_skip`` keeps, per reason, the first ``"file:line: detail"``.
    """

    path: str = ""
    lines: int = 0
    frames: int = 0
    dropped_frames: int = 0
    skipped: Counter[str] = field(default_factory=Counter)
    first_skip: dict[str, str] = field(default_factory=dict)

    @property
    def total_skipped(self) -> int:
        return sum(self.skipped.values())

    @property
    def malformed(self) -> int:
        """Skips that mean the file is damaged (not comments, filters or events)."""
        return sum(n for r, n in self.skipped.items() if r in MALFORMED_REASONS)

    def summary(self) -> str:
        parts = [f"{self.path}: {self.lines} lines, {self.frames} frames"]
        if self.skipped:
            parts.append(
                "skipped " + ", ".join(f"{r}={n}" for r, n in sorted(self.skipped.items()))
            )
        if self.dropped_frames:
            parts.append(f"recorder dropped {self.dropped_frames} frames")
        return "; ".join(parts)


def channel_set(channels: Collection[str] | str | None) -> frozenset[str] | None:
    """The channel filter as a set; one name alone is one channel, not its letters."""
    if channels is None:
        return None
    if isinstance(channels, str):
        return frozenset((channels,))
    return frozenset(channels)


class SkipCounter:
    """Counts one skip, tells ``on_skip``, and raises on a malformed line if strict."""

    __slots__ = ("on_skip", "source", "stats", "strict")

    def __init__(self, source: str, stats: LogStats, on_skip: OnSkip | None, strict: bool) -> None:
        self.source = source
        self.stats = stats
        self.on_skip = on_skip
        self.strict = strict

    def __call__(self, line: int, reason: str, detail: str) -> None:
        """Record that ``line`` is skipped.

        :raises LogFormatError: when strict and ``reason`` is malformed.
        """
        stats = self.stats
        stats.skipped[reason] += 1
        where = f"{self.source}:{line}: {detail}"
        stats.first_skip.setdefault(reason, where)
        if self.on_skip is not None:
            self.on_skip(line, reason)
        if self.strict and reason in MALFORMED_REASONS:
            raise LogFormatError(where)


def check_frame(frame: LogFrame) -> None:
    """Check that a frame can be written to a log.

    :raises ValueError: naming what is out of range.
    """
    if not math.isfinite(frame.t_s):
        raise ValueError(f"timestamp {frame.t_s!r} is not finite")
    cid = frame.arbitration_id
    n = len(frame.data)
    if frame.is_error:
        if not 0 <= cid <= CAN_ERR_MASK or n > 8:
            raise ValueError(f"error frame class 0x{cid:X} with {n} bytes is out of range")
        return
    limit = CAN_EFF_MASK if frame.is_extended else CAN_SFF_MASK
    if not 0 <= cid <= limit:
        raise ValueError(f"CAN ID 0x{cid:X} exceeds 0x{limit:X}")
    if frame.is_fd:
        if frame.is_remote or n not in FD_LENGTHS:
            raise ValueError(f"CAN FD frame of {n} bytes (remote={frame.is_remote}) is invalid")
    elif frame.is_remote:
        if n or not 0 <= frame.remote_dlc <= 8:
            raise ValueError(f"remote frame with {n} data bytes and DLC {frame.remote_dlc}")
    elif n > 8:
        raise ValueError(f"{n} data bytes in a classic CAN frame")
