"""The plant simulator: accuracy against scipy, physical invariants, sensors, frames."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from tfdaemon.core.model import stribeck_g
from tfdaemon.core.params import GRAVITY_M_S2, PASSENGER_CAR, ModelParams
from tfdaemon.core.types import WheelInputs
from tfdaemon.sim.plant import (
    Drive,
    DriverSpec,
    IntegratorOptions,
    PlantCase,
    SensorSpec,
    SlipControl,
    SpeedSensorSpec,
    TorqueSensorSpec,
    iter_wheel_inputs,
    simulate,
    simulate_batch,
)
from tfdaemon.sim.profiles import (
    SPEED_FACTOR_TOL,
    Hold,
    Jump,
    PathSpec,
    PiecewiseLinear,
    ProfileError,
    Pulse,
    Ramp,
    RoadVariation,
    Step,
    ThetaSpec,
    Turn,
    first_exit,
    road_profile,
    segments,
    wheel_speed_factors,
)

CAR = PASSENGER_CAR
R = CAR.vehicle.wheel_radius_m
PL = PiecewiseLinear


def const_theta(*vals: float) -> tuple[ThetaSpec, ThetaSpec, ThetaSpec, ThetaSpec]:
    v = list(vals) * (4 // len(vals))
    return (ThetaSpec.constant(v[0]), ThetaSpec.constant(v[1]), ThetaSpec.constant(v[2]),
            ThetaSpec.constant(v[3]))


def torque4(*profs: PiecewiseLinear) -> tuple[PL, PL, PL, PL]:
    p = list(profs) * (4 // len(profs))
    return (p[0], p[1], p[2], p[3])


def no_sigma_v() -> ModelParams:
    return dataclasses.replace(
        CAR, vehicle=dataclasses.replace(CAR.vehicle, sigma_v=0.0), name="car-no-rolling"
    )


# ---------------------------------------------------------------------------
# Accuracy: an independent scalar right-hand side integrated by scipy
# ---------------------------------------------------------------------------

# A smooth manoeuvre (piecewise-linear inputs, integrated piecewise between knots):
# FL spins under a drive torque on a wet road (sliding, vr from -1 to about -50 m/s),
# the others brake on dry/near-dry asphalt and stay stuck (vr about 0).
_BRAKE = PL.from_knots([[0, 0], [0.2, 0], [1.0, 400], [1.5, 250]])
_DRIVE = PL.from_knots([[0, -480], [1.0, -450], [1.5, -470]])
_TQ = (_DRIVE, _BRAKE, _BRAKE, _BRAKE)
_TH = (PL.from_knots([[0, 2.5], [1, 2.6], [1.5, 2.5]]), PL.constant(1.0), PL.constant(1.0),
       PL.constant(1.2))
_V0 = 20.0
_W0 = (_V0 + 1.0) / R
_D = 1.5


def _solve_reference(
    tq: tuple[PL, ...], th: tuple[PL, ...], k_of_t: Callable[[float], np.ndarray],
    y0: np.ndarray, duration: float, extra_knots: Sequence[float] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """An independent scalar right-hand side (vr_i = k_i(t) v - r omega_i, m vdot =
    sum k_i F_i - sigma_v m g v) integrated by LSODA piecewise between the input knots,
    on the 1 kHz truth grid: columns v, omega (4), z (4)."""
    tire, veh = CAR.tire, CAR.vehicle
    m, J, sv = veh.mass_kg, veh.wheel_inertia_kg_m2, veh.sigma_v
    fn = m * GRAVITY_M_S2 / 4

    def f(t: float, y: np.ndarray) -> np.ndarray:
        v, om, z = y[0], y[1:5], y[5:9]
        k = k_of_t(t)
        dv = -sv * GRAVITY_M_S2 * v
        dom, dz = np.empty(4), np.empty(4)
        for i in range(4):
            vr = k[i] * v - R * om[i]
            zd = -vr - float(th[i](t)) * tire.sigma0_per_m * abs(vr) / stribeck_g(tire, vr) * z[i]
            mu = tire.sigma0_per_m * z[i] + tire.sigma1_s_per_m * zd - tire.sigma2_s_per_m * vr
            dz[i] = zd
            dom[i] = (-R * mu * fn - float(tq[i](t))) / J
            dv += k[i] * mu * fn / m
        return np.concatenate([[dv], dom, dz])

    knots = np.unique(np.concatenate([p.breakpoints() for p in tq + th]
                                     + [np.array([0, duration, *extra_knots])]))
    knots = knots[knots <= duration]
    tt = np.arange(0, round(duration * 1000) + 1) / 1000.0
    out = np.empty((tt.size, 9))
    y = y0
    for a, b in itertools.pairwise(knots):
        sel = (tt >= a) & ((tt < b) if b < duration else (tt <= b))
        grid = np.concatenate([tt[sel], [b]]) if tt[sel].size == 0 or tt[sel][-1] != b else tt[sel]
        sol = solve_ivp(f, (a, b), y, method="LSODA", rtol=1e-9, atol=1e-12, t_eval=grid)
        assert sol.success
        out[sel] = sol.y.T[: sel.sum()]
        y = sol.y[:, -1]
    return tt, out


def _reference() -> tuple[np.ndarray, np.ndarray]:
    y0 = np.concatenate([[_V0], [_W0, _V0 / R, _V0 / R, _V0 / R], np.zeros(4)])
    return _solve_reference(_TQ, _TH, lambda t: np.ones(4), y0, _D)


@pytest.fixture(scope="module")
def reference() -> tuple[np.ndarray, np.ndarray]:
    return _reference()


def _case() -> PlantCase:
    th = (ThetaSpec(_TH[0]), ThetaSpec(_TH[1]), ThetaSpec(_TH[2]), ThetaSpec(_TH[3]))
    return PlantCase(CAR, _D, _V0, th, torque_nm=_TQ,
                     omega0_rad_s=(_W0, _V0 / R, _V0 / R, _V0 / R))


Ref = tuple[np.ndarray, np.ndarray]


def _errors(d: Drive, ref: Ref) -> tuple[float, np.ndarray, np.ndarray]:
    tt, out = ref
    tr = d.truth
    assert np.allclose(tr.t_s, tt)
    return (float(np.abs(tr.v_m_s - out[:, 0]).max()),
            np.abs(tr.omega_rad_s - out[:, 1:5]).max(axis=0),
            np.abs(tr.z_m - out[:, 5:9]).max(axis=0) * CAR.tire.sigma0_per_m)


def test_matches_solve_ivp_with_documented_tolerance(reference: Ref) -> None:
    """Default options (rtol 1e-5): |dv| <= 5e-5 m/s; |d omega| <= 5e-3 rad/s on the
    sliding wheel (omega up to about 250 rad/s) and <= 1e-3 rad/s on stuck wheels;
    |d z| sigma0 (friction units) <= 1e-4."""
    d = simulate(_case())
    ev, ew, ez = _errors(d, reference)
    assert abs(d.truth.vr_m_s[-1, 0]) > 30  # FL really slides
    assert np.abs(d.truth.vr_m_s[:, 1:]).max() < 0.05  # the others are stuck
    assert ev <= 5e-5
    assert ew[0] <= 5e-3
    assert np.all(ew[1:] <= 1e-3)
    assert np.all(ez <= 1e-4)


def _assert_error_shrinks(case: PlantCase, reference: Ref, v_factor: float) -> None:
    """Tighter tolerances cut the error in v by ``v_factor`` and in omega by 3."""
    tight = IntegratorOptions(rtol=1e-6, atol_z_m=1e-8, atol_omega_rad_s=1e-5, atol_v_m_s=1e-6)
    e_def = _errors(simulate(case), reference)
    e_tight = _errors(simulate(case, tight), reference)
    assert e_tight[0] < e_def[0] / v_factor
    assert np.all(e_tight[1] < e_def[1] / 3)


def test_error_shrinks_with_tolerance(reference: Ref) -> None:
    _assert_error_shrinks(_case(), reference, 3.0)


def test_engines_agree() -> None:
    """The plain-float engine (one vehicle) and the numpy engine (batch) are the same
    numerics; batching does not change a vehicle's result."""
    case = _case()
    a = simulate(case, IntegratorOptions(engine="python"))
    b = simulate(case, IntegratorOptions(engine="numpy"))
    other = dataclasses.replace(case, theta=const_theta(3.0), seed=9)
    c = simulate_batch([case, other], IntegratorOptions(engine="numpy"))[0]
    for d in (b, c):
        assert np.allclose(a.truth.omega_rad_s, d.truth.omega_rad_s, atol=1e-5)
        assert np.allclose(a.truth.v_m_s, d.truth.v_m_s, atol=1e-6)
    assert np.array_equal(a.speed.t_s, c.speed.t_s)


