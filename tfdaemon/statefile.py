"""Learned state on disk: atomic writes, tolerant reads.

The state (theta_hat per wheel, raised and latched alarms, alarm counts, grip readings) is
written as JSON to ``<state_dir>/state.json`` by write-to-temp, fsync, rename
and fsync of the directory, so a crash or power loss at any moment leaves
either the old or the new file, never a torn one. A corrupt file is moved
aside (``state.json.corrupt``) and reported, not fatal.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from tfdaemon.errors import StateInUseError

STATE_FILE = "state.json"
LOCK_FILE = ".lock"


def write_state(state_dir: Path, data: dict[str, Any]) -> Path:
    """Atomically replace ``state_dir/state.json``. Raises OSError on I/O failure."""
    return write_json_atomic(state_dir / STATE_FILE, data)


def write_json_atomic(target: Path, data: Any) -> Path:
    """Write JSON to ``target`` by temp file, fsync, rename, fsync of the directory.

    Raises OSError on I/O failure and ValueError for data JSON cannot hold (NaN).
    """
    state_dir = target.parent
    state_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".state.", suffix=".tmp", dir=state_dir)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=1, sort_keys=True, allow_nan=False)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    dfd = os.open(state_dir, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)
    return target


def read_state(
    state_dir: Path, move_corrupt: bool = True
) -> tuple[dict[str, Any] | None, str | None]:
    """Read the state; returns (data, problem). A missing file is (None, None).

    ``move_corrupt``: a corrupt file is moved aside so the daemon starts fresh; False
    (``tfdaemon reset-alarms``) leaves it where it is for the operator to look at.
    """
    path = state_dir / STATE_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, None
    except OSError as err:
        return None, f"{path}: cannot read: {err.strerror}"
    try:
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
    except ValueError as err:
        if not move_corrupt:
            return None, f"{path}: corrupt ({err}); left as it is"
        aside = path.with_name(STATE_FILE + ".corrupt")
        try:
            os.replace(path, aside)
        except OSError:
            pass
        return None, f"{path}: corrupt ({err}); moved to {aside.name}, starting fresh"
    return data, None


class StateLock:
    """An exclusive lock on a state directory (``flock`` on ``<state_dir>/.lock``).

    One process at a time owns the learned state: the daemon while it runs, or
    ``tfdaemon reset-alarms`` while it edits the file. Two daemons on one directory
    would overwrite each other's state, and a reset written under a running daemon
    would be overwritten by its next write. The kernel drops the lock when the
    process ends, however it ends (a SIGKILL included), so a stale lock cannot
    block a restart. The holder's PID is written into the file for the message.
    """

    def __init__(self, state_dir: Path) -> None:
        self.path = state_dir / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> None:
        """Take the lock. Raises StateInUseError if another process holds it, OSError
        if the directory or the file cannot be made."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            holder = _read_pid(fd)
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                who = f"tfdaemon process {holder}" if holder else "another tfdaemon process"
                raise StateInUseError(
                    f"state directory {self.path.parent} is in use by {who}"
                ) from err
            raise
        self._fd = fd
        try:  # only for the message of a process that finds it taken
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError:
            pass

    def release(self) -> None:
        """Drop the lock (idempotent). The file stays: removing it would race a
        process that has opened it and waits to lock it."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)

    @property
    def held(self) -> bool:
        return self._fd is not None


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None
    except OSError:
        return None
