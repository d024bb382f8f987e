"""The breakaway test (``rules.breakaway_dtheta_min``) on two drives of the evaluation
matrix (seed 1), judged against the plant's truth.

* ``none-3.0``: hard braking on a dry road, no fault. At 140.7 s FL reaches its own
  grip limit alone (the road's theta varies per wheel) while theta_hat is a little
  below the road's theta, and the paper's rule 1 raises JUMP_FAULT on a healthy tire
  (one of the false alarms the evaluation counted). With the test the slip is counted
  ``grip_consistent`` and nothing is raised, and the theta FL broke away at is the
  plant's theta of FL (it reads 5-15 % high: the bristles do not quite reach
  ``mu_s / theta`` before the wheel lets go).
* ``jump-limit-23``: FL's theta jumps from 2.45 to 5.75 at 21.24 s in a brake
  application. The paper's rule 1 finds it at the first slip after the onset (0.18 s).
  That slip reads the demand FL carried when its grip dropped below it (3.1), not the
  new theta, and no more than FL's reading before the onset (2.7, 14 s earlier) plus
  the drift allowance, so the test does not judge it; the next slip, 0.37 s later,
  reads 5.8 and raises JUMP_FAULT 0.55 s after the onset. With the slide test (the
  default) the first slip raises it: FL slides below the friction it carried.
"""

from __future__ import annotations

import numpy as np
import pytest

from tfdaemon.app import Gains, build_engine
from tfdaemon.canio.codec import Codec
from tfdaemon.config import Config
from tfdaemon.core.params import ModelParams
from tfdaemon.replay import replay_log
from tfdaemon.sim.drive import drive_frames
from tfdaemon.sim.evaluate import PLANT_RTOL, DriveSpec, MatrixSpec, draw_drive
from tfdaemon.sim.plant import Drive, IntegratorOptions, simulate_batch

FL = 0


def _matrix_drive(cfg: Config, kind: str, index: int, vehicle: int) -> tuple[DriveSpec, Drive]:
    params = ModelParams(tire=cfg.tire, vehicle=cfg.vehicle, name="config")
    b = cfg.band
    spec = draw_drive(MatrixSpec(), params, b.theta_bar - b.dtheta_max,
                      b.theta_bar + b.dtheta_max, kind, index, vehicle)
    (drive,) = simulate_batch([spec.case], IntegratorOptions(truth_rate_hz=100.0,
                                                             rtol=PLANT_RTOL))
    return spec, drive


def _replay(cfg: Config, gains: Gains, drive: Drive, dtheta_min: float,
            slide_error: float | None = None):
    """Replay through the DBC path; returns (engine, FL alarms (t, rule), FL breakaway
    readings (t, theta_brk, theta_hat at the slip's start))."""
    import dataclasses

    rules = dataclasses.replace(cfg.rules, breakaway_dtheta_min=dtheta_min)
    if slide_error is not None:
        rules = dataclasses.replace(rules, slide_error=slide_error)
    cfg = dataclasses.replace(cfg, rules=rules)
    eng = build_engine(cfg, gains=gains)[0]
    readings: list[tuple[float, float, float]] = []
    last = [float("inf")]

    def after(t: float) -> None:
        th = eng.breakaway_theta[FL]
        if th != last[0]:
            last[0] = th
            readings.append((t, th, eng.slip_theta_hat[FL]))

    res = replay_log("matrix", Codec.from_config(cfg), eng, channel=cfg.bus.channel,
                     frames=drive_frames(drive, cfg), after_frame=after)
    alarms = [(e["t"], e.get("rule")) for e in res.events
              if e["wheel"] == "FL" and e["state"] in ("JUMP_FAULT", "SHIFT_FAULT")]
    return eng, alarms, readings


@pytest.fixture(scope="module")
def healthy(cfg: Config) -> Drive:
    spec, drive = _matrix_drive(cfg, "none", 3, 0)
    assert spec.fault is None and spec.style == "braking" and spec.road == "dry"
    return drive


def test_a_healthy_wheel_at_its_own_limit_is_not_a_jump(
    cfg: Config, gains: Gains, healthy: Drive
) -> None:
    _, alarms0, _ = _replay(cfg, gains, healthy, 0.0)
    assert alarms0 and alarms0[0][1] == "jump" and 140.5 < alarms0[0][0] < 141.5
    eng, alarms, readings = _replay(cfg, gains, healthy, cfg.rules.breakaway_dtheta_min)
    assert alarms == []
    assert eng.lone_slips["grip_consistent"] >= 1
    # the slips of the false alarm: each read close to the plant's theta of FL
    tt = np.asarray(healthy.truth.t_s)
    near = [(t, th, th0) for t, th, th0 in readings if 140.5 < t < 141.7]
    assert near
    for t, theta_brk, theta0 in near:
        truth = float(healthy.truth.theta[int(np.searchsorted(tt, t)), FL])
        assert 0.95 * truth <= theta_brk <= 1.2 * truth, (t, theta_brk, truth)
        assert theta_brk - theta0 < cfg.rules.breakaway_dtheta_min


def test_a_jump_at_the_limit_is_detected_at_the_slip_that_reads_it(
    cfg: Config, gains: Gains
) -> None:
    spec, drive = _matrix_drive(cfg, "jump-limit", 23, 0)
    f = spec.fault
    assert f is not None and f.wheel == FL and f.magnitude >= 1.5
    _, alarms0, _ = _replay(cfg, gains, drive, 0.0, slide_error=0.0)
    assert alarms0 and 0.0 < alarms0[0][0] - f.onset_s <= 0.5  # the paper's rule 1
    # the breakaway layers alone (the slide test off)
    eng, alarms, readings = _replay(cfg, gains, drive, cfg.rules.breakaway_dtheta_min,
                                    slide_error=0.0)
    assert alarms and alarms[0][1] == "jump"
    tt = np.asarray(drive.truth.t_s)
    after = [r for r in readings if f.onset_s <= r[0] <= alarms[0][0] + 1e-9]
    # the first slip after the onset reads the demand the wheel carried when its grip
    # dropped under it, no more than the reading before the onset: not judged
    before = [r for r in readings if r[0] < f.onset_s][-1]
    assert len(after) >= 2 and after[0][1] < before[1] + cfg.rules.breakaway_dtheta_min
    assert eng.lone_slips["grip_consistent"] >= 1
    # the slip that raised it read the new theta, far above the previous reading
    t_brk, theta_brk, _ = after[-1]
    truth = float(drive.truth.theta[int(np.searchsorted(tt, t_brk)), FL])
    assert 0.95 * truth <= theta_brk <= 1.2 * truth
    assert theta_brk - after[-2][1] >= cfg.rules.breakaway_dtheta_min
    assert 0.0 < alarms[0][0] - f.onset_s <= 1.0
    # with the slide test (the default), the first slip after the onset raises it: FL
    # slid below the friction it carried while it rolled
    eng, slid, readings = _replay(cfg, gains, drive, cfg.rules.breakaway_dtheta_min)
    assert slid and slid[0][1] == "jump" and eng.slide_alarms[FL] == 1
    assert 0.0 < slid[0][0] - f.onset_s < alarms[0][0] - f.onset_s
    assert slid[0][0] <= after[0][0] + 0.011  # at the first slip's confirmation