# The same manoeuvre at 8 m/s in a left turn: the curvature of the rear axle centre's
# path ramps to 1/12 m over 0.2-0.8 s, holds and ramps back over 1.8-2.4 s. FL (the
# inner front wheel) spins, the others brake and stay stuck, each at its own ground
# speed. The reference has its own exact kinematics (no PathSpec, no piecewise-linear k).
_TURN = Turn(at_s=0.2, duration_s=2.2, radius_m=12.0, direction="left", ramp_s=0.6)
_TURN_KINKS = (0.2, 0.8, 1.8, 2.4)
_TV0 = 8.0
_TD = 2.5


def _k_exact(t: float, track: float = 1.55, wheelbase: float = 2.7) -> np.ndarray:
    ramp = min((t - _TURN.at_s) / _TURN.ramp_s, (_TURN.at_s + _TURN.duration_s - t) / _TURN.ramp_s)
    kappa = min(max(ramp, 0.0), 1.0) / _TURN.radius_m
    u, y = kappa * track / 2, kappa * wheelbase
    return np.array([math.hypot(1 - u, y), math.hypot(1 + u, y), 1 - u, 1 + u])


def _turn_case() -> PlantCase:
    th = (ThetaSpec(_TH[0]), ThetaSpec(_TH[1]), ThetaSpec(_TH[2]), ThetaSpec(_TH[3]))
    w0 = (_TV0 + 1.0) / R
    return PlantCase(CAR, _TD, _TV0, th, torque_nm=_TQ,
                     omega0_rad_s=(w0, _TV0 / R, _TV0 / R, _TV0 / R), path=PathSpec((_TURN,)))


