#!/usr/bin/env python3
"""Benchmark tfdaemon's candump parser against python-can's ``can.LogReader``.

Both read the same file end to end (open, decode, parse, build one record per
frame) in the same run, interleaved ``--repeat`` times; the best run of each
is the figure least disturbed by other load on the machine, the median is
printed too. Then peak memory while streaming: Python allocations traced by
``tracemalloc`` and the process's peak RSS (``resource.getrusage``).

    python benchmarks/bench_logio.py [LOG] [--repeat 5] [--formats]

``--formats`` also times reading the same frames from .log.gz, .asc, .blf and
.trc copies (written by tfdaemon.logio.write_log; the .trc by python-can's
``can.TRCWriter``, which tfdaemon cannot write), interleaved with the candump
original ``--repeat`` times, and prints each one's best read time and its ratio
to the candump best of the same run (issue 20: .trc within 1.5x of candump).
"""

from __future__ import annotations

import argparse
import gc
import math
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import can  # noqa: E402

from tfdaemon.logio import LogStats, open_log, write_log  # noqa: E402

DEFAULT_LOG = REPO.parent / "shared" / "realdata" / "toyota-rav4" / "rav4-highway-seg40.candump.log"


def time_ours(path: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    n = 0
    for _ in open_log(path):
        n += 1
    return time.perf_counter() - t0, n


def time_python_can(path: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    n = 0
    for _ in can.LogReader(path):
        n += 1
    return time.perf_counter() - t0, n


def write_trc(path: Path, frames: list) -> int:
    """The frames as PEAK TRC 2.1 through ``can.TRCWriter`` (bus N+1 for ``can<N>``).

    TRCWriter cannot write error, remote or CAN FD frames: those are left out.
    """
    writer = can.TRCWriter(path)
    n = 0
    try:
        for f in frames:
            if f.is_error or f.is_remote or f.is_fd:
                continue
            writer.on_message_received(
                can.Message(timestamp=f.t_s, arbitration_id=f.arbitration_id,
                            is_extended_id=f.is_extended, data=f.data,
                            channel=int(f.channel[3:]))
            )  # fmt: skip
            n += 1
    finally:
        writer.stop()
    return n


def peak_memory(path: Path) -> tuple[int, int, int]:
    """(tracemalloc peak bytes, maxrss before KiB, maxrss after KiB) for one streaming pass."""
    gc.collect()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    stats = LogStats()
    for _ in open_log(path, stats=stats):
        pass
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak, rss0, rss1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("log", nargs="?", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--formats", action="store_true")
    args = ap.parse_args()
    path: Path = args.log
    if not path.exists():
        print(f"{path}: absent (the real logs live in ../shared/realdata)", file=sys.stderr)
        return 2
    size = path.stat().st_size

    # Memory first, before the timing runs have grown the heap.
    peak, rss0, rss1 = peak_memory(path)

    ours: list[float] = []
    theirs: list[float] = []
    n_ours = n_theirs = 0
    for _ in range(args.repeat):
        dt, n_ours = time_ours(path)
        ours.append(dt)
        dt, n_theirs = time_python_can(path)
        theirs.append(dt)

    def per_line(ts: list[float], n: int) -> tuple[float, float]:
        return min(ts) / n * 1e6, statistics.median(ts) / n * 1e6

    o_best, o_med = per_line(ours, n_ours)
    p_best, p_med = per_line(theirs, n_theirs)
    print(f"file: {path} ({size / 1e6:.2f} MB, {n_ours} frames)")
    print(f"python {sys.version.split()[0]}, python-can {can.__version__}, {args.repeat} runs each")
    print(f"tfdaemon.logio candump parser : {o_best:6.3f} us/line best, {o_med:6.3f} median")
    print(f"can.LogReader (python-can)    : {p_best:6.3f} us/line best, {p_med:6.3f} median")
    ratio_best, ratio_med = p_best / o_best, p_med / o_med
    print(f"speed-up (python-can / ours)  : {ratio_best:5.2f}x best, {ratio_med:5.2f}x median")
    print(f"replay rate                   : {1e6 / o_best / 1e3:.0f} k frames/s")
    print(
        f"peak memory streaming         : {peak / 1024:.0f} KiB traced by tracemalloc "
        f"(file {size / 1024:.0f} KiB); peak RSS {rss0 / 1024:.1f} -> {rss1 / 1024:.1f} MiB"
    )
    if n_ours != n_theirs:
        print(f"note: frame counts differ: ours {n_ours}, python-can {n_theirs}")

    if args.formats:
        frames = list(open_log(path))
        with tempfile.TemporaryDirectory() as tmp:
            copies: list[tuple[str, Path, float]] = []
            for ext in ("log.gz", "asc", "blf", "trc"):
                p = Path(tmp) / f"copy.{ext}"
                t0 = time.perf_counter()
                n = write_trc(p, frames) if ext == "trc" else write_log(p, frames)
                copies.append((ext, p, (time.perf_counter() - t0) / n * 1e6))
            # Interleaved with the candump original, so that each ratio compares runs
            # made under the same load; best of --repeat for each.
            best = {"candump": min(ours) / n_ours}
            for _ in range(args.repeat):
                dt, n = time_ours(path)
                best["candump"] = min(best["candump"], dt / n)
                for ext, p, _w in copies:
                    dt, n = time_ours(p)
                    best[ext] = min(best.get(ext, math.inf), dt / n)
            base = best["candump"]
            print(f"candump: read {base * 1e6:5.2f} us/frame best (the ratios' base)")
            for ext, p, w_us in copies:
                print(
                    f"{ext:7s}: write {w_us:5.2f} us/frame, read {best[ext] * 1e6:5.2f} us/frame "
                    f"best, {best[ext] / base:5.2f}x candump ({p.stat().st_size / 1e6:.2f} MB)"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
