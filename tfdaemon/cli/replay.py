"""``tfdaemon replay LOG...``: logged drives through the daemon's pipeline.

Offline (default): virtual time from the log, as fast as the machine allows.
``--json``: one JSON object per state change, then ``{"summary": {...}}``.
``--realtime --bus CHANNEL``: pace the frames onto a bus by their timestamps
(like canplayer) for a daemon listening there.

A log no frame could be read from (empty, or every line skipped) exits with
LogFormatError's code, one whose frames gave no wheel-speed sample with 1; either
way one line says why (skipped lines by reason and the first bad one; frames on
other channels, unmapped or rejected), after the table or the JSON.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import shutil
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from tfdaemon.cli._common import default_config_path
from tfdaemon.cluster import run_tasks
from tfdaemon.core.raisers import describe_raise
from tfdaemon.errors import LogFormatError, TfdError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("replay", help="replay logged drives (offline, or paced onto a bus)")
    p.add_argument(
        "logs",
        nargs="+",
        metavar="LOG",
        help="candump -L .log, .asc, .blf, .trc, .mf4 or .csv, optionally .gz: a path, or an "
        "fsspec URL (file://, s3://, ...: needs tfdaemon[cluster] and the URL's filesystem)",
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
    p.add_argument(
        "--parquet",
        type=Path,
        default=None,
        metavar="OUT",
        help="also write the events and the per-wheel summaries as OUT/events.parquet and "
        "OUT/summaries.parquet (needs tfdaemon[fleet])",
    )
    p.add_argument(
        "--vehicle",
        default=None,
        metavar="REGEX",
        help="with --parquet: the vehicle id, the regular expression's group 'vehicle' (or "
        "its first group) in each log's path (default: the file name up to its first dot)",
    )
    p.add_argument("-j", "--jobs", type=int, default=1, help="replay N logs in parallel")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="replay the logs on a Dask cluster, one task per log: the scheduler's address "
        "(tcp://HOST:PORT) or its scheduler file; the logs, the config and its DBC must be "
        "paths (or URLs) the workers can read (needs tfdaemon[cluster])",
    )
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


def is_url(log: str) -> bool:
    """Whether ``log`` names a log by an fsspec URL (``s3://b/x.log``,
    ``simplecache::https://...``) rather than a local path."""
    return "://" in log


@contextlib.contextmanager
def local_copy(log: str) -> Iterator[Path]:
    """The local file of ``log``: the path itself, or for a URL a copy fetched through
    fsspec into a temporary directory under the URL's file name (whose suffixes say
    the log's format), removed afterwards. A log that is not there is a TfdError."""
    if not is_url(log):
        p = Path(log)
        if not p.is_file():
            raise TfdError(f"{log}: no such log file")
        yield p
        return
    try:
        import fsspec
    except ImportError as err:
        raise TfdError(f"{log}: a log URL needs fsspec: pip install 'tfdaemon[cluster]' "
                       f"({err})") from None
    name = log.rstrip("/").rsplit("/", 1)[-1] or "log"
    with tempfile.TemporaryDirectory(prefix="tfdaemon-log-") as tmp:
        dst = Path(tmp) / name
        try:
            with fsspec.open(log, "rb") as src, dst.open("wb") as out:
                shutil.copyfileobj(src, out, 1 << 20)
        except FileNotFoundError:
            raise TfdError(f"{log}: no such log") from None
        except (OSError, ValueError, ImportError) as err:
            raise TfdError(f"{log}: cannot fetch the log: {err}") from None
        yield dst


def replay_task(shared: tuple[Any, Any, str | None, bool], log: str) -> Any:
    """One log's replay (a :func:`tfdaemon.cluster.run_tasks` task): ``shared`` is
    (config, gains, channel, trace). The result names the log as it was given."""
    from tfdaemon.app import build_engine
    from tfdaemon.canio.codec import Codec
    from tfdaemon.replay import replay_log

    cfg, gains, channel, trace = shared
    engine, _ = build_engine(cfg, gains=gains)
    codec = Codec.from_config(cfg)
    with local_copy(log) as path:
        res = replay_log(
            path, codec, engine, channel=channel, progress=True,
            trace_every_s=0.02 if trace else None,
        )
    res.path = log
    return res


def run(args: argparse.Namespace) -> int:
    from tfdaemon.app import resolve_gains, user_cache_dir

    cfg = _load(args)
    if args.realtime:
        return _realtime(args, cfg)
    channel = None if args.channel == "all" else (args.channel or cfg.bus.channel)
    gains = resolve_gains(cfg, user_cache_dir())
    trace = args.plot is not None
    if args.plot is not None and len(args.logs) > 1:
        raise TfdError("--plot takes one log")
    if args.scheduler is None:
        # before any replay: not an hour of logs, then a missing one (a cluster's
        # workers check their own paths)
        for log in args.logs:
            if not is_url(log) and not Path(log).is_file():
                raise TfdError(f"{log}: no such log file")
    elif args.jobs != 1:
        raise TfdError("-j and --scheduler: give one (the cluster's workers set the parallelism)")
    pattern = None
    if args.vehicle is not None and args.parquet is None:
        raise TfdError("--vehicle names the vehicle of --parquet's rows: give --parquet OUT")
    if args.parquet is not None:
        from tfdaemon.parquet import compile_vehicle_pattern, import_pyarrow, vehicle_id

        # before any replay: not an hour of logs, then a bad pattern or no pyarrow
        pattern = compile_vehicle_pattern(args.vehicle)
        for log in args.logs:
            vehicle_id(log, pattern)
        import_pyarrow()
    results = run_tasks(replay_task, (cfg, gains, channel, trace), args.logs, jobs=args.jobs,
                        scheduler=args.scheduler, name="replay")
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
    if args.parquet is not None:
        from tfdaemon.parquet import write_parquet

        ev_path, su_path = write_parquet(args.parquet, results, pattern)
        if not args.json:
            out.write(f"parquet written: {ev_path}, {su_path}\n")
    failures = [e for e in (nothing_replayed(r, channel) for r in results) if e is not None]
    if failures:
        # after the tables (or JSON), which say the rest; one line per failed log
        out.flush()
        raise type(failures[0])("\n".join(str(e) for e in failures))
    if args.plot is not None:
        from tfdaemon.plot import plot_replay

        plot_replay(results[0], cfg, args.plot)
        if not args.json:
            out.write(f"plot written to {args.plot}\n")
    return 0


def nothing_replayed(res: Any, channel: str | None) -> TfdError | None:
    """Why a replay judged nothing, as the error to exit with; None if it had samples.

    No frame read (an empty log, or every line skipped): a LogFormatError naming the
    skipped lines by reason and the first bad one. Frames read but none gave a
    wheel-speed sample: a TfdError with the frames by reason (other channels, IDs the
    DBC does not map, codec rejections). One line each.
    """
    s = res.summary
    log = res.path
    if "lines" in s and s["frames_read"] == 0:
        n = s["lines"]
        if n == 0:
            return LogFormatError(f"{log}: the log is empty: no frame to replay")
        first = first_bad_line(s, log)
        return LogFormatError(
            f"{log}: no CAN frame could be read: all {n} lines were skipped "
            f"({_by_reason(s.get('lines_skipped', {}))})" + (f"; {first}" if first else "")
        )
    if sum(s["wheel_samples"].values()) > 0:
        return None
    why: list[str] = []
    other = s["frames_other_channel"]
    if other:
        seen = {k: v for k, v in s.get("channels_seen", {}).items() if k != channel}
        why.append(
            f"{other} on channels other than {channel!r} (the log's others: "
            f"{_by_reason(seen)}; replay with --channel NAME or --channel all)"
        )
    if s["frames_unmapped"]:
        why.append(
            f"{s['frames_unmapped']} with an ID the DBC maps to no signal (is the config's "
            "dbc this vehicle's? --set dbc=PATH)"
        )
    rejected = s["frames_rejected"]
    if rejected:
        why.append(f"{sum(rejected.values())} rejected ({_by_reason(rejected)})")
    if s.get("values_rejected"):
        why.append(f"values rejected: {_by_reason(s['values_rejected'])}")
    if s["frames_used"]:
        why.append(f"{s['frames_used']} used that carried no wheel speed (torques only)")
    skipped = sum(s.get("lines_skipped", {}).values())
    if skipped:
        why.append(f"and {skipped} lines skipped ({_by_reason(s['lines_skipped'])})")
    return TfdError(
        f"{log}: no frame gave a wheel-speed sample: of {s['frames_read']} frames read, "
        + "; ".join(why)
    )


def first_bad_line(s: dict[str, Any], log: str) -> str:
    """``"first bad line: N (reason): what is wrong"`` of the replay summary ``s`` of
    ``log``: its first malformed line, else its first skipped one ("first skipped
    line"); "" if none was skipped. (A BLF file counts records, not lines.)"""
    from tfdaemon.logio import MALFORMED_REASONS

    first: dict[str, str] = s.get("lines_skipped_first", {})
    if not first:
        return ""
    bad = [r for r in first if r in MALFORMED_REASONS]
    reason = bad[0] if bad else next(iter(first))
    where = first[reason]  # "log:line: detail"
    unit = "record" if log.lower().endswith((".blf", ".blf.gz")) else "line"
    kind = "bad" if bad else "skipped"
    num, sep, detail = where.removeprefix(f"{log}:").partition(": ")
    if where.startswith(f"{log}:") and sep and num.isdigit():
        return f"first {kind} {unit}: {num} ({reason}): {detail}"
    return f"first {kind} {unit} ({reason}): {where}"


def _by_reason(counts: dict[str, int]) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(counts.items()))


