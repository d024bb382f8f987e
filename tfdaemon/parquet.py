"""Replay results as Parquet tables (``tfdaemon replay ... --parquet OUT``).

Two tables, each one file in the directory ``OUT``, for pandas, DuckDB or Polars:

* ``events.parquet``: one row per state change of a wheel, in the order the engine
  reported them, with the log and the vehicle it belongs to: ``log, vehicle, t,
  t_rel, wheel, state, old, rule, raised_by, theta_hat, residual, value,
  threshold`` (``t`` the log's own time [s], ``t_rel`` from its first frame; the
  last five are null where the change has none: ``rule`` and ``raised_by`` name what
  raised an alarm, ``value`` and ``threshold`` what it was compared with);
* ``summaries.parquet``: one row per log and wheel: the log's frame counts and
  duration, and the wheel's samples, coverage (``excited_s``, ``judged_s``: the
  seconds it slipped and the seconds any rule judged it; a wheel never judged is
  "never looked at", not healthy), alarms by rule and by what raised them, sensor
  faults, learnt rolling radius, final state and theta_hat.

The schema is fixed (:data:`EVENT_SCHEMA`, :data:`SUMMARY_SCHEMA`), so files from many
runs concatenate. The vehicle id is the log's file name up to its first dot
(``veh-0042.2026-12-01.log.gz`` gives ``veh-0042``), or what a ``--vehicle`` regular
expression finds in the log's path (its group ``vehicle``, else its first group, else
the whole match). Each file is written to a temporary name in ``OUT`` and renamed, so
a reader never sees half a table. Needs pyarrow: the ``fleet`` extra.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tfdaemon.core.types import WHEELS
from tfdaemon.errors import TfdError

#: what to do when pyarrow is missing
FLEET_EXTRA_HINT = "--parquet needs pyarrow: pip install 'tfdaemon[fleet]'"

#: (column, arrow type name) of the events table
EVENT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("log", "string"), ("vehicle", "string"), ("t", "float64"), ("t_rel", "float64"),
    ("wheel", "string"), ("state", "string"), ("old", "string"), ("rule", "string"),
    ("raised_by", "string"), ("theta_hat", "float64"), ("residual", "float64"),
    ("value", "float64"), ("threshold", "float64"),
)

#: per-log columns of the summaries table: (column, arrow type, summary key)
_LOG_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("duration_s", "float64", "duration_s"),
    ("frames_read", "int64", "frames_read"),
    ("frames_used", "int64", "frames_used"),
    ("frames_unmapped", "int64", "frames_unmapped"),
    ("frames_other_channel", "int64", "frames_other_channel"),
)

#: per-wheel columns of the summaries table: (column, arrow type, summary key[, sub])
_WHEEL_COLUMNS: tuple[tuple[str, str, str, str | None], ...] = (
    ("wheel_samples", "int64", "wheel_samples", None),
    ("excited_s", "float64", "excited_s", None),
    ("judged_s", "float64", "judged_s", None),
    ("jump_alarms", "int64", "alarms", "jump"),
    ("shift_alarms", "int64", "alarms", "shift"),
    ("breakaway_step_alarms", "int64", "breakaway_step_alarms", None),
    ("breakaway_band_alarms", "int64", "breakaway_band_alarms", None),
    ("slide_alarms", "int64", "slide_alarms", None),
    ("sensor_faults", "int64", "sensor_faults", None),
    ("sensor_fault_s", "float64", "sensor_fault_s", None),
    ("torque_stale_samples", "int64", "torque_stale_samples", None),
    ("rolling_radius", "float64", "rolling_radius", None),
    ("final_state", "string", "final_states", None),
    ("final_theta_hat", "float64", "final_theta_hat", None),
)

#: (column, arrow type name) of the summaries table
SUMMARY_COLUMNS: tuple[tuple[str, str], ...] = (
    ("log", "string"), ("vehicle", "string"), ("wheel", "string"),
    *((c, t) for c, t, _ in _LOG_COLUMNS),
    ("frames_rejected", "int64"),
    *((c, t) for c, t, _, _ in _WHEEL_COLUMNS),
)


def vehicle_id(log: str | Path, pattern: re.Pattern[str] | None = None) -> str:
    """The vehicle a log belongs to: ``pattern``'s group ``vehicle`` (else its first
    group, else its whole match) searched in the log's path; without a pattern, the
    file name up to its first dot.

    Raises:
        TfdError: the pattern matches nothing in the path.
    """
    path = str(log)
    if pattern is None:
        name = Path(path).name
        return name.split(".", 1)[0] or name
    m = pattern.search(path)
    if m is None:
        raise TfdError(f"--vehicle {pattern.pattern!r} matches nothing in {path}")
    if "vehicle" in pattern.groupindex:
        got = m.group("vehicle")
    elif pattern.groups:
        got = m.group(1)
    else:
        got = m.group(0)
    if not got:
        raise TfdError(f"--vehicle {pattern.pattern!r} matches an empty id in {path}")
    return got


def compile_vehicle_pattern(text: str | None) -> re.Pattern[str] | None:
    """``--vehicle``'s regular expression, or a one-line error."""
    if text is None:
        return None
    try:
        return re.compile(text)
    except re.error as err:
        raise TfdError(f"--vehicle {text!r}: not a regular expression: {err}") from None


