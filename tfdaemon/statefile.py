"""Learned state on disk: atomic writes, tolerant reads.

The state (theta_hat per wheel, raised and latched alarms, alarm counts, grip readings) is
written as JSON to ``<state_dir>/state.json`` by write-to-temp, fsync, rename
and fsync of the directory, so a crash or power loss at any moment leaves
either the old or the new file, never a torn one. A corrupt file is moved
aside (``state.json.corrupt``) and reported, not fatal.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

STATE_FILE = "state.json"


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


def read_state(state_dir: Path) -> tuple[dict[str, Any] | None, str | None]:
    """Read the state; returns (data, problem). A missing file is (None, None)."""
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
        aside = path.with_name(STATE_FILE + ".corrupt")
        try:
            os.replace(path, aside)
        except OSError:
            pass
        return None, f"{path}: corrupt ({err}); moved to {aside.name}, starting fresh"
    return data, None