def _total(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    keys = (
        "frames_read",
        "frames_used",
        "frames_unmapped",
        "frames_held",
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


def _per_wheel(seconds: dict[str, float]) -> str:
    return " ".join(f"{w} {v:.1f}" for w, v in seconds.items()) or "-"


def _print_table(res: Any, out: Any) -> None:
    s = res.summary
    out.write(f"== {res.path}\n")
    if res.events:
        # for an alarm, what raised it and what that compared with its threshold (the
        # residual of the moment says nothing of a breakaway alarm: it is in --json)
        out.write(f"{'t_rel [s]':>10}  {'wheel':5} {'state':13} {'theta_hat':>9}  raised by\n")
        for ev in res.events:
            by = ""
            if "rule" in ev:
                by = describe_raise(
                    ev.get("raised_by", ""),
                    _nan(ev.get("value")),
                    _nan(ev.get("threshold")),
                )
            out.write(
                f"{ev['t_rel']:10.3f}  {ev['wheel']:5} {ev['state']:13} "
                f"{_nan(ev['theta_hat']):9.3f}  {by}".rstrip() + "\n"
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
        f"judged s {_per_wheel(s.get('judged_s', {}))}; "
        f"excited s {_per_wheel(s.get('excited_s', {}))}"
        + ("  (no wheel was judged: nothing here says healthy)"
           if not any(s.get("judged_s", {}).values()) else "") + "\n"
    )
    bad = {w: n for w, n in s.get("sensor_faults", {}).items() if n}
    if bad:
        secs = s.get("sensor_fault_s", {})
        out.write("SENSOR_FAULT (wheel-speed signal implausible, not judged meanwhile): "
                  + ", ".join(f"{w} {n}x, {secs.get(w, 0):.1f} s" for w, n in bad.items())
                  + "\n")
    for line in s.get("torque_check", {}).get("findings", []):
        out.write(f"torque check: {line}\n")
    skipped = s.get("lines_skipped", {})
    if skipped:
        first = first_bad_line(s, res.path)
        out.write(
            f"lines skipped {sum(skipped.values())} ({_by_reason(skipped)})"
            + (f"; {first}" if first else "") + "\n"
        )
    for name, n in s.get("frames_fd_as_classic", {}).items():
        out.write(
            f"note: {name} is flagged CAN FD in the DBC; {n} classic frames of it were "
            f"decoded (signals.integrity.{name}.frame_format: classic says so)\n"
        )
    if "warning" in s:
        out.write(f"warning: {s['warning']}\n")


def _nan(x: float | None) -> float:
    return math.nan if x is None else x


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
        for log in args.logs:
            with local_copy(log) as path, open_log(path) as frames:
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
