"""The ``tfdaemon`` command line: one module per subcommand.

Each subcommand module defines ``register(subparsers)`` which adds its parser and
sets ``func`` (taking the parsed args, returning an exit code). Errors a user can
cause are :class:`tfdaemon.errors.TfdError` and are printed without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from tfdaemon import __version__
from tfdaemon.errors import TfdError

#: Subcommand modules under tfdaemon.cli, in help order.
SUBCOMMANDS: tuple[str, ...] = (
    "run",
    "demo",
    "replay",
    "simulate",
    "design",
    "figures",
    "check_config",
    "evaluate",
    "calibrate",
    "reset_alarms",
    "suggest_config",
)


class _Version(argparse.Action):
    """``--version``: the version and whether the hot path runs compiled (mypyc)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kw: object) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *_args: object) -> None:
        from tfdaemon._pure import build_status

        print(f"tfdaemon {__version__} ({build_status()} build)")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tfdaemon",
        description="Tire fault detection from ABS wheel speed and torque "
        "(LuGre adaptive observer).",
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"tfdaemon.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except TfdError as err:
        for line in str(err).splitlines() or [type(err).__name__]:
            print(f"tfdaemon: error: {line}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
