"""The plant simulator: accuracy against scipy, physical invariants, sensors, frames."""

from __future__ import annotations

import dataclasses
import itertools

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
    Hold,
    Jump,
    PiecewiseLinear,
    Pulse,
    Ramp,
    RoadVariation,
    Step,
    ThetaSpec,
    first_exit,
    road_profile,
    segments,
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


def _reference() -> tuple[np.ndarray, np.ndarray]:
    tire, veh = CAR.tire, CAR.vehicle
    m, J, sv = veh.mass_kg, veh.wheel_inertia_kg_m2, veh.sigma_v
    fn = m * GRAVITY_M_S2 / 4

    def f(t: float, y: np.ndarray) -> np.ndarray:
        v, om, z = y[0], y[1:5], y[5:9]
        dv = -sv * GRAVITY_M_S2 * v
        dom, dz = np.empty(4), np.empty(4)
        for i in range(4):
            vr = v - R * om[i]
            zd = -vr - float(_TH[i](t)) * tire.sigma0_per_m * abs(vr) / stribeck_g(tire, vr) * z[i]
            mu = tire.sigma0_per_m * z[i] + tire.sigma1_s_per_m * zd - tire.sigma2_s_per_m * vr
            dz[i] = zd
            dom[i] = (-R * mu * fn - float(_TQ[i](t))) / J
            dv += mu * fn / m
        return np.concatenate([[dv], dom, dz])

    knots = np.unique(np.concatenate([p.breakpoints() for p in _TQ + _TH] + [np.array([0, _D])]))
    knots = knots[knots <= _D]
    tt = np.arange(0, round(_D * 1000) + 1) / 1000.0
    out = np.empty((tt.size, 9))
    y = np.concatenate([[_V0], [_W0, _V0 / R, _V0 / R, _V0 / R], np.zeros(4)])
    for a, b in itertools.pairwise(knots):
        sel = (tt >= a) & ((tt < b) if b < _D else (tt <= b))
        grid = np.concatenate([tt[sel], [b]]) if tt[sel].size == 0 or tt[sel][-1] != b else tt[sel]
        sol = solve_ivp(f, (a, b), y, method="LSODA", rtol=1e-9, atol=1e-12, t_eval=grid)
        assert sol.success
        out[sel] = sol.y.T[: sel.sum()]
        y = sol.y[:, -1]
    return tt, out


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


def test_error_shrinks_with_tolerance(reference: Ref) -> None:
    tight = IntegratorOptions(rtol=1e-6, atol_z_m=1e-8, atol_omega_rad_s=1e-5, atol_v_m_s=1e-6)
    e_def = _errors(simulate(_case()), reference)
    e_tight = _errors(simulate(_case(), tight), reference)
    assert e_tight[0] < e_def[0] / 3
    assert np.all(e_tight[1] < e_def[1] / 3)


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
