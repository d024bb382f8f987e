"""``tfdaemon replay LOG...``: logged drives through the daemon's pipeline.

Offline (default): virtual time from the log, as fast as the machine allows.
``--json``: one JSON object per state change, then ``{"summary": {...}}``.
``--realtime --bus CHANNEL``: pace the frames onto a bus by their timestamps
(like canplayer) for a daemon listening there.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tfdaemon.cli._common import default_config_path
from tfdaemon.errors import TfdError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("replay", help="replay logged drives (offline, or paced onto a bus)")
    p.add_argument(
        "logs",
        nargs="+",
        type=Path,
        metavar="LOG",
        help="candump -L .log, .asc, .blf, .trc or .csv, optionally .gz",
    )
    p.add_argument("-c", "--config", type=Path, default=None, help="configuration file")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value (dotted key), e.g. --set dbc=/path/x.dbc",
    )
    p.add_argument(
        "--channel",
        default=None,
        help="log channel to use (default: the config's bus.channel; 'all': every channel)",
    )
    p.add_argument("--json", action="store_true", help="JSON lines: events, then the summary")
    p.add_argument(
        "--plot",
        type=Path,
        default=None,
        metavar="OUT.png",
        help="plot theta_hat and the residual per wheel (needs tfdaemon[plot])",
    )
    p.add_argument("-j", "--jobs", type=int, default=1, help="replay N logs in parallel")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="pace frames onto --bus by their timestamps instead of replaying offline",
    )
    p.add_argument("--bus", default=None, help="with --realtime: the channel to send on")
    p.add_argument(
        "--interface",
        default=None,
        help="with --realtime: python-can interface (default: the config's)",
    )
    p.add_argument("--speed", type=float, default=1.0, help="with --realtime: time scale")
    p.set_defaults(func=run)


def parse_sets(items: list[str]) -> dict[str, Any]:
    import yaml

    out: dict[str, Any] = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep or not key:
            raise TfdError(f"--set {it!r}: expected KEY=VALUE")
        try:
            out[key] = yaml.safe_load(val)
        except yaml.YAMLError:
            out[key] = val
    return out


def _load(args: argparse.Namespace) -> Any:
    from tfdaemon.config import load_config

    return load_config(args.config or default_config_path(), overrides=parse_sets(args.set) or None)


def _replay_one(cfg: Any, gains: Any, path: Path, channel: str | None, trace: bool) -> Any:
    from tfdaemon.app import build_engine
    from tfdaemon.canio.codec import Codec
    from tfdaemon.replay import replay_log

    engine, _ = build_engine(cfg, gains=gains)
    codec = Codec.from_config(cfg)
    return replay_log(
        path, codec, engine, channel=channel, progress=True, trace_every_s=0.02 if trace else None
    )


def _worker(job: tuple[Path | None, dict[str, Any], Any, Path, str | None, bool]) -> Any:
    from tfdaemon.config import load_config

    cfg_path, sets, gains, path, channel, trace = job
    cfg = load_config(cfg_path or default_config_path(), overrides=sets or None)
    return _replay_one(cfg, gains, path, channel, trace)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.app import resolve_gains

    cfg = _load(args)
    if args.realtime:
        return _realtime(args, cfg)
    channel = None if args.channel == "all" else (args.channel or cfg.bus.channel)
    gains = resolve_gains(cfg)
    trace = args.plot is not None
    if args.plot is not None and len(args.logs) > 1:
        raise TfdError("--plot takes one log")
    for p in args.logs:
        if not p.is_file():
            raise TfdError(f"{p}: no such log file")
    if args.jobs > 1 and len(args.logs) > 1:
        jobs = [(args.config, parse_sets(args.set), gains, p, channel, trace) for p in args.logs]
        with ProcessPoolExecutor(max_workers=args.jobs) as ex:
            results = list(ex.map(_worker, jobs))
    else:
        results = [_replay_one(cfg, gains, p, channel, trace) for p in args.logs]
    out = sys.stdout
    for res in results:
        if args.json:
            for ev in res.events:
                out.write(json.dumps(ev) + "\n")
            out.write(json.dumps({"summary": {"log": res.path, **res.summary}}) + "\n")
        else:
            _print_table(res, out)
    if len(results) > 1:
        total = _total([r.summary for r in results])
        if args.json:
            out.write(json.dumps({"total": total}) + "\n")
        else:
            out.write(f"\nTOTAL over {len(results)} logs: " + json.dumps(total) + "\n")
    if args.plot is not None:
        from tfdaemon.plot import plot_replay

        plot_replay(results[0], cfg, args.plot)
        if not args.json:
            out.write(f"plot written to {args.plot}\n")
    return 0


def _total(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    keys = (
        "frames_read",
        "frames_used",
        "frames_unmapped",
        "frames_other_channel",
        "duration_s",
        "wall_s",
    )
    tot: dict[str, Any] = {k: sum(s.get(k, 0) or 0 for s in summaries) for k in keys}
    alarms = 0
    for s in summaries:
        for w in s["alarms"].values():
            alarms += w["jump"] + w["shift"]
    tot["alarms"] = alarms
    return tot


def _print_table(res: Any, out: Any) -> None:
    s = res.summary
    out.write(f"== {res.path}\n")
    if res.events:
        out.write(
            f"{'t_rel [s]':>10}  {'wheel':5} {'state':13} {'rule':5} {'theta_hat':>9} "
            f"{'residual':>9}\n"
        )
        for ev in res.events:
            out.write(
                f"{ev['t_rel']:10.3f}  {ev['wheel']:5} {ev['state']:13} "
                f"{ev.get('rule', ''):5} {ev['theta_hat'] or math.nan:9.3f} "
                f"{ev['residual'] or math.nan:9.3f}\n"
            )
    else:
        out.write("no state changes\n")
    rej = ", ".join(f"{k}={v}" for k, v in sorted(s["frames_rejected"].items())) or "none"
    al = ", ".join(f"{w}: jump {a['jump']} shift {a['shift']}" for w, a in s["alarms"].items())
    out.write(
        f"frames read {s['frames_read']}, used {s['frames_used']}, rejected {rej}, "
        f"unmapped {s['frames_unmapped']}, other channel {s['frames_other_channel']}\n"
        f"log {s['duration_s']:.1f} s in {s['wall_s']:.2f} s wall "
        f"({s['speed_x_realtime']}x real time); samples {s['wheel_samples']}\n"
        f"alarms {al}; final {s['final_states']}\n"
    )
    if "warning" in s:
        out.write(f"warning: {s['warning']}\n")


def _realtime(args: argparse.Namespace, cfg: Any) -> int:
    """Pace the frames onto a bus by their timestamps (canplayer-like)."""
    import can

    from tfdaemon.logio import open_log

    if not args.bus:
        raise TfdError("--realtime needs --bus CHANNEL")
    if not (args.speed > 0 and math.isfinite(args.speed)):
        raise TfdError("--speed must be > 0")
    iface = args.interface or cfg.bus.interface
    channel = None if args.channel == "all" else (args.channel or cfg.bus.channel)
    try:
        bus = can.Bus(interface=iface, channel=args.bus, fd=cfg.bus.fd)
    except (OSError, can.CanError, ValueError) as err:
        raise TfdError(f"cannot open {iface} bus {args.bus!r}: {err}") from err
    sent = skipped = 0
    try:
        for path in args.logs:
            with open_log(path) as frames:
                t_log0: float | None = None
                wall0 = time.monotonic()
                for f in frames:
                    if (channel is not None and f.channel != channel) or f.is_error:
                        skipped += 1
                        continue
                    if t_log0 is None:
                        t_log0 = f.t_s
                    due = wall0 + (f.t_s - t_log0) / args.speed
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                    msg = can.Message(
                        arbitration_id=f.arbitration_id,
                        data=f.data,
                        is_extended_id=f.is_extended,
                        is_fd=f.is_fd,
                        is_remote_frame=f.is_remote,
                        dlc=f.remote_dlc if f.is_remote else None,
                    )
                    for _ in range(100):
                        try:
                            bus.send(msg, timeout=0.01)
                            sent += 1
                            break
                        except can.CanError:
                            time.sleep(0.001)  # TX queue full: retry briefly
    finally:
        bus.shutdown()
    print(f"sent {sent} frames onto {args.bus} ({skipped} skipped)", file=sys.stderr)
    return 0
