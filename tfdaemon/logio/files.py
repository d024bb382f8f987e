"""open_log / write_log: the format by extension, gzip, closing, atomic writes."""

from __future__ import annotations

import contextlib
import functools
import gzip
import io
import os
import shutil
from collections.abc import Collection, Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any, cast

from tfdaemon.errors import LogFormatError
from tfdaemon.logio.candump import iter_candump, write_candump
from tfdaemon.logio.frame import LogFrame, LogStats, OnSkip
from tfdaemon.logio.mf4 import iter_mf4, open_mf4_reader
from tfdaemon.logio.pycan import iter_blf, iter_text, write_asc, write_blf
from tfdaemon.logio.trc import iter_trc

__all__ = ["READ_FORMATS", "WRITE_FORMATS", "LogStream", "detect_format", "open_log", "write_log"]

#: extension (without ``.gz``) -> format name
_EXTENSIONS = {
    ".log": "candump", ".asc": "asc", ".blf": "blf", ".trc": "trc", ".csv": "csv", ".mf4": "mf4",
}
READ_FORMATS = frozenset(_EXTENSIONS.values())
WRITE_FORMATS = frozenset(("candump", "asc", "blf"))
_GZIP_LEVEL = 6
#: Longest text line read at once; longer ones are malformed (see iter_candump).
MAX_LINE = 1 << 16


def detect_format(path: str | os.PathLike[str], fmt: str | None = None) -> tuple[str, bool]:
    """``(format, gzipped)`` from the file name (``x.log``, ``x.asc.gz``, ...).

    ``fmt`` overrides the extension (``"candump"``, ``"asc"``, ...); a
    ``.gz`` suffix still means gzip.

    :raises LogFormatError: for an extension or format that is not supported.
    """
    name = os.fspath(path).lower()
    gz = name.endswith(".gz")
    if gz:
        name = name[:-3]
    if fmt is not None:
        if fmt not in READ_FORMATS:
            raise LogFormatError(f"{path}: unknown log format {fmt!r} ({sorted(READ_FORMATS)})")
        return fmt, gz
    ext = os.path.splitext(name)[1]
    found = _EXTENSIONS.get(ext)
    if found is None:
        raise LogFormatError(
            f"{path}: cannot tell the log format from {ext or 'no extension'!r}; "
            f"use one of {', '.join(sorted(_EXTENSIONS))} (optionally + .gz)"
        )
    return found, gz


class LogStream(Iterator[LogFrame]):
    """The frames of one log file, read lazily, with the file closed at the end.

    Iterate it once. ``stats`` is final when the stream is exhausted or
    closed. A context manager: ``with open_log(p) as frames: ...``.
    """

    def __init__(self, frames: Iterator[LogFrame], stats: LogStats, file: IO[Any]) -> None:
        self._frames = frames
        self._file = file
        self.stats = stats

    def __iter__(self) -> Iterator[LogFrame]:
        return self._frames  # the generator itself: no per-frame overhead

    def __next__(self) -> LogFrame:
        return next(self._frames)

    def close(self) -> None:
        """Stop reading and close the file (idempotent)."""
        close = getattr(self._frames, "close", None)
        if close is not None:
            close()
        self._file.close()

    def __enter__(self) -> LogStream:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class _Closer:
    """A file-like ``close()`` for a reader that is not a file (idempotent)."""

    def __init__(self, stop: Any) -> None:
        self._stop = stop

    def close(self) -> None:
        stop, self._stop = self._stop, None
        if stop is not None:
            stop()


