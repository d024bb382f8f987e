"""Replay speed and memory: the 1 h simulated drive and the real RAV4 log.

Prints figures, no pass/fail. Measured: ``tfdaemon.replay.replay_log``, the function
``tfdaemon replay`` runs (parse + codec + engine + events, the log streamed). Ratios
against baselines measured in the same run:

* naive: ``can.LogReader`` + cantools ``decode_message`` + the same engine (fed
  WheelInputs built from the decoded dict);
* interpreted: the same replay_log with ``TFDAEMON_PURE=1`` (every module from its
  .py source, i.e. without the mypyc build), in a subprocess.

Memory: the current RSS (/proc/self/statm) sampled every 0.2 s by a thread during the
1 h replay; it must stay flat (the log is streamed, never loaded whole).

Stages (issue 22, item 5), each measured as a cumulative pass over the same log, the
difference being the stage's cost: read (the file's lines, through gzip where it is
one), parse (``open_log``: LogFrames), decode (the codec on every frame of the bus),
engine (``replay_log`` whole: pipeline, engine, events), and the whole ``tfdaemon replay
--json`` process, start-up and output included (start-up alone: the same command on a
log of one second).

Dask (``--dask``, needs the cluster extra): the same logs replayed through
``tfdaemon.cluster.run_tasks`` in this process, in 2 local worker processes, and on a
``distributed.LocalCluster`` of 1 and 2 single-threaded workers; log-hours per wall
second and the speed-up over this process.

Run: python benchmarks/bench_replay.py [--minutes N] [--dask]   (N: length of the
simulated drive used, default 60)
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import can

from tfdaemon._pure import build_status
from tfdaemon.app import build_engine, resolve_gains
from tfdaemon.canio.codec import Codec, speed_factor_rad_s
from tfdaemon.config import load_config
from tfdaemon.core.types import WHEELS, WheelInputs
from tfdaemon.logio import open_log
from tfdaemon.replay import replay_log
from tfdaemon.sim.drive import write_drive
from tfdaemon.sim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
RAV4 = REPO.parent / "shared" / "realdata" / "toyota-rav4"
PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 1e6


def rss_now_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * PAGE_MB


def ours(cfg, gains, path: Path, channel: str, sample_rss: bool = False):
    """(wall s, log duration s, frames read, RSS samples MB) of one replay_log."""
    eng, _ = build_engine(cfg, gains=gains)
    rss: list[float] = []
    stop = threading.Event()

    def sampler() -> None:
        while not stop.wait(0.2):
            rss.append(rss_now_mb())

    th = threading.Thread(target=sampler, daemon=True)
    if sample_rss:
        th.start()
    t0 = time.perf_counter()
    res = replay_log(path, Codec.from_config(cfg), eng, channel=channel)
    wall = time.perf_counter() - t0
    stop.set()
    return wall, res.summary["duration_s"], res.summary["frames_read"], rss


def interpreted(config: Path, path: Path, channel: str, extra: dict | None = None) -> float:
    """Wall time of the same replay_log with TFDAEMON_PURE=1, in a subprocess."""
    code = (
        "import json, sys, time\n"
        "from pathlib import Path\n"
        "from tfdaemon._pure import build_status\n"
        "from tfdaemon.app import build_engine\n"
        "from tfdaemon.canio.codec import Codec\n"
        "from tfdaemon.config import load_config\n"
        "from tfdaemon.replay import replay_log\n"
        "a = json.loads(sys.argv[1])\n"
        "cfg = load_config(Path(a['config']), overrides=a['overrides'] or None)\n"
        "eng, _ = build_engine(cfg)\n"
        "t0 = time.perf_counter()\n"
        "replay_log(Path(a['log']), Codec.from_config(cfg), eng, channel=a['channel'])\n"
        "print(json.dumps({'wall': time.perf_counter() - t0, 'build': build_status()}))\n"
    )
    arg = json.dumps({"config": str(config), "log": str(path), "channel": channel,
                      "overrides": extra})
    env = dict(os.environ, TFDAEMON_PURE="1")
    out = subprocess.run([sys.executable, "-c", code, arg], env=env, check=True,
                         capture_output=True, text=True).stdout
    rec = json.loads(out.strip().splitlines()[-1])
    assert rec["build"] == "interpreted", rec
    return float(rec["wall"])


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


def _best(fn, repeats: int = 3) -> float:
    """The least wall time of ``repeats`` calls of ``fn`` (the machine is noisy)."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def stages(cfg, gains, path: Path, channel: str, cfg_path: Path,
           extra: dict | None = None, target_x: float | None = None) -> None:
    """Print the cost of each stage of a replay of ``path`` (see the module docstring);
    each figure the best of 3."""
    opener = gzip.open if path.suffix == ".gz" else open
    codec = Codec.from_config(cfg)
    res: dict[str, Any] = {}

    def read() -> None:
        with opener(path, "rb") as fh:
            res["lines"] = sum(1 for _ in fh)

    def parse() -> None:
        with open_log(path) as frames:
            res["frames"] = sum(1 for _ in frames)

    def decode() -> None:
        with open_log(path) as frames:
            for f in frames:
                if f.channel == channel:
                    codec.decode(f.arbitration_id, f.data, f.t_s, is_extended=f.is_extended,
                                 is_fd=f.is_fd, is_remote=f.is_remote, is_error=f.is_error)

    def full() -> None:
        res["dur"] = ours(cfg, gains, path, channel)[1]

    t_read, t_parse, t_decode, t_full = (_best(f) for f in (read, parse, decode, full))
    n, dur = res["frames"], res["dur"]
    sets = [a for k, v in (extra or {}).items() for a in ("--set", f"{k}={v}")]
    cmd = [sys.executable, "-m", "tfdaemon", "replay", "-c", str(cfg_path), *sets, "--json"]
    t_proc = _best(lambda: subprocess.run([*cmd, str(path)], check=True,
                                          stdout=subprocess.DEVNULL))
    with tempfile.TemporaryDirectory() as tmp:
        one = Path(tmp) / ("first-second" + "".join(path.suffixes[-2:]))
        per_s = max(1, int(res["lines"] / max(dur, 1.0)))
        with opener(path, "rb") as src, (gzip.open if one.suffix == ".gz" else open)(
                one, "wb") as dst:
            for k, line in enumerate(src):
                if k >= per_s:
                    break
                dst.write(line)
        t_start = _best(lambda: subprocess.run([*cmd, str(one)], check=True,
                                               stdout=subprocess.DEVNULL))
    rows = [("read (lines)", t_read), ("parse (open_log)", t_parse - t_read),
            ("decode (codec)", t_decode - t_parse), ("engine + events", t_full - t_decode),
            ("process: start-up", t_start), ("process: output, rest", t_proc - t_full - t_start)]
    print(f"  stages over {n} frames, {dur:.0f} s of log (best of 3; us/frame; share):")
    for name, t in rows:
        print(f"    {name:24s} {t:7.2f} s  {t / n * 1e6:6.2f} us  {t / t_proc * 100:5.1f} %")
    goal = f"; target {target_x:.0f}x" if target_x else ""
    print(f"    {'whole tfdaemon replay':24s} {t_proc:7.2f} s  {t_proc / n * 1e6:6.2f} us  "
          f"= {dur / t_proc:.0f}x real time per core{goal} (in-process replay_log "
          f"{dur / t_full:.0f}x)")


