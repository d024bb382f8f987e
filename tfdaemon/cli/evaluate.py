"""``tfdaemon evaluate``: detection quality on a seeded, randomized scenario matrix.

Simulated drives (plant -> frames through the configured DBC -> the daemon's replay
path), scored against the plant's truth; see :mod:`tfdaemon.sim.evaluate` for the matrix,
the excitation labelling and the scoring. Prints a table, or ``--json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tfdaemon.cli._common import default_config_path

#: Matrix sizes by --profile. ``full`` gives the targets their sample sizes (issue 19).
#: Measured on seed 20261219: 358 of 1050 jumps were identifiable with |dtheta| >= 1.5
#: (most of them first-slip ones; the lumped LuGre wheel holds its bristle force at zero
#: slip, so a jump under a steady demand often makes its wheel slip only seconds later,
#: or never), and 33 of 149 shifts observable: hence 500 shift drives.
PROFILES: dict[str, dict[str, Any]] = {
    "default": {"jump_drives": 150, "limit_jump_drives": 60, "first_slip_jump_drives": 0,
                "limit_free_drives": 0, "shift_drives": 60, "hours": 2.0, "batch": 4,
                "abs_variety": False},
    "full": {"jump_drives": 150, "limit_jump_drives": 200, "first_slip_jump_drives": 700,
             "limit_free_drives": 300, "shift_drives": 500, "hours": 200.0, "batch": 8,
             "abs_variety": True},
}


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "evaluate",
        help="detection rate, latency and false alarms on a randomized scenario matrix",
        description=(
            "Run a seeded, randomized matrix of simulated drives (jump and shift faults, "
            "fault-free hours) through the daemon's replay path and score it against the "
            "plant's truth. The default matrix takes a few minutes on 2 cores; the full "
            "run of the targets is --hours 200 (hours of CPU: use -j)."
        ),
    )
    p.add_argument("-c", "--config", type=Path, default=None, help="configuration file")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value (dotted key), e.g. "
                   "--set rules.residual_threshold_rad_s=8")
    p.add_argument("--profile", choices=sorted(PROFILES), default="default",
                   help="matrix size: default (minutes), full (the targets' sample sizes: "
                   "300+ identifiable jumps, 100+ observable shifts, 200 fault-free hours, "
                   "ABS variety; hours of CPU, use -j); the flags below override it")
    p.add_argument("--seed", type=int, default=1,
                   help="master seed (default 1, a tuning seed: quote fresh ones)")
    p.add_argument("--jumps", type=int, default=None, help="jump-fault drives (default 150)")
    p.add_argument("--limit-jumps", type=int, default=None,
                   help="jump drives placed to make their wheel slip (default 60)")
    p.add_argument("--first-slip-jumps", type=int, default=None,
                   help="jump drives at the wheel's first slip after a stretch of high "
                   "demand (default 0; full: 700)")
    p.add_argument("--limit-free", type=int, default=None,
                   help="fault-free drives in which one weaker tire is driven past its "
                   "grip and slips alone (default 0; full: 300)")
    p.add_argument("--shifts", type=int, default=None, help="shift-fault drives (default 60)")
    p.add_argument("--hours", type=float, default=None,
                   help="simulated fault-free hours (default 2; the target needs 200)")
    p.add_argument("--abs-variety", action=argparse.BooleanOptionalAction, default=None,
                   help="draw each vehicle's ABS/TCS modulator (default off; full: on)")
    p.add_argument("--road-nuisances", action=argparse.BooleanOptionalAction, default=False,
                   help="the fault-free drives also meet split friction and patches of less "
                   "grip under one side (default off)")
    p.add_argument("--curves", action=argparse.BooleanOptionalAction, default=True,
                   help="drive the trips through curves and junction turns (default on; "
                   "--no-curves: straight roads, the matrix before curves)")
    p.add_argument("--tire-spread", type=float, default=0.01,
                   help="each tire's rolling radius within this fraction of the nominal "
                   "(default 0.01; 0: identical tires)")
    p.add_argument("--radii-learnt", action=argparse.BooleanOptionalAction, default=True,
                   help="start each drive with the tires' rolling radii learnt on a 5-min "
                   "cruise (default; a car in service); --no-radii-learnt: from nothing "
                   "(the first drive on new tires)")
    p.add_argument("--fault-drive-s", type=float, default=40.0,
                   help="duration of a fault drive [s] (default 40)")
    p.add_argument("--free-drive-s", type=float, default=600.0,
                   help="duration of a fault-free drive [s] (default 600)")
    p.add_argument("--batch", type=int, default=None,
                   help="fault-free vehicles simulated together on one trip (default 4; "
                   "8 for long runs)")
    p.add_argument("-j", "--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the matrix on a Dask cluster, one task per fault drive or batch "
                   "of fault-free vehicles: the scheduler's address (tcp://HOST:PORT) or its "
                   "scheduler file; the config and its DBC must be paths the workers can "
                   "read (needs tfdaemon[cluster])")
    p.add_argument("--json", action="store_true", help="the full report as one JSON object")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="also write the JSON report to this file")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.cli.replay import parse_sets
    from tfdaemon.errors import TfdError
    from tfdaemon.sim.evaluate import MatrixSpec, format_report, run_matrix

    if args.jobs < 1:
        raise TfdError(f"-j must be >= 1, got {args.jobs}")
    if args.scheduler is not None and args.jobs != 1:
        raise TfdError("-j and --scheduler: give one (the cluster's workers set the parallelism)")
    given = {"jump_drives": args.jumps, "limit_jump_drives": args.limit_jumps,
             "first_slip_jump_drives": args.first_slip_jumps,
             "limit_free_drives": args.limit_free, "shift_drives": args.shifts,
             "hours": args.hours, "batch": args.batch, "abs_variety": args.abs_variety}
    sizes = {**PROFILES[args.profile], **{k: v for k, v in given.items() if v is not None}}
    try:
        spec = MatrixSpec(seed=args.seed, fault_drive_s=args.fault_drive_s,
                          free_drive_s=args.free_drive_s, curves=args.curves,
                          road_nuisances=args.road_nuisances,
                          tire_spread=args.tire_spread, radii_learnt=args.radii_learnt,
                          **sizes)
    except ValueError as err:
        raise TfdError(f"evaluate: {err}") from err
    if args.seed < 0:
        raise TfdError("--seed must be >= 0")

    def progress(done: int, total: int) -> None:
        if not args.quiet and sys.stderr.isatty():
            sys.stderr.write(f"\revaluate: batch {done}/{total}")
            sys.stderr.flush()
            if done == total:
                sys.stderr.write("\n")

    rep = run_matrix(args.config or default_config_path(), spec, jobs=args.jobs,
                     overrides=parse_sets(args.set) or None, progress=progress,
                     scheduler=args.scheduler)
    if args.output is not None:
        try:
            args.output.write_text(json.dumps(rep, indent=1) + "\n", encoding="utf-8")
        except OSError as err:
            raise TfdError(f"{args.output}: cannot write: {err.strerror or err}") from err
    if args.json:
        sys.stdout.write(json.dumps(rep) + "\n")
    else:
        sys.stdout.write(format_report(rep) + "\n")
    return 0