@pytest.fixture(scope="module")
def turn_reference() -> tuple[np.ndarray, np.ndarray]:
    w0 = (_TV0 + 1.0) / R
    y0 = np.concatenate([[_TV0], [w0, _TV0 / R, _TV0 / R, _TV0 / R], np.zeros(4)])
    return _solve_reference(_TQ, _TH, _k_exact, y0, _TD, _TURN_KINKS)


@pytest.mark.parametrize("engine", ["python", "numpy"])
def test_turn_matches_solve_ivp_with_documented_tolerance(
    turn_reference: Ref, engine: Literal["python", "numpy"]
) -> None:
    """Default options (rtol 1e-5), both engines: |dv| <= 5e-5 m/s; |d omega| <= 5e-3
    rad/s on the sliding wheel and <= 3e-3 rad/s on the stuck ones, <= 5e-4 rad/s away
    from the curvature's kinks (a kink of k_i excites a 0.6 ms transient of the wheel's
    stiff mode, about k_i' v / (r 1790) = 1.6e-3 rad/s at 2.4 s, that the L-stable
    step goes over, as at a torque kink); |d z| sigma0 <= 1e-4. The piecewise-linear
    k_i (within 1e-5 of the formula) is part of the error."""
    d = simulate(_turn_case(), IntegratorOptions(engine=engine))
    tt, out = turn_reference
    ev, ew, ez = _errors(d, turn_reference)
    tr = d.truth
    assert abs(tr.vr_m_s[-1, 0]) > 30  # FL really slides
    assert np.abs(tr.vr_m_s[:, 1:]).max() < 0.05  # the others are stuck
    assert np.allclose(tr.speed_factor, np.array([_k_exact(t) for t in tt]), atol=SPEED_FACTOR_TOL)
    assert ev <= 5e-5
    assert ew[0] <= 5e-3
    assert np.all(ew[1:] <= 3e-3)
    away = np.all(np.abs(tt[:, None] - np.asarray(_TURN_KINKS)[None, :]) > 0.01, axis=1)
    assert np.abs(tr.omega_rad_s[away, 1:] - out[away, 2:5]).max() <= 5e-4
    assert np.all(ez <= 1e-4)


def test_turn_error_shrinks_with_tolerance(turn_reference: Ref) -> None:
    _assert_error_shrinks(_turn_case(), turn_reference, 2.0)


def test_engines_agree_in_a_turn() -> None:
    case = _turn_case()
    a = simulate(case, IntegratorOptions(engine="python"))
    b = simulate_batch([case, dataclasses.replace(case, path=None)],
                       IntegratorOptions(engine="numpy"))[0]
    assert np.allclose(a.truth.omega_rad_s, b.truth.omega_rad_s, atol=1e-5)
    assert np.allclose(a.truth.v_m_s, b.truth.v_m_s, atol=1e-6)
    assert np.array_equal(a.truth.speed_factor, b.truth.speed_factor)


# ---------------------------------------------------------------------------
# Curves
# ---------------------------------------------------------------------------


def test_steady_coasting_turn_rolls_every_wheel_at_its_ground_speed() -> None:
    """No torque, no rolling resistance, a 10 m left turn at 8 m/s: in the held part of
    the curve every wheel rolls at its kinematic speed (r omega_i = k_i v, true slip
    about 0), the outer front wheel turns faster than the inner rear one by the
    geometric factor, and the kinetic energy of body and wheels is kept (the wheels
    speed up and slow down through their own friction, which does work at k_i v)."""
    turn = Turn(at_s=1.0, duration_s=6.0, radius_m=10.0, direction="left", ramp_s=1.5)
    case = PlantCase(no_sigma_v(), 8.0, 8.0, const_theta(1.0), torque_nm=torque4(PL.constant(0.0)),
                     path=PathSpec((turn,)))
    d = simulate(case, IntegratorOptions(truth_rate_hz=100))
    tr = d.truth
    assert np.allclose(tr.omega_rad_s[0], 8.0 / R)  # free rolling straight at the start
    hold = (tr.t_s > 3.0) & (tr.t_s < 5.5)
    u, y = 1.55 / 2 / 10.0, 2.7 / 10.0
    k = np.array([math.hypot(1 - u, y), math.hypot(1 + u, y), 1 - u, 1 + u])
    assert np.allclose(tr.speed_factor[hold], k, atol=SPEED_FACTOR_TOL)
    assert np.allclose(R * tr.omega_rad_s[hold], k * tr.v_m_s[hold, None], rtol=1e-5)
    assert np.abs(tr.vr_m_s[hold]).max() < 1e-4
    assert np.abs(tr.vr_m_s).max() < 2e-3  # also while the curvature ramps
    ratio = tr.omega_rad_s[hold, 1] / tr.omega_rad_s[hold, 2]  # outer front / inner rear
    assert np.allclose(ratio, math.hypot(1 + u, y) / (1 - u), rtol=1e-5)
    assert ratio.min() > 1.18  # 18 % apart, while neither slips
    m, J = CAR.vehicle.mass_kg, CAR.vehicle.wheel_inertia_kg_m2
    energy = 0.5 * m * tr.v_m_s**2 + 0.5 * J * (tr.omega_rad_s**2).sum(axis=1)
    assert np.abs(energy / energy[0] - 1).max() < 1e-6  # sum F_i instead of sum k_i F_i: 2e-4
    assert np.allclose(tr.omega_rad_s[-1], tr.v_m_s[-1] / R, rtol=1e-5)  # straight again


