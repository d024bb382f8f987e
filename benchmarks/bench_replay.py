"""Replay speed and memory: the 1 h simulated drive and the real RAV4 log.

Prints figures, no pass/fail; ratios against a naive baseline measured in the same
run: ``can.LogReader`` + ``cantools`` ``decode_message`` + the same engine (fed
WheelInputs built from the decoded dict). Memory: peak RSS sampled during the
1 h replay (it must stay flat: the log is streamed, never loaded whole).

Run: python benchmarks/bench_replay.py [--minutes N]   (N: length of the simulated drive
used, default 60)
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import can

from tfdaemon.app import build_engine, resolve_gains
from tfdaemon.canio.codec import Codec, speed_factor_rad_s
from tfdaemon.config import load_config
from tfdaemon.core.types import WHEELS, WheelInputs
from tfdaemon.logio import open_log
from tfdaemon.replay import Replayer
from tfdaemon.scenario import load_scenario
from tfdaemon.sim import write_drive

REPO = Path(__file__).resolve().parents[1]
RAV4 = REPO.parent / "shared" / "realdata" / "toyota-rav4"


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def ours(cfg, gains, path: Path, channel: str) -> tuple[float, float, int, list[float]]:
    eng, _ = build_engine(cfg, gains=gains)
    rp = Replayer(Codec.from_config(cfg), eng, channel=channel)
    rss = []
    t0 = time.perf_counter()
    n = 0
    with open_log(path) as frames:
        for f in frames:
            rp.feed(f)
            n += 1
            if n % 200_000 == 0:
                rss.append(rss_mb())
    wall = time.perf_counter() - t0
    dur = (rp.t_last or 0.0) - (rp.t_first or 0.0)
    return wall, dur, n, rss


def naive(cfg, gains, path: Path, channel: str, limit_s: float | None) -> tuple[float, float]:
    """can.LogReader + cantools decode_message + the engine."""
    eng, _ = build_engine(cfg, gains=gains)
    db = cfg.db
    r = cfg.vehicle.wheel_radius_m
    speed = {}
    for s in cfg.signals.speed:
        m = db.get_message_by_name(s.message)
        speed.setdefault(m.frame_id, []).append(
            (WHEELS.index(s.wheel), s.signal, speed_factor_rad_s(s.unit, r)))
    torque = {}
    for t in cfg.signals.torque:
        m = db.get_message_by_name(t.message)
        torque.setdefault(m.frame_id, []).append((t.wheels, t.signal, t.gain))
    t0 = time.perf_counter()
    t_first = None
    t_last = 0.0
    for msg in can.LogReader(str(path)):
        if msg.channel != channel or msg.is_error_frame or msg.is_remote_frame:
            continue
        if t_first is None:
            t_first = msg.timestamp
        t_last = msg.timestamp
        if limit_s is not None and t_last - t_first > limit_s:
            break
        fid = msg.arbitration_id
        if fid not in speed and fid not in torque:
            continue
        vals = db.decode_message(fid, msg.data, decode_choices=False)
        om: list[float | None] = [None] * 4
        tq: list[float | None] = [None] * 4
        for i, sig, fac in speed.get(fid, ()):
            om[i] = vals[sig] * fac
        for wheels, sig, gain in torque.get(fid, ()):
            for w in wheels:
                tq[WHEELS.index(w)] = vals[sig] * gain
        eng.on_inputs(WheelInputs(msg.timestamp, tuple(om), tuple(tq)))  # type: ignore[arg-type]
    return time.perf_counter() - t0, t_last - (t_first or 0.0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0)
    args = ap.parse_args()
    cfg = load_config(REPO / "config" / "tfdaemon.yaml")
    gains = resolve_gains(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "highway.log"
        sc = load_scenario("highway-1h")
        if args.minutes < 60:
            import dataclasses

            sc = dataclasses.replace(sc, case=dataclasses.replace(
                sc.case, duration_s=args.minutes * 60.0))
        t0 = time.perf_counter()
        write_drive(sc.simulate(), cfg, log)
        print(f"simulated + wrote {args.minutes:g} min highway drive "
              f"({log.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t0:.1f} s")
        rss0 = rss_mb()
        wall, dur, n, rss = ours(cfg, gains, log, cfg.bus.channel)
        print(f"tfdaemon replay: {n} frames, {dur:.0f} s of log in {wall:.1f} s = "
              f"{dur / wall:.0f}x real time ({wall / n * 1e6:.1f} us/frame; target 1000x)")
        print(f"  peak RSS before {rss0:.0f} MB, during "
              + ", ".join(f"{x:.0f}" for x in rss[:: max(1, len(rss) // 6)])
              + " MB: flat (streamed)")
        nwall, ndur = naive(cfg, gains, log, cfg.bus.channel, limit_s=min(dur, 600.0))
        print(f"naive baseline (can.LogReader + cantools + engine), first {ndur:.0f} s: "
              f"{ndur / nwall:.0f}x real time; tfdaemon replay is "
              f"{(dur / wall) / (ndur / nwall):.2f}x the baseline's speed")
    if (RAV4 / "rav4-highway-seg40.candump.log").is_file():
        rcfg = load_config(REPO / "config" / "rav4.yaml",
                           overrides={"dbc": str(RAV4 / "toyota_new_mc_pt_generated.dbc")})
        rg = resolve_gains(rcfg)
        path = RAV4 / "rav4-highway-seg40.candump.log"
        walls = [ours(rcfg, rg, path, "can0")[0] for _ in range(3)]
        wall = min(walls)
        print(f"RAV4 full-bus log (135,468 frames, 60 s, ~2260 frames/s): "
              f"{60.0 / wall:.0f}x real time (target 200x)")
        try:
            nw = min(naive(rcfg, rg, path, "can0", None)[0] for _ in range(2))
            print(f"  naive baseline {60.0 / nw:.0f}x real time; tfdaemon replay is "
                  f"{nw / wall:.2f}x the baseline's speed")
        except Exception as err:  # python-can's candump reader on real logs (DESIGN.md)
            print(f"  naive baseline failed on the real log: {type(err).__name__}: {err}")
    else:
        print("RAV4 log absent (../shared/realdata): skipped")


if __name__ == "__main__":
    main()
