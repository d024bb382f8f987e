"""``tfdaemon simulate SCENARIO -o OUT``: a simulated drive written as a CAN log."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tfdaemon.cli._common import default_config_path


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("simulate", help="simulate a scenario and write it as a CAN log")
    p.add_argument(
        "scenario",
        help="a scenario file, or the name of a shipped one (tfdaemon simulate --list)",
        nargs="?",
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        help="output log: .log (candump -L), .asc or .blf, optionally .gz",
    )
    p.add_argument("-c", "--config", type=Path, default=None, help="configuration file")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--list", action="store_true", help="list the shipped scenarios")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.config import load_config
    from tfdaemon.errors import TfdError
    from tfdaemon.sim.drive import write_drive
    from tfdaemon.sim.scenario import first_sentence, list_scenarios, load_scenario, wrap_text

    if args.list:
        # each scenario's first sentence, whole, wrapped under its column
        for name in list_scenarios():
            sc = load_scenario(name)
            head = f"{name:16} {sc.duration_s:7.0f} s  "
            print(wrap_text(first_sentence(sc.description), " " * len(head), head))
        return 0
    if not args.scenario or not args.output:
        raise TfdError("simulate needs SCENARIO and -o OUT (or --list)")
    cfg = load_config(args.config or default_config_path())
    sc = load_scenario(args.scenario)
    if args.seed is not None:
        sc = sc.with_seed(args.seed)
    t0 = time.perf_counter()
    drive = sc.simulate()
    t1 = time.perf_counter()
    try:
        n = write_drive(drive, cfg, args.output)
    except (OSError, ValueError) as err:
        raise TfdError(f"{args.output}: cannot write: {err}") from err
    t2 = time.perf_counter()
    print(
        f"{sc.name}: {sc.duration_s:.0f} s simulated in {t1 - t0:.1f} s; {n} frames written to "
        f"{args.output} in {t2 - t1:.1f} s",
        file=sys.stderr,
    )
    return 0