class _InACurve(PathSpec):
    """A drive that starts in a held 15 m right curve (a Turn always ramps from 0)."""

    def speed_factors(self, duration_s: float) -> tuple[PL, PL, PL, PL]:
        k = [PL.constant(float(x)) for x in wheel_speed_factors(-1 / 15, self.track_m,
                                                                 self.wheelbase_m)]
        return (k[0], k[1], k[2], k[3])


def test_free_rolling_start_in_a_curve() -> None:
    """Without omega0 the wheels start rolling free at their own ground speed k_i(0) v0
    (the right wheels inner in a right curve), so nothing slips, not even at the start."""
    case = PlantCase(no_sigma_v(), 2.0, 10.0, const_theta(1.0),
                     torque_nm=torque4(PL.constant(0.0)), path=_InACurve())
    tr = simulate(case).truth
    k = np.asarray(wheel_speed_factors(-1 / 15, 1.55, 2.7))
    assert np.allclose(tr.speed_factor, k)
    assert np.allclose(R * tr.omega_rad_s[0], k * 10.0)
    om = tr.omega_rad_s[0]
    assert om[1] < om[0] and om[3] < om[2]
    assert np.abs(tr.vr_m_s).max() < 1e-9
    assert abs(tr.v_m_s[-1] - 10.0) < 1e-9


def test_slip_control_does_not_engage_in_a_steady_turn() -> None:
    """The driver holds 6 m/s (front-wheel drive, torque on) through a 8 m junction turn
    with ABS/TCS on: measured against the vehicle speed the outer front wheel would
    "spin" by 15 %, past slip_release, but against its own ground speed it does not
    slip, so the slip control neither releases nor even ticks faster: the drive is
    bit for bit the one without slip control."""
    turn = Turn(at_s=1.0, duration_s=6.0, radius_m=8.0, direction="left", ramp_s=1.5)
    drv = DriverSpec(target_speed_m_s=PL.constant(6.0), driven_axle="front")
    case = PlantCase(CAR, 8.0, 6.0, const_theta(1.0), driver=drv, path=PathSpec((turn,)),
                     slip_control=SlipControl())
    with_sc = simulate(case, IntegratorOptions(truth_rate_hz=100))
    without = simulate(dataclasses.replace(case, slip_control=None),
                       IntegratorOptions(truth_rate_hz=100))
    tr = with_sc.truth
    assert np.all(tr.torque_nm[tr.t_s > 0.5, :2] < -5.0)  # driving against rolling resistance
    naive = (tr.v_m_s[:, None] - R * tr.omega_rad_s) / tr.v_m_s[:, None]
    assert -naive[:, 1].min() > SlipControl().slip_release
    assert np.abs(tr.vr_m_s / (tr.speed_factor * tr.v_m_s[:, None])).max() < 1e-3
    assert with_sc.stats["steps"] == without.stats["steps"]
    for f in ("omega_rad_s", "v_m_s", "torque_nm"):
        assert np.array_equal(getattr(tr, f), getattr(without.truth, f)), f


def test_a_path_without_turns_is_the_straight_road() -> None:
    """PathSpec() (k = 1 everywhere, through the path code) gives the drive of
    path=None exactly."""
    for case in (_case(), _sensor_case(seed=3, noise_rad_s=0.02)):
        a = simulate(case)
        b = simulate(dataclasses.replace(case, path=PathSpec()))
        assert np.array_equal(b.truth.speed_factor, np.ones_like(b.truth.omega_rad_s))
        for f in ("v_m_s", "omega_rad_s", "vr_m_s", "z_m", "mu", "torque_nm", "speed_factor"):
            assert np.array_equal(getattr(a.truth, f), getattr(b.truth, f)), f
        assert np.array_equal(a.speed.omega_rad_s, b.speed.omega_rad_s)


@pytest.mark.parametrize("direction", ["left", "right"])
@pytest.mark.parametrize(("radius", "ramp", "track", "wheelbase"),
                         [(3.0, 0.3, 1.55, 2.7), (8.0, 1.5, 1.55, 2.7), (15.0, 1.0, 1.7, 3.1),
                          (60.0, 2.5, 1.45, 2.5)])