def open_log(
    path: str | os.PathLike[str],
    *,
    channels: Collection[str] | None = None,
    on_skip: OnSkip | None = None,
    strict: bool = False,
    stats: LogStats | None = None,
    fmt: str | None = None,
) -> LogStream:
    """Stream the frames of a CAN log, in file order, in constant memory.

    The format comes from the extension: ``.log`` candump ``-L`` (the fast
    parser), ``.asc`` Vector ASC, ``.blf`` Vector BLF, ``.trc`` PEAK,
    ``.csv`` python-can CSV; each may be gzipped (``.log.gz``, ...); ``.mf4`` ASAM
    MDF4 bus logging (CANedge, Vector; the ``mf4`` extra; not gzipped).

    ``channels``: keep only these (others are ``other_channel`` skips).
    ``on_skip(line, reason)``: called for every line that is not a frame.
    ``strict``: raise on the first malformed line instead of skipping it.
    ``stats``: a :class:`LogStats` to fill (else a new one: ``.stats``).

    :raises LogFormatError: if the file cannot be opened or is not of its
        format (at once), or later, while iterating, when it cannot be read
        on, or when strict and a line is malformed.
    """
    kind, gz = detect_format(path, fmt)
    source = os.fspath(path)
    st = stats if stats is not None else LogStats()
    st.path = source
    if kind == "mf4":
        if gz:
            raise LogFormatError(
                f"{source}: a gzipped MDF4 file cannot be read as a stream; decompress it first")
        reader = open_mf4_reader(source)
        closer = _Closer(reader.stop)
        frames4 = iter_mf4(reader, source=source, channels=channels, on_skip=on_skip,
                           strict=strict, stats=st, on_end=closer.close)
        return LogStream(frames4, st, cast(IO[Any], closer))
    try:
        if kind == "blf":
            bf = cast(IO[bytes], gzip.open(source, "rb") if gz else open(source, "rb"))
            try:
                frames = iter_blf(
                    bf, source=source, channels=channels, on_skip=on_skip, strict=strict,
                    stats=st, on_end=bf.close,
                )  # fmt: skip
            except BaseException:
                bf.close()
                raise
            return LogStream(frames, st, bf)
        # candump is ASCII by definition (non-ASCII bytes make a line malformed);
        # the python-can formats may hold UTF-8 names and comments.
        enc = "ascii" if kind == "candump" else "utf-8"
        tf: IO[str]
        if gz:
            tf = gzip.open(source, "rt", encoding=enc, errors="replace", newline="")
        else:
            tf = open(source, encoding=enc, errors="replace", newline="")
    except OSError as exc:
        raise LogFormatError(f"{source}: cannot open: {exc.strerror or exc}") from exc
    # readline(MAX_LINE) rather than plain iteration: a corrupt file without
    # newlines must not become one giant line in memory (costs ~30 ns a line).
    lines = iter(functools.partial(tf.readline, MAX_LINE), "")
    if kind == "candump":
        gen = iter_candump(
            lines, source=source, channels=channels, on_skip=on_skip, strict=strict,
            stats=st, on_end=tf.close, max_line=MAX_LINE,
        )  # fmt: skip
    elif kind == "trc":
        gen = iter_trc(
            lines, source=source, channels=channels, on_skip=on_skip, strict=strict,
            stats=st, on_end=tf.close, max_line=MAX_LINE,
        )  # fmt: skip
    else:
        gen = iter_text(
            kind, lines, source=source, channels=channels, on_skip=on_skip, strict=strict,
            stats=st, on_end=tf.close, max_line=MAX_LINE,
        )  # fmt: skip
    return LogStream(gen, st, tf)


def write_log(
    path: str | os.PathLike[str], frames: Iterable[LogFrame], *, fmt: str | None = None
) -> int:
    """Write frames to a log whose format comes from the extension; returns the count.

    ``.log`` candump ``-L`` (exactly as candump prints it), ``.asc`` via
    ``can.ASCWriter``, ``.blf`` via ``can.BLFWriter``; ``.gz`` compresses.
    Streams (constant memory) into a temporary file beside ``path`` and
    renames it into place, so a failed write leaves no partial log.

    :raises ValueError: for a frame that cannot be stored (out-of-range ID or
        length; for .asc/.blf a channel not named ``can<k>`` or a frame
        earlier than the first).
    :raises LogFormatError: for an extension that cannot be written.
    :raises OSError: if the file cannot be written.
    """
    kind, gz = detect_format(path, fmt)
    if kind not in WRITE_FORMATS:
        raise LogFormatError(f"{path}: cannot write {kind} logs ({sorted(WRITE_FORMATS)})")
    dest = Path(path)
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.part")
    try:
        if kind == "blf":
            if gz:  # BLFWriter seeks back to write its header: compress afterwards
                plain = tmp.with_name(tmp.name + ".blf")
                try:
                    n = write_blf(os.fspath(plain), frames)
                    with open(plain, "rb") as src, _sink(tmp, dest, gz) as (_text, out):
                        shutil.copyfileobj(src, out, 1 << 20)
                finally:
                    plain.unlink(missing_ok=True)
            else:
                n = write_blf(os.fspath(tmp), frames)
        else:
            with _sink(tmp, dest, gz) as (text, _out):
                n = write_candump(text, frames) if kind == "candump" else write_asc(text, frames)
        os.replace(tmp, dest)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return n


@contextlib.contextmanager
def _sink(tmp: Path, dest: Path, gz: bool) -> Iterator[tuple[IO[str], IO[bytes]]]:
    """``(text, binary)`` views of a new file ``tmp``, gzipped if ``gz``.

    The gzip header names ``dest`` and has no time, so output is reproducible.
    Closing the text view (as python-can's writers do) closes the rest.
    """
    with contextlib.ExitStack() as stack:
        out: IO[bytes] = stack.enter_context(open(tmp, "wb"))
        if gz:
            name = dest.name[:-3] if dest.name.lower().endswith(".gz") else dest.name
            gzf = gzip.GzipFile(
                filename=name, mode="wb", compresslevel=_GZIP_LEVEL, fileobj=out, mtime=0
            )
            out = cast(IO[bytes], stack.enter_context(gzf))
        text = io.TextIOWrapper(out, encoding="ascii", newline="\n")
        stack.callback(text.close)
        yield text, out
