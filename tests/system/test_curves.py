"""Curves: the shipped ``city-junctions`` drive (fault-free, dry) through the engine.

The plant drives the car through junction turns of 8-12 m, a roundabout and a braked
bend (``path`` in the scenario), so each wheel rolls at its own ground speed while
none slips. Checked against the plant's truth, not the engine:

* against the plain median of the four wheels the outer wheels of the junction turns
  "slip" by more than ``rules.excitation_min_slip_m_s`` (so this drive can fail the
  engine: before the curve reading it excited wheels for 18 s and confirmed two lone
  slips);
* the curvature the engine reads from the wheel speeds is the path's, to within the
  wheel-speed noise and the ramps' one-frame lag;
* no wheel is excited, judged, held as implausible, or alarmed.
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


@pytest.fixture(scope="module")
def drive() -> Drive:
    return load_scenario("city-junctions").simulate()


def test_the_plain_median_would_see_slip(drive: Drive) -> None:
    cfg = load_config(CONFIG)
    r = cfg.vehicle.wheel_radius_m
    om = np.asarray(drive.truth.omega_rad_s)
    vr = np.asarray(drive.truth.vr_m_s)
    moving = r * np.median(om, axis=1) >= cfg.rules.min_speed_m_s
    apparent = np.abs(r * (np.median(om, axis=1)[:, None] - om))[moving]
    assert apparent.max() > 1.2 * cfg.rules.excitation_min_slip_m_s
    # ... while no wheel slips against its own ground speed
    assert np.abs(vr[moving]).max() < 0.2 * cfg.rules.excitation_min_slip_m_s


def test_the_engine_reads_the_curves_and_sees_no_slip(drive: Drive) -> None:
    cfg = load_config(CONFIG)
    eng = build_engine(cfg, gains=resolve_gains(cfg))[0]
    path = drive.case.path
    assert path is not None
    kappa_true = path.curvature(drive.case.duration_s)
    v_true = drive.truth.v_m_s
    tt = np.asarray(drive.truth.t_s)
    errs = []
    events = []
    for inp in drive.wheel_inputs():
        events += eng.on_inputs(inp)
        if inp.omega_rad_s[0] is None:
            continue
        k = min(len(tt) - 1, int(np.searchsorted(tt, inp.t_s)))
        if v_true[k] >= 0.5 * cfg.rules.min_speed_m_s:
            # the error as speed: what it moves a wheel's reference by
            errs.append(abs(eng.curvature_per_m - float(kappa_true(inp.t_s)))
                        * cfg.vehicle.track_m / 2 * v_true[k])
    assert max(errs) < 0.2 * cfg.rules.excitation_min_slip_m_s, max(errs)
    # the replay summary's lateral_max_m_s2: the plant's largest v^2 |kappa|
    lateral = np.asarray(v_true) ** 2 * np.abs(kappa_true(tt))
    assert eng.lateral_max_m_s2 == pytest.approx(float(lateral.max()), rel=0.03)
    assert eng.excited_s == [0.0, 0.0, 0.0, 0.0]
    assert eng.judged_s == [0.0, 0.0, 0.0, 0.0]
    assert sum(eng.lone_slips.values()) == 0
    assert eng.sensor_held_samples == [0, 0, 0, 0]
    assert sum(eng.alarms.values()) == 0
    assert [e for e in events if e.new.name.endswith("FAULT")] == []


@pytest.mark.parametrize("track_scale", [0.95, 1.05])
def test_a_geometry_five_percent_off_still_sees_no_slip(drive: Drive, track_scale: float
                                                         ) -> None:
    """The configured track and wheelbase 5 % off the car's: the side ratio is measured,
    so only the front wheels' factors take the error (through ``wheelbase / track``)."""
    cfg = load_config(CONFIG, overrides={
        "vehicle.track_m": 1.55 * track_scale, "vehicle.wheelbase_m": 2.7 / track_scale})
    eng = build_engine(cfg, gains=resolve_gains(cfg))[0]
    for inp in drive.wheel_inputs():
        eng.on_inputs(inp)
    assert eng.excited_s == [0.0, 0.0, 0.0, 0.0]
    assert sum(eng.alarms.values()) == 0


def test_the_kinematics_the_plant_drives_are_the_engines() -> None:
    """The plant (sim/profiles.py) and the engine (core/kinematics.py) compute the
    speed factors separately; they agree."""
    from tfdaemon.core.kinematics import speed_factors
    from tfdaemon.sim.profiles import wheel_speed_factors

    for kappa in (-1 / 8, -1 / 40, 0.0, 1 / 15, 1 / 300):
        plant = [float(x) for x in wheel_speed_factors(kappa, 1.55, 2.7)]
        assert list(speed_factors(kappa * 1.55 / 2, 2.7 / 1.55)) == pytest.approx(
            plant, rel=1e-12)
