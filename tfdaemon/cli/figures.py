"""``tfdaemon figures -o DIR``: the paper's Figs. 2-5 equivalents as PNG (needs [plot])."""

from __future__ import annotations

import argparse
from pathlib import Path

from tfdaemon.cli._common import default_config_path


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("figures", help="draw the paper's Figs. 2-5 for paper-jump/paper-shift")
    p.add_argument("-o", "--output", type=Path, default=Path("figures"), help="output directory")
    p.add_argument("-c", "--config", type=Path, default=None, help="configuration file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.config import load_config
    from tfdaemon.plot import paper_figures

    cfg = load_config(args.config or default_config_path())
    for p in paper_figures(cfg, args.output):
        print(p)
    return 0
