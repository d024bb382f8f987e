"""A launch on snow whose driven wheels spin up below the slip controller's speed.

The shipped ``launch-snow`` scenario (fault-free, theta 4 on every wheel) pulls away
from rest at 2 s; the plant's TCS acts only above 2 m/s, so the front wheels spin up
to 150 m/s of slip while the car is below ``rules.min_speed_m_s``. Two things are
checked against the plant's truth (``Drive.truth``: the bristle ``sigma0 z``, the
slip, theta), not against the engine:

* the bristle friction the observer measures through the wheel equation includes the
  viscous share: at such slips ``sigma2 vr`` is 0.1-0.28, as large as the bristle's
  own 0.13 (without it ``x1_meas`` is ``mu`` and reads the grip twice as high);
* so every grip reading of the drive, the first one read in that slide included, is
  an upper bound of the road's theta within the reading's error
  (``rules.slide_error``): the bristle bound ``|x1| <= mu_s / theta``. Without the
  viscous share the first reading was 2.2 against a true 4.0: the grip reference of
  two false breakaway-step alarms of seed 20261223 (drives none-14.6 and none-45.3,
  city, snow);
* and no wheel, all of whose sensors are good, is held as implausible while the fronts
  spin down with no torque on any wheel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tfdaemon.app import build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.sim.plant import Drive
from tfdaemon.sim.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
FRONT = (0, 1)


@pytest.fixture(scope="module")
def drive() -> Drive:
    return load_scenario("launch-snow").simulate()


@pytest.fixture(scope="module")
def replay(drive: Drive):
    """(engine, measured x1 against the truth while a front wheel is driven into a
    spin, every grip reading of the fronts as (t, wheel, theta read, true theta))."""
    cfg = load_config(CONFIG)
    eng = build_engine(cfg, gains=resolve_gains(cfg))[0]
    tt = np.asarray(drive.truth.t_s)
    x1 = np.asarray(drive.truth.z_m) * drive.case.params.tire.sigma0_per_m
    vr = np.asarray(drive.truth.vr_m_s)
    tq = np.asarray(drive.truth.torque_nm)
    th = np.asarray(drive.truth.theta)
    spin: list[tuple[float, float, float]] = []  # (x1_meas, x1 true, sigma2 vr true)
    reads: dict[tuple[int, float], tuple[float, float]] = {}
    sigma2 = cfg.tire.sigma2_s_per_m
    for inp in drive.wheel_inputs():
        eng.on_inputs(inp)
        k = min(len(tt) - 1, int(np.searchsorted(tt, inp.t_s)))
        for i in FRONT:
            obs = eng.observers[i]
            if inp.omega_rad_s[i] is not None and obs is not None:
                # driven hard (the torque, not the event reference speed, is certain)
                if abs(vr[k, i]) > 20.0 and tq[k, i] < -100.0:
                    spin.append((obs.x1_meas, x1[k, i], sigma2 * vr[k, i]))
            t_read = eng.breakaway_t_s[i]
            if t_read > -np.inf and (i, t_read) not in reads:
                kr = min(len(tt) - 1, int(np.searchsorted(tt, t_read)))
                reads[(i, t_read)] = (eng.breakaway_theta[i], th[kr, i])
    rows = [(t, i, r, tr) for (i, t), (r, tr) in sorted(reads.items(), key=lambda x: x[0][1])]
    return eng, np.array(spin), rows


def test_the_measured_bristle_friction_leaves_the_viscous_share_out(replay) -> None:
    _eng, spin, _rows = replay
    assert len(spin) >= 100, "the front wheels were not driven into a spin"
    meas, true, visc = spin.T
    assert float(np.abs(visc).max()) > 0.2  # the viscous share exceeds the bristle's
    # (within the timing of 200 Hz truth against 100 Hz samples as the TCS cuts in;
    # without the viscous share the error is the share itself, 0.28)
    err = float(np.abs(meas - true).max())
    assert err < 0.02, err


def test_every_grip_reading_is_an_upper_bound_of_the_roads_theta(replay) -> None:
    eng, _spin, rows = replay
    assert rows, "no grip reading at all"
    cfg = load_config(CONFIG)
    eps = cfg.rules.slide_error
    # the bristle bound: a reading may read less grip than the road, not more (within
    # the reading's relative error)
    worst = min(r / tr for _t, _i, r, tr in rows if r <= cfg.rules.breakaway_theta_max)
    assert worst >= 1.0 - eps, rows[:6]
    # the slide was read (the first reading, once the engine saw the car move)
    assert rows[0][0] < 4.5  # (the fronts spin down until about 5 s)
    assert sum(eng.alarms.values()) == 0


def test_no_good_sensor_is_held_as_implausible_after_the_spin(replay) -> None:
    """After the TCS cut the drive (3.4 s) no wheel carries more than torque noise while
    the fronts spin down from 150 m/s: the car still drives, so the slowest wheel is
    nearest its speed. Taking the direction from the noise's sign made the fastest,
    spinning wheel the reference now and then, and the rolling rears read 83 % off it:
    held as implausible (2 samples each here; 887 in 16 healthy city drives of seed
    20261224)."""
    eng, _spin, _rows = replay
    assert eng.sensor_held_samples == [0, 0, 0, 0]
    assert eng.sensor_faults == [0, 0, 0, 0]
