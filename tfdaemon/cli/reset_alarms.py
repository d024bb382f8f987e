"""``tfdaemon reset-alarms [--wheel W ...] [--new-tire]``: clear latched alarms.

With ``rules.latch`` (the default) a raised alarm stays across restarts until it is
reset here, after the tire has been inspected or replaced. The command edits the
state file (``state.json`` in the state directory) while it holds the directory's
lock, so it refuses (exit 6) while the daemon runs: stop the service, reset, start
it again (a reset written under a running daemon would be overwritten by its next
write of the state). The alarm totals stay (they are history; Prometheus counters
never go down). ``--new-tire`` also drops what was learnt of the old tire (theta_hat
and the grip readings), so the daemon learns the new one from ``observer.theta_init``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from tfdaemon.cli._common import default_config_path
from tfdaemon.core.types import WHEELS
from tfdaemon.errors import StateInUseError, TfdError


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "reset-alarms",
        help="clear latched alarms in the state directory (the daemon stopped)",
        description=(
            "Clear latched alarms of some wheels (default: all) in the state file. The "
            "daemon must be stopped: systemctl stop tfdaemon; tfdaemon reset-alarms "
            "--wheel FL; systemctl start tfdaemon."
        ),
    )
    p.add_argument("-c", "--config", type=Path, default=None,
                   help="configuration file (for state_dir; default as for run)")
    p.add_argument("--state-dir", type=Path, default=None,
                   help="state directory (default: config state_dir, $STATE_DIRECTORY, "
                   "/var/lib/tfdaemon)")
    p.add_argument("--wheel", action="append", choices=WHEELS, default=None,
                   help="a wheel to reset; repeatable (default: all four)")
    p.add_argument("--new-tire", action="store_true",
                   help="the wheel has a new tire: also forget theta_hat and its grip readings")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tfdaemon.core.engine import reset_state
    from tfdaemon.statefile import STATE_FILE, StateLock, read_state, write_state

    state_dir = args.state_dir
    if state_dir is None:
        from tfdaemon.config import load_config

        state_dir = load_config(args.config or default_config_path()).resolve_state_dir()
    path = state_dir / STATE_FILE
    if not state_dir.is_dir():
        raise TfdError(f"{state_dir}: no such state directory")
    lock = StateLock(state_dir)
    try:
        lock.acquire()
    except StateInUseError as err:
        raise StateInUseError(
            f"{err}: stop it first (systemctl stop tfdaemon), reset, then start it again"
        ) from err
    except OSError as err:
        raise TfdError(f"{lock.path}: cannot lock: {err.strerror or err}") from err
    try:
        try:
            _owned_like_the_directory(lock.path, state_dir)
        except OSError as err:
            raise TfdError(f"{lock.path}: cannot chown: {err.strerror or err}") from err
        data, problem = read_state(state_dir, move_corrupt=False)
        if problem is not None:
            raise TfdError(problem)
        if data is None:
            print(f"{path}: no state file; nothing to reset")
            return 0
        if data.get("version") != 1:
            raise TfdError(f"{path}: not a tfdaemon state file (version 1); left as it is")
        wheels = args.wheel or list(WHEELS)
        done = reset_state(data, list(dict.fromkeys(wheels)), new_tire=args.new_tire)
        try:
            write_state(state_dir, data)
            _owned_like_the_directory(path, state_dir)
        except OSError as err:
            raise TfdError(f"{path}: cannot write: {err.strerror or err}") from err
        for line in done:
            print(line)
        return 0
    finally:
        lock.release()


def _owned_like_the_directory(path: Path, state_dir: Path) -> None:
    """Give a file root wrote the owner of the state directory.

    Run as root on a box, the command writes files the daemon's own user (systemd's
    ``DynamicUser=``, which owns ``StateDirectory=``) could not read: a 0600 file of
    root's. systemd re-owns the directory's contents only when the directory itself
    has another owner, so the daemon would start without its state (and its lock).
    """
    if os.geteuid() != 0:
        return
    d = state_dir.stat()
    st = path.stat()
    if (st.st_uid, st.st_gid) != (d.st_uid, d.st_gid):
        os.chown(path, d.st_uid, d.st_gid)

