"""``tfdaemon calibrate``: thresholds from simulated fault-free logs, and its error paths.

The logs are two seeded fault-free drives from the evaluation matrix
(hard braking on wet and on snow: single wheels slip under ABS/TCS there, so rule 1
judges samples; 2-s blocks so that 4 minutes give enough of them), written
through the DBC as candump logs. The checks do not trust the calibration's own probe:
the written threshold is replayed with ``jump_trigger_samples: 1`` (any single judged
residual above it would raise JUMP_FAULT) and must raise nothing, and 0.999 x the
largest judged residual the probe reported must raise an alarm (so the probe saw a
value rule 1 really judged).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from tfdaemon.calibrate import MIN_BLOCKS, fit_threshold, gpd_pwm
from tfdaemon.cli import main
from tfdaemon.config import Config, load_config

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "tfdaemon.yaml"
#: Hard braking under ABS is a vehicle event by default (rules.common_mode_hold_s,
#: rules.lone_slip_min_s), and a lone slip at the wheel's own grip limit is not judged
#: (rules.breakaway_dtheta_min, and at a wheel's first slip the slide test's rolling
#: bound, rules.slide_error), so on the braking drives below rule 1 would judge almost
#: nothing; with all four off their lone slips give the judged samples these tests use.
HOLD0 = ("rules.common_mode_hold_s=0", "rules.lone_slip_min_s=0",
         "rules.breakaway_dtheta_min=0", "rules.slide_error=0")
SET_HOLD0 = [arg for kv in HOLD0 for arg in ("--set", kv)]


def _write_free_drive(cfg: Config, out: Path, *, index: int, style: str, duration: float,
                      road: str = "wet") -> None:
    import dataclasses

    import numpy as np

    from tfdaemon.core.params import ModelParams
    from tfdaemon.sim import profiles as pr
    from tfdaemon.sim.drive import write_drive
    from tfdaemon.sim.evaluate import MatrixSpec, draw_drive
    from tfdaemon.sim.plant import simulate

    params = ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config")
    spec = MatrixSpec(seed=11, free_drive_s=duration)
    # draw until the trip has the wanted style and a constant road (deterministic)
    for i in range(index, index + 200):
        d = draw_drive(spec, params, 0.5, 4.5, "none", i)
        if d.style == style and d.road == road:
            break
    else:  # pragma: no cover - the seed above gives one
        raise AssertionError("no drive of that style")
    theta = pr.ThetaSpec(pr.PiecewiseLinear.constant(pr.SURFACE_THETA[road]))
    case = dataclasses.replace(d.case, theta=(theta, theta, theta, theta))
    assert np.isfinite(case.duration_s)
    write_drive(simulate(case), cfg, out)


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    cfg = load_config(CONFIG)
    d = tmp_path_factory.mktemp("calib")
    out = [d / "braking-wet.log", d / "braking-snow.log"]
    _write_free_drive(cfg, out[0], index=0, style="braking", duration=120.0)
    _write_free_drive(cfg, out[1], index=0, style="braking", duration=120.0, road="snow")
    return out


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _jump_alarms(logs: list[Path], cfg_path: Path, capsys: pytest.CaptureFixture[str],
                 *sets: str) -> int:
    args = ["replay", *map(str, logs), "-c", str(cfg_path), "--json"]
    for s in sets:
        args += ["--set", s]
    rc, out, _ = _run(capsys, *args)
    assert rc == 0
    n = 0
    for line in out.splitlines():
        rec = json.loads(line)
        if "summary" in rec:
            n += sum(a["jump"] for a in rec["summary"]["alarms"].values())
    return n


def test_calibrate_writes_a_config_check_config_accepts_above_every_judged_residual(
    logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sub" / "calibrated.yaml"
    out.parent.mkdir()
    rc, text, err = _run(capsys, "calibrate", *map(str, logs), "-c", str(CONFIG),
                         "--block-s", "0.5", "--target-far", "1", "-o", str(out), "--json",
                         "--set", "metrics.port=9999", *SET_HOLD0)
    assert rc == 0, err
    cal = json.loads(text)
    thr = cal["values"]["rules.residual_threshold_rad_s"]
    largest = cal["residual_fit"]["largest_seen"]
    assert cal["judged_samples"] > 0 and cal["residual_fit"]["blocks"] >= MIN_BLOCKS
    assert thr >= 1.1 * largest - 1e-3 and thr >= cal["residual_fit"]["evt_value"] - 1e-3
    assert cal["theory_threshold_rad_s"] > 0
    # the written file: a full config check-config accepts, with the new value
    rc, _, err = _run(capsys, "check-config", "-c", str(out))
    assert rc == 0, err
    written = load_config(out)
    assert written.rules.residual_threshold_rad_s == pytest.approx(thr)
    assert written.dbc == load_config(CONFIG).dbc  # relative DBC path made absolute
    assert written.metrics.port == 9999  # --set values are written too
    doc = yaml.safe_load(out.read_text())
    assert doc["rules"]["residual_threshold_rad_s"] == pytest.approx(thr)
    assert out.read_text().startswith("# tfdaemon configuration written by `tfdaemon calibrate`")
    # independent check: with a 1-sample trigger, nothing judged reaches the threshold ...
    assert _jump_alarms(logs, out, capsys, "rules.jump_trigger_samples=1") == 0
    # ... and the largest judged residual the probe reported was really judged by rule 1
    assert written.rules.common_mode_hold_s == 0.0 and written.rules.lone_slip_min_s == 0.0
    assert written.rules.breakaway_dtheta_min == 0.0
    assert _jump_alarms(logs, CONFIG, capsys, "rules.jump_trigger_samples=1", *HOLD0,
                        f"rules.residual_threshold_rad_s={largest * 0.999}") >= 1
    assert _jump_alarms(logs, CONFIG, capsys, "rules.jump_trigger_samples=1", *HOLD0,
                        f"rules.residual_threshold_rad_s={largest * 1.001}") == 0


def test_calibrate_prints_values_without_output(
    logs: list[Path], capsys: pytest.CaptureFixture[str]
) -> None:
    rc, out, _ = _run(capsys, "calibrate", *map(str, logs), "--block-s", "0.5", *SET_HOLD0)
    assert rc == 0
    assert "residual_threshold_rad_s:" in out and "theory (2/r) dbar" in out


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing.log", "no such log file"),
        (lambda d: _text(d / "junk.log", "this is not a CAN log\n" * 5), "no usable frame"),
        (lambda d: _text(d / "other.log", "(1.0) can0 123#00\n(2.0) can0 124#00\n"),
         "no usable frame"),
    ],
)
def test_calibrate_bad_logs_exit_nonzero_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make: object, message: str
) -> None:
    path = make(tmp_path)  # type: ignore[operator]
    rc, _, err = _run(capsys, "calibrate", str(path))
    assert rc != 0
    assert message in err and "Traceback" not in err
    assert err.startswith("tfdaemon: error: ") and str(path) in err


def _text(p: Path, s: str) -> Path:
    p.write_text(s)
    return p


def test_calibrate_no_excitation_and_too_little_data(
    logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = load_config(CONFIG)
    calm = tmp_path / "highway.log"
    _write_free_drive(cfg, calm, index=0, style="highway", duration=30.0, road="dry")
    rc, _, err = _run(capsys, "calibrate", str(calm))
    assert rc != 0 and "no judged samples" in err and "Traceback" not in err
    rc, _, err = _run(capsys, "calibrate", *map(str, logs), "--block-s", "600", *SET_HOLD0)
    assert rc != 0 and "too little data" in err and "need at least" in err
    rc, _, err = _run(capsys, "calibrate", str(logs[0]), "--target-far", "0")
    assert rc != 0 and "--target-far must be > 0" in err


def test_gpd_fit_recovers_an_exponential_tail_and_the_threshold_formula() -> None:
    import numpy as np

    rng = np.random.default_rng(3)
    y = rng.exponential(2.0, 4000)
    sigma, xi = gpd_pwm(y.tolist())
    assert sigma == pytest.approx(2.0, rel=0.1) and abs(xi) < 0.06
    # 1000 block maxima in 10 h, exponential tail: 1 per 1000 h is about u + sigma ln(lambda_u /
    # lambda_t) with lambda_u = 200 per 10 h
    peaks = (10.0 + rng.exponential(1.0, 1000)).tolist()
    fit = fit_threshold(peaks, hours=10.0, target_per_1000h=1.0, block_s=36.0)
    expect = fit.u + fit.sigma * np.log((fit.exceedances / 10.0) / 1e-3)
    assert fit.evt_value == pytest.approx(expect, rel=0.1)
    assert fit.threshold_rad_s >= 1.1 * max(peaks)
