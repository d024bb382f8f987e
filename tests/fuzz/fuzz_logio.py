#!/usr/bin/env python3
"""Atheris (libFuzzer) harness for the candump -L parser and the log readers.

    python tests/fuzz/fuzz_logio.py -max_total_time=30 [corpus_dir]

Without a corpus directory it seeds one (every candump line kind, and small
.log/.asc/.blf files) in a temporary directory.

Each input is fed three ways:
  1. as text lines to ``iter_candump`` (fast path + slow path), non-strict:
     it must never raise, every line must be a frame or a counted skip, and
     every frame must be valid and survive write -> parse unchanged;
  2. line by line: the fast path must agree with ``parse_candump_line``;
  3. for about a third of the inputs, as a file to ``open_log`` as .log,
     .asc, .blf, .trc, .csv or .log.gz (picked by a leading integer): the only
     exception allowed is LogFormatError.
Any other exception or failed assertion is a finding (libFuzzer saves it).
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
from pathlib import Path

import atheris  # type: ignore[import-untyped]

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run from anywhere in the repo

with atheris.instrument_imports():
    from tfdaemon.errors import LogFormatError
    from tfdaemon.logio import (
        LogFrame,
        LogStats,
        check_frame,
        format_candump_line,
        iter_candump,
        open_log,
        parse_candump_line,
    )

_TMP = Path(tempfile.mkdtemp(prefix="fuzz_logio_"))
_EXTS = ("log", "asc", "blf", "trc", "csv", "log.gz")


def _check_candump(text: str) -> None:
    lines = text.splitlines(keepends=True)
    stats = LogStats()
    seen: list[int] = []
    frames = list(iter_candump(lines, stats=stats, on_skip=lambda n, r: seen.append(n)))
    assert stats.lines == len(lines), (stats.lines, len(lines))
    assert len(frames) + len(seen) == len(lines)
    assert stats.frames == len(frames)
    for f in frames:
        check_frame(f)
        back = parse_candump_line(format_candump_line(f), f.line)
        assert isinstance(back, LogFrame), (f, back)
        assert back._replace(t_s=0.0) == f._replace(t_s=0.0), (f, back)
        assert abs(back.t_s - f.t_s) <= 0.5e-6 + abs(f.t_s) * 1e-15, (f, back)
    for i, line in enumerate(lines, 1):
        if not line.endswith("\n"):
            continue
        fast = list(iter_candump([line], stats=LogStats()))
        slow = parse_candump_line(line, 1)
        assert fast == ([slow] if isinstance(slow, LogFrame) else []), (i, line, fast, slow)


def TestOneInput(data: bytes) -> None:
    fdp = atheris.FuzzedDataProvider(data)
    which = fdp.ConsumeIntInRange(0, 3 * len(_EXTS) - 1)
    rest = fdp.ConsumeBytes(fdp.remaining_bytes())
    _check_candump(rest.decode("ascii", errors="replace"))
    _check_candump(rest.decode("latin-1"))
    if which >= len(_EXTS):
        return
    path = _TMP / f"input.{_EXTS[which]}"
    if _EXTS[which].endswith(".gz"):
        import gzip

        path.write_bytes(gzip.compress(rest, mtime=0)[: max(10, len(rest))])
    else:
        path.write_bytes(rest)
    try:
        stream = open_log(path)
        n = sum(1 for _ in stream)
        assert stream.stats.frames == n
    except LogFormatError:
        pass


_SEED_LINES = (
    "(1436509052.249713) can0 123#DEADBEEF\n"
    "(1436509052.249714) can1 12345678#0102\n"
    "(1436509052.249715) can0 7FF#R\n(1436509052.249716) can0 001#R8\n"
    "(1436509052.249717) can0 1FFFFFFF##3" + "AA" * 12 + "\n"
    "(1436509052.249719) can0 20000080#0000000000000000\n"
    "DROPCOUNT: dropped 7 CAN frames on 'can0' socket (total drops 7)\n# c\n\n"
    "(1436509052.249723) can0 123#1122334455667788_C\n(1436509052.249727) can0 123#11 R\n"
    "(1436509052.249726) can0 123###00\n(1.5) can0 123#11223"
)


def _seed_corpus() -> str:
    """A starting corpus: every candump line kind, and one small file per format."""
    from tfdaemon.logio import iter_candump, write_log

    seeds = _TMP / "corpus"
    seeds.mkdir()
    frames = [f for f in iter_candump(_SEED_LINES.splitlines(True)) if not f.is_fd]
    for i, ext in enumerate(_EXTS):
        (seeds / f"lines-{i}").write_bytes(bytes([i]) + _SEED_LINES.encode())
        if ext in ("log", "asc", "blf"):
            write_log(_TMP / f"seed.{ext}", frames)
            (seeds / f"file-{ext}").write_bytes(bytes([i]) + (_TMP / f"seed.{ext}").read_bytes())
    return str(seeds)


def main() -> None:
    os.environ.setdefault("PYTHONHASHSEED", "0")
    logging.getLogger("can").setLevel(logging.CRITICAL)  # python-can warns per odd line
    argv = list(sys.argv)
    if not any(not a.startswith("-") for a in argv[1:]):  # no corpus given: seed one
        argv.append(_seed_corpus())
    atheris.Setup(argv, TestOneInput)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
