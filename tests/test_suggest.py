"""``tfdaemon suggest-config``: a configuration draft from a DBC and a log.

The draft's speed mapping must be the one the shipped configs give (found by a person),
on a simulated drive through dbc/tfdaemon.dbc and on the real RAV4 and WRX logs through
opendbc's DBCs; and ``check-config`` must accept every draft.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tfdaemon.cli import main
from tfdaemon.config import load_config
from tfdaemon.suggest import tokens, wheel_of

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "realdata"


@pytest.mark.parametrize(("name", "wheel"), [
    ("WHEEL_SPEED_FL", "FL"), ("WhlFl_W_Meas", "FL"), ("WhlRr_W_Meas", "RR"),
    ("FL", "FL"), ("WHL_SPD_RL", "RL"), ("FRONT_RIGHT_SPEED", "FR"), ("LF_WHEEL", "FL"),
    ("WHEEL_SPEED", None), ("ENGINE_RPM", None), ("FL_FR_AVG", None),
])
def test_a_signal_name_says_its_wheel(name: str, wheel: str | None) -> None:
    assert wheel_of(name) == wheel, tokens(name)


def _speed_map(cfg_path: Path, **over: object) -> dict[str, tuple[str, str, str]]:
    cfg = load_config(cfg_path, overrides=over or None)
    return {s.wheel: (s.message, s.signal, s.unit) for s in cfg.signals.speed}


def _draft(tmp_path: Path, dbc: Path, log: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    out = tmp_path / "draft.yaml"
    assert main(["suggest-config", "--dbc", str(dbc), str(log), "-o", str(out)]) == 0
    assert main(["check-config", "-c", str(out), "--log", str(log)]) == 0
    capsys.readouterr()
    return out


def test_the_draft_of_a_simulated_drive_is_the_reference_mapping(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "drive.log"
    assert main(["simulate", "brake-accel", "-o", str(log)]) == 0
    out = _draft(tmp_path, REPO / "dbc" / "tfdaemon.dbc", log, capsys)
    assert _speed_map(out) == _speed_map(REPO / "config" / "tfdaemon.yaml")
    text = out.read_text()
    for w in ("FL", "FR", "RL", "RR"):  # the torque candidates, as comments
        assert f"WHEEL_TORQUE_{w} [Nm]" in text or f"WHEEL_TORQUE_{w} [N m]" in text, text
    data = yaml.safe_load(text)
    assert data["signals"]["torque"] == "none"
    assert data["signals"]["integrity"]["ABS_WHEEL_SPEEDS_F"]["period_s"] == pytest.approx(
        0.01, rel=0.01)


@pytest.mark.parametrize(("car", "folder", "dbc", "log"), [
    ("rav4", "toyota-rav4", "toyota_new_mc_pt_generated.dbc", "rav4-highway-seg40.candump.log"),
    ("wrx", "subaru-wrx", "subaru_outback_2015_generated.dbc", "wrx-allgears.candump.log"),
])
def test_the_draft_of_a_real_log_is_the_shipped_mapping(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], car: str, folder: str, dbc: str,
        log: str) -> None:
    log_path = REAL / folder / log
    if not log_path.is_file():
        pytest.skip(f"{log_path} absent: real-vehicle data lives in ../shared/realdata/")
    out = _draft(tmp_path, REAL / folder / dbc, log_path, capsys)
    shipped = _speed_map(REPO / "config" / f"{car}.yaml", dbc=str(REAL / folder / dbc))
    assert _speed_map(out) == shipped
    if car == "rav4":  # what config/rav4.yaml maps: engine torque and the engine speed
        text = out.read_text()
        assert "GAS_PEDAL.ETQREAL [Nm]" in text and "ENGINE_RPM.RPM [rpm]" in text


def test_a_log_without_the_dbcs_frames_says_so(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "other.log"
    log.write_text("(0.000000) can0 7FF#00\n(0.010000) can0 7FF#00\n")
    assert main(["suggest-config", "--dbc", str(REPO / "dbc" / "tfdaemon.dbc"), str(log)]) == 1
    err = capsys.readouterr().err
    assert "no frame of the log has an ID of a message of the DBC" in err
    assert "Traceback" not in err