def test_speed_factors_follow_the_exact_formula(
    direction: str, radius: float, ramp: float, track: float, wheelbase: float
) -> None:
    """The piecewise-linear k_i(t) are within SPEED_FACTOR_TOL (1e-5) of the formula
    everywhere (rear: exact), including a turn straight after another and a turn with
    no hold (duration 2 ramp_s)."""
    turns = (Turn(0.5, 2 * ramp + 1.0, radius, direction, ramp),  # type: ignore[arg-type]
             Turn(2 * ramp + 1.5, 2 * ramp, radius, "left", ramp),
             Turn(4 * ramp + 1.5, 2 * ramp + 0.3, 2 * radius, "right", ramp))
    path = PathSpec(turns, track_m=track, wheelbase_m=wheelbase)
    T = 6 * ramp + 3.0
    kappa = path.curvature(T)
    t = np.linspace(0.0, T, 200_001)
    exact = wheel_speed_factors(kappa(t), track, wheelbase)
    kf = path.speed_factors(T)
    for i in range(4):
        err = np.abs(kf[i](t) - exact[i]).max()
        assert err < SPEED_FACTOR_TOL, (i, err)
    assert np.abs(kf[2](t) - exact[2]).max() < 1e-12  # rear: exact with the curvature knots
    sign = 1.0 if direction == "left" else -1.0
    held = 0.5 + ramp + 0.5
    assert float(kappa(held)) == pytest.approx(sign / radius)
    u, y = sign * track / 2 / radius, wheelbase / radius
    assert float(kf[0](held)) == pytest.approx(math.hypot(1 - u, y), abs=1e-12)
    assert float(kf[3](held)) == pytest.approx(1 + u, abs=1e-12)
    assert float(kappa(0.25)) == 0.0 and float(kf[1](T)) == pytest.approx(1.0)


def test_curvature_ramps_hold_and_return() -> None:
    path = PathSpec((Turn(2.0, 5.0, 10.0, "right", 1.0),))
    kap = path.curvature(10.0)
    assert [float(kap(t)) for t in (1.9, 2.5, 3.0, 5.0, 6.0, 6.5, 7.0, 9.0)] == pytest.approx(
        [0.0, -0.05, -0.1, -0.1, -0.1, -0.05, 0.0, 0.0])
    assert kap.steps() == []  # continuous
    # a turn starting after the drive is left out; one running past its end is kept
    late = PathSpec((Turn(2.0, 5.0, 10.0, "left"), Turn(8.0, 4.0, 10.0, "left")))
    assert late.curvature(6.0).knot_times.max() == pytest.approx(7.0)
    assert late.curvature(9.0).knot_times.max() == pytest.approx(12.0)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Turn(-1.0, 3.0, 10.0, "left"), "at_s must be >= 0, got -1.0"),
        (lambda: Turn(1.0, 1.5, 10.0, "left"), "duration_s must be >= 2 ramp_s = 2"),
        (lambda: Turn(1.0, 3.0, 10.0, "left", ramp_s=0.0), "ramp_s must be > 0, got 0.0"),
        (lambda: Turn(1.0, 3.0, 2.5, "left"), "radius_m must be >= 3 m, got 2.5"),
        (lambda: Turn(1.0, 3.0, math.nan, "left"), "radius_m must be >= 3 m, got nan"),
        (lambda: Turn(1.0, 3.0, 10.0, "up"),  # type: ignore[arg-type]
         "direction must be left or right, got 'up'"),
        (lambda: PathSpec(track_m=0.0), "track_m must be > 0, got 0.0"),
        (lambda: PathSpec(wheelbase_m=-2.7), "wheelbase_m must be > 0, got -2.7"),
        (lambda: PathSpec((Turn(1.0, 3.0, 3.0, "left"),), track_m=6.5),
         "turns[0]: radius_m 3 m is not larger than half the track (track_m / 2 = 3.25 m)"),
        (lambda: PathSpec((Turn(1.0, 3.0, 10.0, "left"), Turn(3.5, 3.0, 10.0, "right"))),
         "turns[1]: starts at 3.5 s, before the previous turn ends (at_s + duration_s = 4 s)"),
        (lambda: PathSpec((Turn(5.0, 3.0, 10.0, "left"), Turn(1.0, 3.0, 10.0, "right"))),
         "turns must be in time order"),
        (lambda: PathSpec(("left",)), "turns[0] must be a Turn"),  # type: ignore[arg-type]
        (lambda: PathSpec(None),  # type: ignore[arg-type]
         "turns must be a tuple of Turn, got None"),
    ],
)
def test_path_validation_errors(make: Callable[[], object], message: str) -> None:
    with pytest.raises(ProfileError) as ei:
        make()
    assert message in str(ei.value)