def dask_speedup(cfg, gains, logs: list[Path], channel: str) -> None:
    """Replay ``logs`` here, in 2 local processes, and on 1 and 2 Dask workers."""
    try:
        from distributed import LocalCluster
    except ImportError:
        print("Dask: the cluster extra is not installed; skipped")
        return
    from tfdaemon.cli.replay import replay_task
    from tfdaemon.cluster import run_tasks

    shared = (cfg, gains, channel, False)
    items = [str(p) for p in logs]
    hours = None
    runs: list[tuple[str, float]] = []
    for label, kw in (("this process", {}), ("2 local processes (-j 2)", {"jobs": 2})):
        t0 = time.perf_counter()
        res = run_tasks(replay_task, shared, items, **kw)
        runs.append((label, time.perf_counter() - t0))
        hours = sum(r.summary["duration_s"] for r in res) / 3600.0
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                          dashboard_address=None) as lc:
            run_tasks(replay_task, shared, items[:1], scheduler=lc.scheduler_address)  # warm
            t0 = time.perf_counter()
            run_tasks(replay_task, shared, items, scheduler=lc.scheduler_address)
            runs.append((f"Dask, {n} worker{'s' if n > 1 else ''}",
                         time.perf_counter() - t0))
    base = runs[0][1]
    print(f"Dask: {len(items)} logs, {hours:.2f} log-hours, {os.cpu_count()} cores")
    for label, t in runs:
        print(f"  {label:26s} {t:6.2f} s  {hours / t * 3600:7.0f}x real time  "
              f"speed-up {base / t:.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--dask", action="store_true", help="also the Dask speed-up")
    args = ap.parse_args()
    print(f"build: {build_status()} (setup.py compiles the hot path with mypyc)")
    cfg_path = REPO / "config" / "tfdaemon.yaml"
    cfg = load_config(cfg_path)
    gains = resolve_gains(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "highway.log"
        short = Path(tmp) / "highway-5min.log"
        sc = load_scenario("highway-1h")
        import dataclasses

        if args.minutes < 60:
            sc = dataclasses.replace(sc, case=dataclasses.replace(
                sc.case, duration_s=args.minutes * 60.0))
        t0 = time.perf_counter()
        write_drive(sc.simulate(), cfg, log)
        print(f"simulated + wrote {args.minutes:g} min highway drive "
              f"({log.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t0:.1f} s")
        with open(log) as src, open(short, "w") as dst:  # the first 5 minutes
            for k, line in enumerate(src):
                if k >= 5 * 60 * 400:
                    break
                dst.write(line)
        rss0 = rss_now_mb()
        wall, dur, n, rss = ours(cfg, gains, log, cfg.bus.channel, sample_rss=True)
        print(f"tfdaemon replay: {n} frames, {dur:.0f} s of log in {wall:.2f} s = "
              f"{dur / wall:.0f}x real time ({wall / n * 1e6:.2f} us/frame; target 1000x)")
        print(f"  RSS before {rss0:.0f} MB; during the replay min {min(rss):.0f} / max "
              f"{max(rss):.0f} MB over {len(rss)} samples (streamed: flat)")
        w5, d5, _, _ = ours(cfg, gains, short, cfg.bus.channel)
        pw = interpreted(cfg_path, short, cfg.bus.channel)
        print(f"interpreted baseline (TFDAEMON_PURE=1), first {d5:.0f} s: {d5 / pw:.0f}x "
              f"real time; the build is {pw / w5:.2f}x faster on the same log")
        nwall, ndur = naive(cfg, gains, log, cfg.bus.channel, limit_s=min(dur, 300.0))
        print(f"naive baseline (can.LogReader + cantools + engine), first {ndur:.0f} s: "
              f"{ndur / nwall:.0f}x real time; tfdaemon replay is "
              f"{(dur / wall) / (ndur / nwall):.2f}x the baseline's speed")
        stages(cfg, gains, log, cfg.bus.channel, cfg_path, target_x=3000)
        if args.dask:
            copies = [Path(tmp) / f"veh-{i}.log" for i in range(4)]
            for c in copies:
                os.link(short, c)
            dask_speedup(cfg, gains, copies, cfg.bus.channel)
    if (RAV4 / "rav4-highway-seg40.candump.log").is_file():
        over = {"dbc": str(RAV4 / "toyota_new_mc_pt_generated.dbc")}
        rcfg = load_config(REPO / "config" / "rav4.yaml", overrides=over)
        rg = resolve_gains(rcfg)
        path = RAV4 / "rav4-highway-seg40.candump.log"
        runs = [ours(rcfg, rg, path, "can0") for _ in range(3)]
        wall = min(r[0] for r in runs)
        dur, n = runs[0][1], runs[0][2]
        print(f"RAV4 full-bus log ({n} frames, {dur:.0f} s, {n / dur:.0f} frames/s): "
              f"{dur / wall:.0f}x real time ({wall / n * 1e6:.2f} us/frame; target 200x)")
        pw = interpreted(REPO / "config" / "rav4.yaml", path, "can0", over)
        print(f"  interpreted baseline {dur / pw:.0f}x real time; the build is "
              f"{pw / wall:.2f}x faster")
        stages(rcfg, rg, path, "can0", REPO / "config" / "rav4.yaml", over, target_x=1000)
        try:
            nw = min(naive(rcfg, rg, path, "can0", None)[0] for _ in range(2))
            print(f"  naive baseline {dur / nw:.0f}x real time; tfdaemon replay is "
                  f"{nw / wall:.2f}x the baseline's speed")
        except Exception as err:  # python-can's candump reader on real logs (DESIGN.md)
            print(f"  naive baseline failed on the real log: {type(err).__name__}: {err}")
    else:
        print("RAV4 log absent (../shared/realdata): skipped")


if __name__ == "__main__":
    main()
