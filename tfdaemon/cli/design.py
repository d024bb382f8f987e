"""``tfdaemon design``: observer gains from Theorem 1 (placeholder until design lands)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("design", help="design observer gains (Theorem 1) and print them")
    p.add_argument("--paper", action="store_true", help="use the paper's printed matrices")
    p.add_argument("-c", "--config", help="configuration file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=lambda args: 2)