def test_plant_case_path_type_and_touching_turns() -> None:
    with pytest.raises(ValueError, match="path must be a PathSpec or None"):
        PlantCase(CAR, 1.0, 10.0, const_theta(1.0), torque_nm=torque4(PL.constant(0.0)),
                  path=(Turn(0.0, 2.0, 10.0, "left"),))  # type: ignore[arg-type]
    # an S-bend: one turn starts where the other ends; a list is taken as a tuple
    bends = [Turn(0.0, 2.0, 10.0, "left"), Turn(2.0, 2.0, 10.0, "right")]
    s_bend = PathSpec(bends)  # type: ignore[arg-type]
    assert isinstance(s_bend.turns, tuple)
    kap = s_bend.curvature(4.0)
    assert float(kap(2.0)) == 0.0 and float(kap(1.0)) == pytest.approx(0.1)
    assert float(kap(3.0)) == pytest.approx(-0.1)


# ---------------------------------------------------------------------------
# Physical invariants
# ---------------------------------------------------------------------------


@settings(max_examples=8, deadline=None)
@given(
    torque=st.lists(st.floats(0.0, 2500.0), min_size=4, max_size=4),
    theta=st.lists(st.floats(0.8, 4.5), min_size=4, max_size=4),
    v0=st.floats(3.0, 35.0),
    abs_on=st.booleans(),
)
def test_braking_never_accelerates_and_nothing_reverses(
    torque: list[float], theta: list[float], v0: float, abs_on: bool
) -> None:
    """From free rolling, braking (T >= 0 on every wheel, ramped in over 0.2 s) does not
    speed the car up; v and omega never go negative.

    One exception is the model's own: when a braked wheel breaks away, the bristle
    deflection relaxes fast and ``sigma1 zdot`` briefly pushes forward (LuGre with a
    constant sigma1 is not passive). The speed gained in such blips is bounded here.
    """
    p = [PL.from_knots([[0, 0], [0.2, tq]]) for tq in torque]
    case = PlantCase(CAR, 6.0, v0, const_theta(*theta), torque_nm=(p[0], p[1], p[2], p[3]),
                     slip_control=SlipControl() if abs_on else None)
    d = simulate(case, IntegratorOptions(truth_rate_hz=200))
    tr = d.truth
    dv = np.diff(tr.v_m_s)
    assert dv[dv > 0].sum() < 0.02
    assert tr.v_m_s.max() <= v0 + 0.02
    assert tr.v_m_s[-1] < v0 or max(torque) == 0.0
    assert tr.v_m_s.min() >= 0.0
    assert tr.omega_rad_s.min() >= 0.0
    assert d.speed.omega_rad_s.min() >= 0.0
    assert np.all(tr.torque_nm >= -1e-9)


def test_coasting_without_torque_or_rolling_resistance() -> None:
    """T = 0, sigma_v = 0: an initial slip decays (vr -> 0) and v stays (nearly) put."""
    v0 = 25.0
    w0 = ((v0 - 0.5) / R, (v0 + 0.3) / R, v0 / R, v0 / R)
    case = PlantCase(no_sigma_v(), 5.0, v0, const_theta(1.0, 2.5, 4.0, 1.0),
                     torque_nm=torque4(PL.constant(0.0)), omega0_rad_s=w0)
    tr = simulate(case, IntegratorOptions(truth_rate_hz=100)).truth
    assert np.abs(tr.vr_m_s[-1]).max() < 1e-4
    assert np.abs(tr.mu[-1]).max() < 1e-4
    assert abs(tr.v_m_s[-1] - v0) < 0.02
    # the spread of wheel speeds only closes
    assert np.abs(tr.vr_m_s[-100:]).max() < np.abs(tr.vr_m_s[:10]).max()


def test_lock_holds_and_releases() -> None:
    """2000 N m on FL alone (no ABS) locks it: omega stays at 0 with vr = v (the brake
    holds as a friction element); when the brake is released the wheel spins up."""
    fl = PL.from_knots([[0, 0], [0.5, 2000], [2.0, 2000], [2.01, 0]])
    zero = PL.constant(0.0)
    case = PlantCase(CAR, 3.0, 20.0, const_theta(1.0), torque_nm=(fl, zero, zero, zero))
    tr = simulate(case, IntegratorOptions(truth_rate_hz=100)).truth
    locked = (tr.t_s > 1.0) & (tr.t_s < 2.0)
    assert np.all(tr.omega_rad_s[locked, 0] == 0.0)
    assert np.allclose(tr.vr_m_s[locked, 0], tr.v_m_s[locked])
    assert tr.omega_rad_s[-1, 0] > 0.9 * tr.v_m_s[-1] / R
    assert tr.omega_rad_s.min() >= 0.0


def test_vehicle_stops_and_stays_stopped() -> None:
    case = PlantCase(CAR, 5.0, 5.0, const_theta(1.0), torque_nm=torque4(
        PL.from_knots([[0, 0], [0.2, 800]])))
    tr = simulate(case, IntegratorOptions(truth_rate_hz=100)).truth
    stop = np.argmax(tr.v_m_s == 0.0)
    assert stop > 0
    assert np.all(tr.v_m_s[stop:] == 0.0)
    assert np.all(tr.omega_rad_s[stop:] <= 1e-2)