def _num(x: Any) -> float | None:
    return None if x is None else float(x)


def event_rows(log: str, vehicle: str, events: Sequence[dict[str, Any]]
               ) -> list[dict[str, Any]]:
    """The events table's rows of one log."""
    return [
        {"log": log, "vehicle": vehicle, "t": float(ev["t"]),
         "t_rel": _num(ev.get("t_rel")), "wheel": ev["wheel"], "state": ev["state"],
         "old": ev.get("old"), "rule": ev.get("rule"), "raised_by": ev.get("raised_by"),
         "theta_hat": _num(ev.get("theta_hat")), "residual": _num(ev.get("residual")),
         "value": _num(ev.get("value")), "threshold": _num(ev.get("threshold"))}
        for ev in events
    ]


def summary_rows(log: str, vehicle: str, summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The summaries table's rows of one log, one per wheel."""
    base: dict[str, Any] = {"log": log, "vehicle": vehicle}
    for col, _, key in _LOG_COLUMNS:
        base[col] = summary.get(key)
    base["frames_rejected"] = sum(summary.get("frames_rejected", {}).values())
    rows = []
    for w in WHEELS:
        row = dict(base, wheel=w)
        for col, _, key, sub in _WHEEL_COLUMNS:
            v = summary.get(key, {}).get(w)
            row[col] = v.get(sub) if sub is not None and isinstance(v, dict) else v
        rows.append(row)
    return rows


def import_pyarrow() -> Any:
    """pyarrow and pyarrow.parquet, or a TfdError saying which extra to install."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise TfdError(FLEET_EXTRA_HINT) from None
    return pa, pq


def _table(pa: Any, columns: Sequence[tuple[str, str]], rows: list[dict[str, Any]]) -> Any:
    schema = pa.schema([(name, getattr(pa, typ)()) for name, typ in columns])
    return pa.Table.from_pylist(rows, schema=schema)


def _write_atomic(pq: Any, table: Any, path: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_parquet(out_dir: Path, results: Sequence[Any],
                  pattern: re.Pattern[str] | None = None) -> tuple[Path, Path]:
    """Write ``events.parquet`` and ``summaries.parquet`` of ``results`` (replay
    results: ``.path``, ``.events``, ``.summary``) into ``out_dir`` (made if missing).
    Returns the two paths.

    Raises:
        TfdError: pyarrow is missing, ``out_dir`` cannot be made or written, or the
            ``--vehicle`` pattern finds no id in a log's path.
    """
    pa, pq = import_pyarrow()
    events: list[dict[str, Any]] = []
    summaries: list[dict[str, Any]] = []
    for res in results:
        log = str(res.path)
        veh = vehicle_id(log, pattern)
        events += event_rows(log, veh, res.events)
        summaries += summary_rows(log, veh, res.summary)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        ev_path = out_dir / "events.parquet"
        su_path = out_dir / "summaries.parquet"
        _write_atomic(pq, _table(pa, EVENT_COLUMNS, events), ev_path)
        _write_atomic(pq, _table(pa, SUMMARY_COLUMNS, summaries), su_path)
    except OSError as err:
        raise TfdError(f"--parquet {out_dir}: {err.strerror or err}") from None
    return ev_path, su_path
