"""``tfdaemon suggest-config --dbc CAR.dbc LOG [-o DRAFT.yaml] [--channel CH]``.

Scans a log through a DBC and writes a configuration draft that ``tfdaemon
check-config`` accepts: the four wheel speeds that agree while the car moves, the torque
and engine-speed candidates as comments, the messages' periods (:mod:`tfdaemon.suggest`).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from tfdaemon.errors import TfdError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "suggest-config",
        help="a configuration draft from a DBC and a log (which signals are the wheel speeds)",
        description=(
            "Read LOG through the DBC and write a draft configuration: the wheel-speed "
            "mapping (four signals that agree while the car moves), torque and engine-speed "
            "candidates as comments, the message periods. check-config accepts the draft."
        ),
    )
    p.add_argument("log", type=Path, help="a CAN log of the car driving")
    p.add_argument("--dbc", type=Path, required=True, help="the vehicle's DBC")
    p.add_argument("-o", "--output", type=Path, default=None,
                   help="write the draft here (default: standard output)")
    p.add_argument("--channel", default=None,
                   help="the log's bus to read (default: the one with the most DBC frames)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.config import _cantools_load
    from tfdaemon.logio import open_log
    from tfdaemon.suggest import draft_yaml, scan

    dbc: Path = args.dbc
    if not dbc.is_file():
        raise TfdError(f"{dbc}: no such DBC file")
    if not args.log.is_file():
        raise TfdError(f"{args.log}: no such log file")
    strict = True
    try:
        db, _ = _cantools_load(dbc, True)
    except Exception:
        strict = False
        try:
            db, _ = _cantools_load(dbc, False)
        except Exception as err:
            raise TfdError(f"{dbc}: cantools cannot load it: {err}") from None
    if not db.messages:
        raise TfdError(f"{dbc}: the DBC defines no messages")
    with open_log(args.log) as frames:
        draft = scan(db, frames, args.channel)
    where = args.output.parent if args.output is not None else Path.cwd()
    # relative to the draft (as config paths are) when the DBC lies beside or below it
    rel = os.path.relpath(dbc.resolve(), where.resolve())
    ref = str(dbc.resolve()) if rel.startswith("..") else rel
    text = draft_yaml(draft, ref, strict, str(args.log))
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.write_text(text, encoding="utf-8")
        print(f"draft written to {args.output}: speeds "
              + ", ".join(f"{w} {m}.{s} [{u}]" for w, (m, s, u) in draft.speed.items()),
              file=sys.stderr)
    return 0
