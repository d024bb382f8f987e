"""Streaming CAN log I/O: candump -L, Vector ASC/BLF, PEAK TRC, python-can CSV, MDF4.

Read with :func:`open_log` (format by extension, gzip by ``.gz``, constant
memory, every line a frame or a counted skip); write with :func:`write_log`.
The candump ``-L`` parser is tfdaemon's own (the replay hot path), and so is the
PEAK TRC reader (:mod:`tfdaemon.logio.trc`, which gives what python-can's does);
the other formats go through python-can's readers and writers, made robust
(:mod:`tfdaemon.logio.pycan` says what their timestamps and channels mean).
"""

from tfdaemon.logio.candump import (
    format_candump_line,
    iter_candump,
    parse_candump_line,
    write_candump,
)
from tfdaemon.logio.files import (
    READ_FORMATS,
    WRITE_FORMATS,
    LogStream,
    detect_format,
    open_log,
    write_log,
)
from tfdaemon.logio.frame import (
    ALL_REASONS,
    BAD_DATA,
    BAD_ID,
    BAD_LENGTH,
    BAD_SYNTAX,
    BAD_TIMESTAMP,
    BENIGN_REASONS,
    BLANK,
    CAN_ERR_FLAG,
    CAN_ERR_MASK,
    COMMENT,
    DROPCOUNT,
    FD_BRS,
    FD_ESI,
    MALFORMED_REASONS,
    NON_FRAME,
    OTHER_CHANNEL,
    TRUNCATED,
    UNSUPPORTED,
    LogFrame,
    LogStats,
    OnSkip,
    Skip,
    check_frame,
)

__all__ = [
    "ALL_REASONS",
    "BAD_DATA",
    "BAD_ID",
    "BAD_LENGTH",
    "BAD_SYNTAX",
    "BAD_TIMESTAMP",
    "BENIGN_REASONS",
    "BLANK",
    "CAN_ERR_FLAG",
    "CAN_ERR_MASK",
    "COMMENT",
    "DROPCOUNT",
    "FD_BRS",
    "FD_ESI",
    "MALFORMED_REASONS",
    "NON_FRAME",
    "OTHER_CHANNEL",
    "READ_FORMATS",
    "TRUNCATED",
    "UNSUPPORTED",
    "WRITE_FORMATS",
    "LogFrame",
    "LogStats",
    "LogStream",
    "OnSkip",
    "Skip",
    "check_frame",
    "detect_format",
    "format_candump_line",
    "iter_candump",
    "open_log",
    "parse_candump_line",
    "write_candump",
    "write_log",
]
