"""Daemon cost: per frame, share of a core at nominal load, and sustained rate.

Prints figures, no pass/fail. Ratios are against baselines measured in the same run.

1. Per-frame cost of the daemon's frame path (``Daemon._frame``: codec, engine,
   metrics) on the frames of a simulated drive, median and p99, against
   ``cantools`` ``decode_message`` alone on the same frames.
2. Share of one core at nominal load: 4 wheels at 100 Hz on the reference DBC
   (two speed and two torque messages, 400 frames/s) plus 2000 unrelated frames/s
   that the kernel filters drop (on SocketCAN they never reach user space; here
   they are counted at the cost of a codec lookup, an upper bound).
3. Sustained rate with zero drops through the python-can ``virtual`` bus into the
   daemon's reader thread, queue and ``tick()``, as a ratio to 9,009 frames/s
   (a 1 Mbit/s classical CAN bus at 100 % load).

The frame path is also timed in a subprocess with ``TFDAEMON_PURE=1`` (every module
from its .py source): the cost without the mypyc build, as a same-run baseline.

Run: python benchmarks/bench_daemon.py      (--frame-only: part 1 only, one JSON line)
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import can

from tfdaemon._pure import build_status
from tfdaemon.app import build_engine, resolve_gains
from tfdaemon.cli.run import build_daemon
from tfdaemon.config import load_config
from tfdaemon.sim.drive import drive_frames
from tfdaemon.sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
FULL_BUS = 9009.0


def main() -> None:
    cfg = load_config(REPO / "config" / "tfdaemon.yaml")
    gains = resolve_gains(cfg)
    frames = list(drive_frames(load_scenario("paper-jump").simulate(), cfg))
    msgs = [can.Message(arbitration_id=f.arbitration_id, data=f.data, timestamp=f.t_s + 1e9,
                        is_extended_id=False) for f in frames]

    # 1. per-frame cost
    ch0 = f"bench-{time.monotonic_ns()}"
    daemon, _ = build_daemon(cfg, None, serve_metrics=False,
                             bus_factory=lambda: can.Bus(interface="virtual", channel=ch0))
    daemon.engine, _ = build_engine(cfg, gains=gains)
    daemon.pipeline.engine = daemon.engine
    daemon.wall_clock = lambda: 1e9 + daemon.clock()  # a fixed kernel-vs-monotonic offset
    daemon._update_clock_offset()
    per = []
    tick_every = 4  # the reader delivers ~4 frames per 10 ms tick at nominal load
    for k, m in enumerate(msgs):
        t0 = time.perf_counter()
        daemon._frame(m)
        if k % tick_every == tick_every - 1:
            daemon._publish_dirty()  # the gauges of the wheels these frames touched
        per.append(time.perf_counter() - t0)
    per.sort()
    med = statistics.median(per)
    p99 = per[int(0.99 * len(per))]
    if "--frame-only" in sys.argv:
        print(json.dumps({"median": med, "p99": p99, "build": build_status()}))
        return
    env = dict(os.environ, TFDAEMON_PURE="1")
    out = subprocess.run([sys.executable, __file__, "--frame-only"], env=env, check=True,
                         capture_output=True, text=True).stdout
    pure = json.loads(out.strip().splitlines()[-1])
    assert pure["build"] == "interpreted", pure
    db = cfg.db
    t0 = time.perf_counter()
    for f in frames:
        db.decode_message(f.arbitration_id, f.data)
    cantools_us = (time.perf_counter() - t0) / len(frames)
    print(f"frame path (codec + engine + metrics): median {med * 1e6:.1f} us, "
          f"p99 {p99 * 1e6:.1f} us per frame (target median <= 25 us)")
    print(f"baseline cantools decode_message alone: {cantools_us * 1e6:.2f} us per frame "
          f"(frame path = {med / cantools_us:.1f}x)")
    print(f"baseline interpreted (TFDAEMON_PURE=1): median {pure['median'] * 1e6:.1f} us, "
          f"p99 {pure['p99'] * 1e6:.1f} us (the {build_status()} build is "
          f"{pure['median'] / med:.1f}x faster)")

    # unmapped frame cost (upper bound: the kernel filters these on SocketCAN)
    junk = can.Message(arbitration_id=0x123, data=bytes(8), timestamp=1e9 + 1)
    t0 = time.perf_counter()
    for _ in range(20000):
        daemon._frame(junk)
    unmapped = (time.perf_counter() - t0) / 20000

    # 2. share of a core at nominal load (tick cost measured too, 100 ticks/s)
    t0 = time.perf_counter()
    for _ in range(2000):
        daemon.tick(0.0)
    tick = (time.perf_counter() - t0) / 2000
    mean = statistics.fmean(per)
    share = 400 * mean + 2000 * unmapped + 100 * tick
    print(f"nominal load (400 mapped + 2000 unmapped frames/s, 100 ticks/s): "
          f"{share * 100:.2f} % of one core (target < 1 %); "
          f"without the unmapped (kernel-filtered) frames {(400 * mean + 100 * tick) * 100:.2f} %")

    # 3. sustained rate with zero drops through the virtual bus
    def run_at(rate: float, seconds: float = 2.0) -> tuple[int, int, float]:
        """(sent, lost, the rate the sender reached) for one offered rate."""
        ch = f"bench-{time.monotonic_ns()}"
        d, _ = build_daemon(cfg, None, serve_metrics=False,
                            bus_factory=lambda: can.Bus(interface="virtual", channel=ch))
        d.engine, _ = build_engine(cfg, gains=gains)
        d.pipeline.engine = d.engine
        stop = threading.Event()
        d.start()
        tx = can.Bus(interface="virtual", channel=ch)
        n = int(rate * seconds)
        sent = 0

        def loop() -> None:
            while not stop.is_set():
                d.tick(0.005)

        th = threading.Thread(target=loop, daemon=True)
        th.start()
        t_start = time.perf_counter()
        for k in range(n):
            due = t_start + k / rate
            while time.perf_counter() < due:
                pass
            m = msgs[k % len(msgs)]
            tx.send(can.Message(arbitration_id=m.arbitration_id, data=m.data))
            sent += 1
        achieved = sent / (time.perf_counter() - t_start)
        time.sleep(0.3)
        stop.set()
        th.join()
        tx.shutdown()
        d.shutdown()
        return sent, d.stats.dropped + (sent - d.stats.frames), achieved

    best = 0.0
    for rate in (2000, 4000, 6000, 9009, 12000, 16000, 24000, 32000):
        sent, lost, achieved = run_at(rate)
        print(f"  virtual bus at {rate:6.0f} frames/s offered ({achieved:6.0f} reached): "
              f"sent {sent}, lost {lost}")
        if lost == 0:
            best = min(rate, achieved)
        else:
            break
        if achieved < 0.95 * rate:
            print("  (the sender, on the same 2 cores, cannot offer more)")
            break
    print(f"sustained rate with zero drops: {best:.0f} frames/s = {best / FULL_BUS:.2f} x a full "
          f"1 Mbit/s bus (target >= 1.0)")


if __name__ == "__main__":
    main()