@pytest.mark.parametrize("theta", [1.5, 3.0])
def test_wheel_slips_only_above_mu_s_over_theta(theta: float) -> None:
    """The lumped model's excitation threshold: a braked wheel stays stuck (vr about 0)
    while the demanded |mu| is below mu_s/theta and slides above it."""
    mu_s = CAR.tire.mu_s
    alpha = CAR.vehicle.alpha_m_s2
    J = CAR.vehicle.wheel_inertia_kg_m2
    results = {}
    for factor in (0.9, 1.1):
        mu_d = factor * mu_s / theta
        tq = mu_d * J * alpha / R  # equal wheels: mu = -r T / (J alpha)
        case = PlantCase(CAR, 2.5, 30.0, const_theta(theta), torque_nm=torque4(
            PL.from_knots([[0, 0], [0.3, tq]])))
        tr = simulate(case, IntegratorOptions(truth_rate_hz=200)).truth
        late = tr.t_s > 2.0
        results[factor] = float(np.abs(tr.vr_m_s[late]).max())
        if factor < 1:
            assert np.allclose(tr.mu[late], -mu_d, atol=0.01)
    assert results[0.9] < 2e-3
    assert results[1.1] > 1.0


# ---------------------------------------------------------------------------
# Profiles
# ---------------------------------------------------------------------------


def test_segments_and_steps() -> None:
    p = segments(0.0, [Hold(1.0), Ramp(600.0, 0.5), Step(300.0), Hold(1.0),
                       Pulse(900.0, width_s=0.2, rise_s=0.1, fall_s=0.1, gap_s=0.1, repeat=2)])
    assert float(p(0.5)) == 0.0
    assert float(p(1.25)) == pytest.approx(300.0)
    assert float(p.left(1.5)) == pytest.approx(600.0)
    assert float(p(1.5)) == pytest.approx(300.0)
    assert float(p(2.7)) == pytest.approx(900.0)
    assert float(p(2.95)) == pytest.approx(300.0)
    assert p.steps() == [(1.5, 600.0, 300.0)]
    assert float(p(100.0)) == pytest.approx(300.0)


def test_road_and_theta_faults() -> None:
    road = road_profile([(0, "dry"), (10, "wet"), (40, "snow")], 0.1)
    assert float(road(10.0)) == 1.0
    assert float(road(25.0)) == pytest.approx(2.5)  # dry -> wet takes 15 s
    assert float(road(55.0)) == pytest.approx(4.0)
    assert road.max_abs_slope() == pytest.approx(0.1)
    spec = ThetaSpec(PL.constant(2.5), faults=(Jump(5.0, to=3.0),))
    prof = spec.compile(10.0)
    assert prof.steps() == [(5.0, 2.5, 3.0)]
    assert first_exit(road, 0.5, 3.0) == pytest.approx(45.0)


def test_road_variation_bounds() -> None:
    var = RoadVariation(amplitude=0.3, tau_per_s=0.1, correlation_s=20.0)
    p = var.generate(3600.0, np.random.default_rng(1))
    assert p.max_abs_slope() <= 0.1 + 1e-12
    assert max(abs(x) for x in p.values) <= 0.3 + 1e-12
    assert max(abs(x) for x in p.values) > 0.1  # it does vary
    q = var.generate(3600.0, np.random.default_rng(1))
    assert p == q


# ---------------------------------------------------------------------------
# Sensors and frames
# ---------------------------------------------------------------------------


def _sensor_case(seed: int = 0, **speed: float) -> PlantCase:
    spd = SpeedSensorSpec(**speed)
    trq = TorqueSensorSpec(period_s=0.02, jitter_s=0.0005, noise_nm=0.0, resolution_nm=2.0)
    tq = PL.from_knots([[0, 0], [1, 300], [2, 100]])
    return PlantCase(CAR, 20.0, 20.0, const_theta(1.0), torque_nm=torque4(tq),
                     sensor=SensorSpec(spd, trq), seed=seed)


def test_quantisation_and_resolution() -> None:
    d = simulate(_sensor_case(resolution_km_h=0.01, noise_rad_s=0.02))
    res = 0.01 / 3.6 / R
    assert d.speed_resolution_rad_s == pytest.approx(res)
    q = d.speed.omega_rad_s / res
    assert np.allclose(q, np.round(q), atol=1e-6)
    tq = d.torque.torque_nm / 2.0
    assert np.allclose(tq, np.round(tq))


def test_a_tire_on_another_radius_reads_its_own_speed() -> None:
    """A tire on ``r_i = ratio_i r`` turns at ``r / r_i`` times the plant wheel's speed
    (the same ground speed and slip): the sensor reads the truth over ``ratio_i``; the
    physics (truth) is that of identical tires."""
    ratio = (1.01, 0.99, 1.0, 0.995)
    plain = simulate(_sensor_case(resolution_km_h=0.0, jitter_s=0.0))
    d = simulate(_sensor_case(resolution_km_h=0.0, jitter_s=0.0, radius_ratio=ratio))
    assert np.array_equal(d.truth.omega_rad_s, plain.truth.omega_rad_s)
    assert np.allclose(d.speed.omega_rad_s * np.asarray(ratio), plain.speed.omega_rad_s,
                       rtol=1e-12)
    with pytest.raises(ValueError, match="radius_ratio"):
        SpeedSensorSpec(radius_ratio=(1.0, 1.0, 1.0, 1.2))


