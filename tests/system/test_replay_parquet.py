"""``tfdaemon replay ... --parquet OUT`` (issue 22, item 2): the results as data.

Two logs of two vehicles (the paper's jump drive, whose FL raises JUMP_FAULT, and its
healthy twin without the jump) replayed with ``--json`` and with ``--parquet``: the
Parquet events are the JSON events row for row, with the log and vehicle; the
summaries are one row per log and wheel, with the coverage and alarms the JSON
summary gives. Read back with pyarrow itself (the ``fleet`` extra).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from tfdaemon.cli import main
from tfdaemon.core.types import WHEELS
from tfdaemon.parquet import SUMMARY_COLUMNS, vehicle_id

from .conftest import write_two_vehicles

pq = pytest.importorskip("pyarrow.parquet", reason="the fleet extra (pyarrow) is not installed")


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory, drive: Any, cfg: Any) -> list[Path]:
    return write_two_vehicles(tmp_path_factory.mktemp("fleet"), drive, cfg)


def _json(capsys: pytest.CaptureFixture[str], logs: list[Path]) -> list[dict[str, Any]]:
    assert main(["replay", *map(str, logs), "--json"]) == 0
    return [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]


def test_the_tables_hold_what_the_json_says(
    logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = _json(capsys, logs)
    events = [x for x in lines if "state" in x]
    summaries = [x["summary"] for x in lines if "summary" in x]
    out = tmp_path / "out"
    assert main(["replay", *map(str, logs), "--parquet", str(out)]) == 0
    assert "parquet written" in capsys.readouterr().out
    ev = pq.read_table(out / "events.parquet").to_pylist()
    assert len(ev) == len(events) > 8
    for row, e in zip(ev, events, strict=True):
        assert row["vehicle"] == vehicle_id(row["log"])
        for k in ("t", "t_rel", "wheel", "state", "old", "theta_hat", "residual"):
            assert row[k] == e[k]
        for k in ("rule", "raised_by", "value", "threshold"):
            assert row[k] == e.get(k)
    alarms = [r for r in ev if r["state"] == "JUMP_FAULT"]
    assert [(r["vehicle"], r["wheel"], r["raised_by"]) for r in alarms] == [
        ("veh-0042", "FL", "breakaway_step")]
    su = pq.read_table(out / "summaries.parquet")
    assert su.column_names == [c for c, _ in SUMMARY_COLUMNS]
    rows = su.to_pylist()
    assert [(r["vehicle"], r["wheel"]) for r in rows] == [
        (v, w) for v in ("veh-0042", "veh-0043") for w in WHEELS]
    for r in rows:
        s = summaries[0 if r["vehicle"] == "veh-0042" else 1]
        w = r["wheel"]
        assert r["judged_s"] == s["judged_s"][w] and r["excited_s"] == s["excited_s"][w]
        assert r["jump_alarms"] == s["alarms"][w]["jump"]
        assert r["final_state"] == s["final_states"][w]
        assert r["frames_read"] == s["frames_read"] > 0
    # coverage tells "judged and healthy" from "never looked at"
    by = {(r["vehicle"], r["wheel"]): r for r in rows}
    assert by[("veh-0042", "FL")]["jump_alarms"] == 1
    assert by[("veh-0043", "FL")]["jump_alarms"] == 0
    assert by[("veh-0043", "FL")]["judged_s"] > 0


def test_a_vehicle_pattern_names_the_vehicle_and_a_bad_one_fails_before_any_replay(
    logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "o"
    assert main(["replay", str(logs[0]), "--parquet", str(out),
                 "--vehicle", r"veh-(?P<vehicle>\d+)"]) == 0
    capsys.readouterr()
    assert {r["vehicle"] for r in pq.read_table(out / "summaries.parquet").to_pylist()} == {
        "0042"}
    for pattern, msg in ((r"truck-(\d+)", "matches nothing in"),
                         (r"veh-(", "not a regular expression")):
        assert main(["replay", str(logs[0]), "--parquet", str(tmp_path / "x"),
                     "--vehicle", pattern]) != 0
        out_, err = capsys.readouterr()
        assert msg in err and "Traceback" not in err and out_ == ""  # before any replay
    assert not (tmp_path / "x").exists()  # nothing written
    assert main(["replay", str(logs[0]), "--vehicle", "veh"]) != 0
    assert "give --parquet OUT" in capsys.readouterr().err


def test_an_unwritable_out_is_one_line(logs: list[Path], tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["replay", str(logs[0]), "--parquet", str(blocker / "out")]) != 0
    err = capsys.readouterr().err
    assert f"--parquet {blocker / 'out'}: " in err and "Traceback" not in err


def test_the_default_vehicle_is_the_file_name_up_to_its_first_dot() -> None:
    assert vehicle_id("/logs/veh-0042.2026-12-01.log.gz") == "veh-0042"
    assert vehicle_id("drive.mf4") == "drive"
    assert vehicle_id("a/b/c/d", re.compile(r"/(b)/")) == "b"
    assert vehicle_id("a/b/c/d", re.compile(r"c/d")) == "c/d"


def test_without_the_fleet_extra_it_says_what_to_install_before_any_replay(
    logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import sys

    from tfdaemon.parquet import FLEET_EXTRA_HINT

    # pyarrow's absence, simulated: a None entry makes ``import pyarrow`` fail
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    assert main(["replay", str(logs[0]), "--parquet", str(tmp_path / "o")]) != 0
    out, err = capsys.readouterr()
    assert FLEET_EXTRA_HINT in err and out == "" and "Traceback" not in err
