"""Curves: each wheel's reference speed follows the curve the wheel speeds show.

The kinematics (:mod:`tfdaemon.core.kinematics`) are checked against an independent
construction (the distances of the four wheels from the turn's centre); the engine is
fed exact kinematic wheel speeds of a turn (10 ms frames, all four wheels in each)
and must read the curve, excite no wheel, and still see one wheel that slips in it.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from test_engine_gating import in_service

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import ConfigError, load_config
from tfdaemon.core import kinematics as kin
from tfdaemon.core.engine import Engine
from tfdaemon.core.types import WheelInputs

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
R_M = 0.3  # config/tfdaemon.yaml vehicle.wheel_radius_m
TRACK_M = 1.55  # ... vehicle.track_m
BASE_M = 2.7  # ... vehicle.wheelbase_m
DT_S = 0.01
THR_M_S = 0.5  # ... rules.excitation_min_slip_m_s


def wheel_speeds_by_geometry(v_m_s: float, radius_m: float, left: bool) -> list[float]:
    """Ground speeds of FL, FR, RL, RR [m/s] from the wheels' distances to the turn's
    centre (on the rear axle's line, ``radius_m`` from the axle centre): independent of
    the side-ratio algebra of the module under test."""
    yaw = v_m_s / radius_m
    inner, outer = radius_m - TRACK_M / 2, radius_m + TRACK_M / 2
    front_in, front_out = math.hypot(inner, BASE_M), math.hypot(outer, BASE_M)
    if left:
        return [yaw * front_in, yaw * front_out, yaw * inner, yaw * outer]
    return [yaw * front_out, yaw * front_in, yaw * outer, yaw * inner]


@pytest.mark.parametrize("radius_m", [4.0, 9.0, 50.0, 800.0])
@pytest.mark.parametrize("left", [True, False])
def test_speed_factors_match_the_geometry_and_invert(radius_m: float, left: bool) -> None:
    ground = wheel_speeds_by_geometry(1.0, radius_m, left)
    u = (1 if left else -1) * TRACK_M / (2 * radius_m)
    k = kin.speed_factors(u, BASE_M / TRACK_M)
    assert k == pytest.approx(ground, rel=1e-12)
    # each axle reads the side ratio back
    assert kin.side_ratio_rear(ground[2], ground[3]) == pytest.approx(u, rel=1e-12)
    assert kin.side_ratio_front(ground[0], ground[1], BASE_M / TRACK_M) == pytest.approx(
        u, rel=1e-9)


def test_a_straight_road_is_exactly_one_and_junk_is_no_curve() -> None:
    assert kin.speed_factors(0.0, 1.7) == (1.0, 1.0, 1.0, 1.0)
    # a dead sensor (0) reads |u| = 1, beyond any curve at any speed
    assert abs(kin.side_ratio_rear(0.0, 20.0)) == 1.0
    assert kin.side_ratio_max(0.0, TRACK_M) == pytest.approx(TRACK_M / 2 / kin.RADIUS_MIN_M)
    assert math.isnan(kin.side_ratio_front(0.0, 20.0, BASE_M / TRACK_M))
    assert math.isnan(kin.side_ratio_rear(0.0, 0.0))
    # 1.2 g at 30 m/s is a 76 m radius at the least
    v = 30.0
    assert kin.side_ratio_max(v, TRACK_M) == pytest.approx(
        TRACK_M / 2 * kin.LATERAL_G_MAX * kin.GRAVITY / v**2)


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


def engine(gains: Gains) -> Engine:
    cfg = load_config(CONFIG, overrides={"rules.arm_learning_s": 0.0})
    assert (cfg.vehicle.wheel_radius_m, cfg.vehicle.track_m, cfg.vehicle.wheelbase_m) == (
        R_M, TRACK_M, BASE_M)
    return in_service(build_engine(cfg, gains=gains)[0])


def turn(v_m_s: float, radius_of_t, t_end_s: float, slip: tuple[int, float, float, float]
         | None = None):
    """Frames at 100 Hz of a car at ``v_m_s`` on a path of radius ``radius_of_t(t)``
    (None: straight; > 0 left); ``slip``: (wheel, t0, t1, m/s) one wheel faster."""
    for n in range(round(t_end_s / DT_S)):
        t = round(n * DT_S, 6)
        rad = radius_of_t(t)
        ground = ([v_m_s] * 4 if rad is None
                  else wheel_speeds_by_geometry(v_m_s, abs(rad), rad > 0))
        if slip is not None and slip[1] <= t < slip[2]:
            ground[slip[0]] += slip[3]
        yield WheelInputs(t, tuple(g / R_M for g in ground), (-20.0, -20.0, 0.0, 0.0))


def test_a_junction_turn_excites_no_wheel(gains: Gains) -> None:
    v = 5.0
    # against the plain median the outer front wheel would "slip" (the test can fail)
    ground = wheel_speeds_by_geometry(v, 9.0, left=True)
    med = sorted(ground)[1:3]
    assert ground[1] - sum(med) / 2 > THR_M_S
    eng = engine(gains)
    # straight 2 s, turn-in over 1 s to a 9 m radius, 4 s in the turn, out over 1 s
    def radius(t: float) -> float | None:
        if t < 2.0 or t >= 8.0:
            return None
        ramp = min(1.0, t - 2.0, 8.0 - t)
        return 9.0 / max(ramp, 1e-3)
    seen_kappa = []
    for inp in turn(v, radius, 10.0):
        eng.on_inputs(inp)
        if 3.5 <= inp.t_s < 6.5:
            seen_kappa.append(eng.curvature_per_m)
    assert eng.excited_s == [0.0, 0.0, 0.0, 0.0]
    assert sum(eng.lone_slips.values()) == 0
    assert min(seen_kappa) == pytest.approx(1 / 9, rel=1e-6)
    assert max(seen_kappa) == pytest.approx(1 / 9, rel=1e-6)
    assert eng.curvature_per_m == pytest.approx(0.0, abs=1e-12)


def test_a_wheel_slipping_in_a_turn_is_seen_and_leaves_the_curve_alone(gains: Gains) -> None:
    eng = engine(gains)
    kappa = []
    # a steady right turn, 30 m at 10 m/s; the inner front wheel (FR) spins 1.5 m/s
    for inp in turn(10.0, lambda t: -30.0, 6.0, slip=(1, 3.0, 3.5, 1.5)):
        eng.on_inputs(inp)
        if 2.0 <= inp.t_s < 4.0:
            kappa.append(eng.curvature_per_m)
    assert eng.lone_slips["confirmed"] == 1
    assert eng.excited_s[1] == pytest.approx(0.5, abs=0.02)
    assert eng.excited_s[0] == eng.excited_s[2] == eng.excited_s[3] == 0.0
    assert min(kappa) == pytest.approx(-1 / 30, rel=1e-6)
    assert max(kappa) == pytest.approx(-1 / 30, rel=1e-6)


def test_the_geometry_is_validated(gains: Gains) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(CONFIG, overrides={"vehicle.track_m": 0.0})
    assert "vehicle.track_m" in str(err.value)
    eng = engine(gains)
    # the constructor's own guard, for callers without a config
    with pytest.raises(ValueError, match="track_m and wheelbase_m must be > 0"):
        Engine(eng.model, eng.band, eng.rule_params, wheelbase_m=-1.0)


def test_a_slip_growing_on_one_wheel_is_not_followed_as_a_curve(gains: Gains) -> None:
    """Fresh seed 20261226, drive none-20.2: a driven front wheel's slip grew by 0.3 m/s
    in 0.2 s on a straight highway (a TCS onset), within what steering can do. Choosing
    the axle reading nearer the last followed it to an 80 m "curve", against which the
    rolling wheels slipped, so no axle was read again and the wrong curve held: a
    false JUMP_FAULT 57 s later. The two axles disagree there, so the curve is held
    at the straight road's; once the wheel is flagged slipping, the rear axle reads it."""
    eng = engine(gains)
    v = 24.0
    kappa = []
    for n in range(round(8.0 / DT_S)):
        t = round(n * DT_S, 6)
        s = min(max(0.0, 1.5 * (t - 3.0)), 1.5) if t < 5.0 else 0.0  # FL: 0 -> 1.5 m/s
        om = ((v + s) / R_M, v / R_M, v / R_M, v / R_M)
        eng.on_inputs(WheelInputs(t, om, (-300.0, -300.0, 0.0, 0.0)))
        kappa.append(abs(eng.curvature_per_m))
    # while the slip is small the two readings agree and their mean takes half of it:
    # at most half the agreement tolerance as reference speed
    assert max(kappa) * TRACK_M / 2 * v <= 0.5 * 0.25 * THR_M_S + 1e-3, max(kappa)
    assert kappa[-1] < 1e-6
    assert eng.excited_s[1:] == [0.0, 0.0, 0.0]
    # (from 0.5 m/s of slip on; the readings' mean takes a little of it before they
    # disagree, so the excitation starts up to 0.1 s later)
    assert 2.0 - 0.5 / 1.5 - 0.12 <= eng.excited_s[0] <= 2.0 - 0.5 / 1.5 + 0.02


def test_axles_that_agree_while_one_slips_are_no_curve(gains: Gains) -> None:
    """Seed 20261227, drive none-27.5 (an ABS stop on snow, a straight road): the two
    axles' readings agreed now and then while the front axle slipped, and each such
    reading was taken for a curve of 13-80 m: against it the rear wheels "slipped",
    and a breakaway step raised JUMP_FAULT. A curve is taken from both axles only
    where it explains all four wheels."""
    eng = engine(gains)
    v = 20.0
    u = 0.02  # what both axles read in the frames below (a 39 m "curve")
    lam = BASE_M / TRACK_M
    kf = kin.speed_factors(u, lam)
    kappa = []
    for n in range(round(3.0 / DT_S)):
        t = round(n * DT_S, 6)
        if 1.0 <= t < 1.5:  # an ABS stop: three wheels slip, no axle is read
            ground = [v - 4.0, v - 4.0, v - 2.0, v - 1.0]
        elif 1.5 <= t < 2.0:  # the front axle 4 m/s slow, and both axles read u
            ground = [(v - 4.0) * kf[0], (v - 4.0) * kf[1], v * kf[2], v * kf[3]]
        else:
            ground = [v] * 4
        eng.on_inputs(WheelInputs(t, tuple(g / R_M for g in ground), (400.0,) * 4))
        kappa.append(abs(eng.curvature_per_m))
    assert kin.side_ratio_rear(kf[2], kf[3]) == pytest.approx(u)
    assert kin.side_ratio_front(kf[0], kf[1], lam) == pytest.approx(u)
    assert max(kappa) < 1e-9, max(kappa)