def test_jitter_drop_and_noise_statistics() -> None:
    d = simulate(_sensor_case(jitter_s=0.0003, latency_s=0.001, drop_prob=0.1, noise_rad_s=0.05,
                              resolution_km_h=0.0))
    t = d.speed.t_s
    k = np.round((t - 0.001) / 0.01)
    dev = t - 0.001 - 0.01 * k
    assert abs(dev.mean()) < 3e-5
    assert dev.std() == pytest.approx(0.0003, rel=0.1)
    n_nominal = 2001
    assert 1 - t.size / n_nominal == pytest.approx(0.1, abs=0.025)
    assert np.all(np.diff(t) > 0)
    # noise: compare with the truth at the sampling instants (on the 1 kHz truth grid)
    idx = (k * 10).astype(int)
    err = d.speed.omega_rad_s - d.truth.omega_rad_s[idx]
    assert err.std() == pytest.approx(0.05, rel=0.1)
    assert abs(err.mean()) < 0.005
    # torque frames: own period and jitter
    tt = d.torque.t_s
    assert tt.size == pytest.approx(1001, abs=1)
    kt = np.round(tt / 0.02)
    assert (tt - 0.02 * kt).std() == pytest.approx(0.0005, rel=0.15)


def test_reproducible_by_seed() -> None:
    a = simulate(_sensor_case(seed=7, noise_rad_s=0.05, drop_prob=0.05))
    b = simulate(_sensor_case(seed=7, noise_rad_s=0.05, drop_prob=0.05))
    c = simulate(_sensor_case(seed=8, noise_rad_s=0.05, drop_prob=0.05))
    assert np.array_equal(a.speed.t_s, b.speed.t_s)
    assert np.array_equal(a.speed.omega_rad_s, b.speed.omega_rad_s)
    assert np.array_equal(a.torque.torque_nm, b.torque.torque_nm)
    assert not np.array_equal(a.speed.t_s, c.speed.t_s[: a.speed.t_s.size]) or not np.array_equal(
        a.speed.omega_rad_s[:100], c.speed.omega_rad_s[:100])
    assert np.array_equal(a.truth.omega_rad_s, c.truth.omega_rad_s)  # no road variation


def test_wheel_inputs_merge_in_time_order() -> None:
    d = simulate(_sensor_case(drop_prob=0.02))
    frames = list(d.wheel_inputs())
    assert len(frames) == d.speed.t_s.size + d.torque.t_s.size
    assert all(isinstance(f, WheelInputs) for f in frames)
    ts = [f.t_s for f in frames]
    assert ts == sorted(ts)
    speed = [f for f in frames if f.omega_rad_s[0] is not None]
    torque = [f for f in frames if f.torque_nm[0] is not None]
    assert len(speed) == d.speed.t_s.size and len(torque) == d.torque.t_s.size
    assert all(f.torque_nm == (None, None, None, None) for f in speed)
    assert all(f.omega_rad_s == (None, None, None, None) for f in torque)
    assert speed[3].omega_rad_s == tuple(d.speed.omega_rad_s[3].tolist())
    # equal timestamps: torque first
    from tfdaemon.sim.plant import SpeedSamples, TorqueSamples

    s = SpeedSamples(np.array([1.0]), np.ones((1, 4)))
    q = TorqueSamples(np.array([1.0]), np.zeros((1, 4)))
    merged = list(iter_wheel_inputs(s, q))
    assert merged[0].torque_nm == (0.0, 0.0, 0.0, 0.0)
    assert merged[1].omega_rad_s == (1.0, 1.0, 1.0, 1.0)


def test_outputs_are_read_only() -> None:
    d = simulate(_sensor_case())
    with pytest.raises(ValueError):
        d.speed.omega_rad_s[0, 0] = 1.0
    with pytest.raises(ValueError):
        d.truth.v_m_s[0] = 1.0


def test_batch_needs_matching_grids() -> None:
    a = _sensor_case()
    b = dataclasses.replace(a, duration_s=10.0)
    with pytest.raises(ValueError, match="same duration"):
        simulate_batch([a, b])
    c = dataclasses.replace(a, sensor=SensorSpec(SpeedSensorSpec(period_s=0.02)))
    with pytest.raises(ValueError, match="same sensor periods"):
        simulate_batch([a, c])


def test_theta_jump_is_in_the_truth() -> None:
    spec = ThetaSpec(PL.constant(1.0), faults=(Jump(0.5, to=3.0),))
    ok = ThetaSpec.constant(1.0)
    case = PlantCase(CAR, 1.0, 20.0, (spec, ok, ok, ok),
                     torque_nm=torque4(PL.constant(0.0)))
    tr = simulate(case).truth
    assert tr.theta[499, 0] == 1.0 and tr.theta[500, 0] == 3.0
    assert np.all(tr.theta[:, 1:] == 1.0)
