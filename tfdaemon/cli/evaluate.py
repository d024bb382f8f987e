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

from tfdaemon.cli._common import default_config_path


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
    p.add_argument("--seed", type=int, default=1, help="master seed (default 1)")
    p.add_argument("--jumps", type=int, default=150, help="jump-fault drives (default 150)")
    p.add_argument("--limit-jumps", type=int, default=60,
                   help="jump drives placed to make their wheel slip (default 60)")
    p.add_argument("--shifts", type=int, default=60, help="shift-fault drives (default 60)")
    p.add_argument("--hours", type=float, default=2.0,
                   help="simulated fault-free hours (default 2; the target needs 200)")
    p.add_argument("--fault-drive-s", type=float, default=40.0,
                   help="duration of a fault drive [s] (default 40)")
    p.add_argument("--free-drive-s", type=float, default=600.0,
                   help="duration of a fault-free drive [s] (default 600)")
    p.add_argument("--batch", type=int, default=4,
                   help="fault-free vehicles simulated together on one trip (default 4; "
                   "8 for long runs)")
    p.add_argument("-j", "--jobs", type=int, default=1, help="worker processes (default 1)")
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
    try:
        spec = MatrixSpec(seed=args.seed, jump_drives=args.jumps,
                          limit_jump_drives=args.limit_jumps, shift_drives=args.shifts,
                          fault_drive_s=args.fault_drive_s, hours=args.hours,
                          free_drive_s=args.free_drive_s, batch=args.batch)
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
                     overrides=parse_sets(args.set) or None, progress=progress)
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
