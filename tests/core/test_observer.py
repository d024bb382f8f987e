"""The discretised observer against the continuous one, and its invariants.

Reference: scipy's Radau integration of the continuous observer (11)-(12) at
rtol 1e-9, driven by the same zero-order-held measurement and torque. The
linearly implicit Euler scheme is first order, so the documented tolerance is
stated per sub-step size and the error must shrink about linearly with h.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tfdaemon._pure import interpreted_module
from tfdaemon.core import model as M
from tfdaemon.core import params as P
from tfdaemon.core.observer import ObserverModel, WheelObserver

# A stabilising L for the passenger car (A + LC Hurwitz; P B = gamma2 C^T holds
# for it with gamma2 = 0.555): from a max lambda_min(Q) LMI solve, frozen here
# so these tests do not depend on the optional solver.
L_CAR = (98.52779907, 53.05200877, 1984.00994172)
SS = M.state_space(P.PASSENGER_CAR)


def make_model(
    gamma1: float = 50.0,
    k: float = 0.0,
    eps: float = 0.0,
    h: float = 0.005,
    theta_min: float = 0.2,
    theta_max: float = 6.0,
    foh: bool = False,
) -> ObserverModel:
    g = P.ObserverGains(
        L=L_CAR,
        gamma1=gamma1,
        k_sgn=k,
        theta_min=theta_min,
        theta_max=theta_max,
        boundary_layer_rad_s=eps,
        max_substep_s=h,
    )
    # Zero-order hold of the newest sample, as the Radau reference integrates it and as
    # the batch path does (the daemon's first-order hold is tested on its own below).
    return dataclasses.replace(ObserverModel.from_design(SS, g), foh=foh)


def test_l_car_is_stabilising() -> None:
    eig = np.linalg.eigvals(SS.A + np.outer(L_CAR, SS.C))
    assert np.all(eig.real < 0)


def smooth_inputs(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """omega sampled from the model itself (eq. 9, theta = 1) under a smooth torque.

    The brake torque 850 + 450 sin(2 pi t) N m exceeds the dry friction limit
    (mu_s r Fn = 1058 N m), so the wheel slips and theta is excited throughout.
    """
    from scipy.integrate import solve_ivp

    def torque_of(tt):
        return 850.0 + 450.0 * np.sin(2.0 * np.pi * tt)

    def rhs(tt, x):
        ph = abs(x[2]) / M.stribeck_g(SS.tire, x[2]) * x[0]
        return SS.A @ x + SS.B * 1.0 * ph + SS.E * SS.u_per_torque * torque_of(tt)

    sol = solve_ivp(rhs, (t[0], t[-1]), [0.0, 25.0, 0.0], method="Radau", t_eval=t,
                    rtol=1e-10, atol=1e-12)
    omega = (sol.y[1] - sol.y[2]) / SS.r_m
    return omega, torque_of(t)


def continuous_reference(model: ObserverModel, t: np.ndarray, omega: np.ndarray,
                         torque: np.ndarray, theta0: float) -> np.ndarray:
    from scipy.integrate import solve_ivp

    A, B, C, E = SS.A, SS.B, SS.C, SS.E
    L = np.array(L_CAR)
    tire = SS.tire

    def held(tt: float) -> tuple[float, float]:
        i = min(int(np.searchsorted(t, tt, side="left")), len(t) - 1)
        return float(omega[i]), float(torque[i])

    def rhs(tt: float, xi: np.ndarray) -> np.ndarray:
        x, th = xi[:3], xi[3]
        y, tq = held(tt)
        ph = abs(x[2]) / M.stribeck_g(tire, x[2]) * x[0]
        ye = y - C @ x
        s = np.clip(ye / model.eps_bl, -1, 1) if model.eps_bl > 0 else 0.0
        dx = A @ x + B * th * ph - L * ye + model.k_sgn * B * s + E * SS.u_per_torque * tq
        return np.r_[dx, model.gamma1 * ph * ye]

    x0 = np.array([0.0, SS.r_m * omega[0], 0.0, theta0])
    out = [x0]
    for k in range(1, len(t)):  # integrate sample interval by sample interval (ZOH)
        sol = solve_ivp(rhs, (t[k - 1], t[k]), out[-1], method="Radau",
                        rtol=1e-9, atol=1e-11)
        out.append(sol.y[:, -1])
    return np.array(out)


def run_discrete(model: ObserverModel, t, omega, torque, theta0) -> np.ndarray:
    o = WheelObserver(model, theta0, omega[0])
    out = [(o.x1, o.x2_m_s, o.x3_m_s, o.theta_hat)]
    for k in range(1, len(t)):
        o.step(t[k] - t[k - 1], omega[k], torque[k])
        out.append((o.x1, o.x2_m_s, o.x3_m_s, o.theta_hat))
    return np.array(out)


def test_discrete_matches_continuous_reference() -> None:
    """Error vs Radau on the slip build-up (first 0.15 s) is first order in h.

    Documented tolerance: at h = 0.25 ms every state is within 10 % of its range
    (the 10 ms zero-order-held omega kicks the fast observer mode, -8000 1/s, at
    every sample, and that transient is only resolved as h -> 0).
    (In the violent lock-up that follows, with gamma1 phi^2 CB ~ 1e6 1/s, the
    scheme stays bounded but needs h ~ 10 us to match Radau to a few per cent:
    see the observer module docstring.)
    """
    t = np.arange(0.0, 0.15, 0.01)
    omega, torque = smooth_inputs(t)
    ref = None
    errs = []
    for h in (0.001, 0.0005, 0.00025):
        model = make_model(gamma1=50.0, eps=0.05, k=0.0, h=h)
        if ref is None:
            ref = continuous_reference(model, t, omega, torque, 2.5)
        x = run_discrete(model, t, omega, torque, 2.5)
        scale = np.maximum(np.ptp(ref, axis=0), 1e-3)
        errs.append(np.max(np.abs(x - ref) / scale, axis=0))
    errs_a = np.array(errs)
    assert np.all(errs_a[-1] < 0.1), errs_a
    # convergence: each halving of h cuts the worst error by 1.6..4x
    ratio = errs_a[:-1].max(axis=1) / errs_a[1:].max(axis=1)
    assert np.all((ratio > 1.6) & (ratio < 4.0)), ratio


def test_compiled_kernel_equals_its_interpreted_source() -> None:
    """The mypyc build (setup.py) is the same source compiled: same numbers.

    On x86-64 the C code does the same IEEE operations in the same order and calls
    the same libm, so the states agree to the last bit over 2000 stiff steps; the
    tolerance leaves room for a compiler that contracts a*b+c into an FMA (aarch64).
    """
    import tfdaemon.core.observer as built

    pure = interpreted_module("tfdaemon.core.observer")
    assert not pure.__file__.endswith(".so")
    rng = np.random.default_rng(11)
    model_b = dataclasses.replace(
        make_model(gamma1=200.0, k=0.5, eps=0.1), grip_tau_s=0.12, grip_margin=0.2
    )
    fields = {f.name: getattr(model_b, f.name) for f in dataclasses.fields(model_b)}
    model_p = pure.ObserverModel(**fields)
    ob = built.WheelObserver(model_b, 2.5, 60.0)
    op = pure.WheelObserver(model_p, 2.5, 60.0)
    omega = 60.0
    worst = 0.0
    for k in range(2000):
        dt = float(rng.uniform(0.005, 0.025))
        omega = max(0.0, omega + float(rng.normal(-0.05, 0.4)))
        tq = float(rng.uniform(-800, 2500))
        adapt = bool(k % 7)
        vref = None if k % 11 == 0 else 0.3 * omega + float(rng.normal(0, 0.1))
        rolling = k % 5 != 0  # the rolling-grip bound on most steps, off on some
        rb = ob.step(dt, omega, tq, adapt, vref, False, rolling)
        rp = op.step(dt, omega, tq, adapt, vref, False, rolling)
        for a, b in ((rb, rp), (ob.theta_hat, op.theta_hat), (ob.x1, op.x1),
                     (ob.x2_m_s, op.x2_m_s), (ob.x3_m_s, op.x3_m_s)):
            worst = max(worst, abs(a - b) / max(1.0, abs(b)))
    assert worst <= 1e-9, worst


def test_explicit_euler_would_diverge_but_this_scheme_does_not() -> None:
    """The motivating failure: gamma1 = 20000 with a sliding wheel and noise."""
    model = make_model(gamma1=20000.0, k=0.5, h=0.001)
    o = WheelObserver(model, 2.5, 80.0)
    rng = np.random.default_rng(3)
    omega = 80.0
    for _ in range(3000):
        omega = max(0.0, omega - 0.5 + rng.normal(0, 0.01))
        o.step(0.01, omega, 1500.0)
        assert math.isfinite(o.theta_hat) and math.isfinite(o.residual_rad_s)
        assert model.theta_min <= o.theta_hat <= model.theta_max


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    seq=st.lists(
        st.tuples(
            st.floats(1e-5, 0.1),  # dt in (0, 100 ms]
            st.floats(0.0, 300.0),  # omega [rad/s] (0..324 km/h at r = 0.3 m)
            st.floats(-4000.0, 6000.0),  # torque [N m]
            st.booleans(),  # drop this sample (the next dt covers the gap)
        ),
        min_size=1,
        max_size=80,
    ),
    gamma1=st.sampled_from([1.0, 50.0, 20000.0]),
    k=st.sampled_from([0.0, 0.5, 5.0]),
    eps=st.sampled_from([0.0, 0.1]),
    theta0=st.floats(0.2, 6.0),
    grip=st.booleans(),
)
def test_bounded_and_finite_for_any_input(seq, gamma1, k, eps, theta0, grip) -> None:
    model = make_model(gamma1=gamma1, k=k, eps=eps)
    if grip:  # the rolling-grip bound on every step (its x1_meas sees every input)
        model = dataclasses.replace(model, grip_tau_s=0.12, grip_margin=0.3, grip_trigger=0.03)
    o = WheelObserver(model, theta0, seq[0][1])
    pending = 0.0
    for dt, omega, tq, drop in seq:
        pending += dt
        if drop:
            continue
        r = o.step(pending, omega, tq, True, None, False, grip)
        assert math.isfinite(o.x1_meas)
        pending = 0.0
        assert math.isfinite(r)
        assert model.theta_min <= o.theta_hat <= model.theta_max
        for v in (o.x1, o.x2_m_s, o.x3_m_s):
            assert math.isfinite(v)
        assert abs(o.x1) <= model.x1_max and abs(o.x2_m_s) <= 150 and abs(o.x3_m_s) <= 150


def test_first_order_hold_is_exact_for_a_torque_ramp() -> None:
    """With FOH the observer fed a torque ramp in 10 ms frames matches the same ramp
    fed in 1 ms frames (the hold error is gone); ZOH differs by about half a frame."""
    def run(foh: bool, dt: float) -> float:
        m = make_model(gamma1=1e-9, k=0.0, h=0.001, foh=foh)
        o = WheelObserver(m, 2.5, 80.0)
        n = round(0.3 / dt)
        for k in range(1, n + 1):
            o.step(dt, 80.0 - 20.0 * k * dt, 3000.0 * k * dt)  # 10 kN m/s ramp
        return o.x3_m_s

    fine = run(True, 0.001)
    assert run(True, 0.01) == pytest.approx(fine, rel=2e-3, abs=1e-4)
    assert abs(run(False, 0.01) - fine) > 10 * abs(run(True, 0.01) - fine)


# -- the rolling-grip bound ----------------------------------------------------


def rolling_wheel(mu_d: float, decel_m_s2: float = 3.0, t_end_s: float = 1.5):
    """Samples (t, omega, T) of a wheel that rolls (vr = 0) while the road transmits
    ``mu_d`` of braking friction: r omega_dot = -decel, and the wheel equation
    J omega_dot = -r mu Fn - T with mu = -mu_d gives T = J decel / r + r mu_d Fn.
    In the model's units: u_T = decel + (alpha - g) mu_d."""
    alpha_minus_g = SS.A[2, 0] - SS.A[1, 0]
    torque_nm = (decel_m_s2 + alpha_minus_g * mu_d) / SS.u_per_torque
    t = np.arange(0.0, t_end_s, 0.01)
    omega = (25.0 - decel_m_s2 * t) / SS.r_m
    return t, omega, torque_nm


def run_rolling(
    mu_d: float, rolling: bool, on: bool = True, margin: float = 0.0, trigger: float = 0.0
):
    m = ObserverModel.from_design(
        SS,
        dataclasses.replace(_gains(), grip_bound=on, grip_margin=margin, grip_trigger=trigger),
    )
    m = dataclasses.replace(m, foh=False)
    t, omega, tq = rolling_wheel(mu_d)
    ob = WheelObserver(m, 2.5, float(omega[0]))
    thetas, x1 = [], []
    for k in range(1, len(t)):
        ob.step(float(t[k] - t[k - 1]), float(omega[k]), tq, False, None, False, rolling)
        thetas.append(ob.theta_hat)
        x1.append(ob.x1_meas)
    return t[1:], np.array(thetas), np.array(x1), m


def _gains() -> P.ObserverGains:
    return P.ObserverGains(L=L_CAR, gamma1=50.0, k_sgn=0.0, theta_min=0.2, theta_max=6.0,
                           max_substep_s=0.005)


def test_measured_bristle_friction_is_mu_through_the_lag_sigma1_over_sigma0() -> None:
    """A step of 0.6 braking friction at t = 0 (the wheel rolls from the first sample):
    x1 = sigma0 z follows tau1 x1' = mu - x1 with tau1 = sigma1 / sigma0 (0.124 s for
    the car), so x1(t) = -0.6 (1 - exp(-t / tau1)), sampled exactly; the sign is the
    model's (braking friction is negative)."""
    t, _, x1, m = run_rolling(0.6, rolling=True)
    tau1 = SS.tire.sigma1_s_per_m / SS.tire.sigma0_per_m
    assert m.grip_tau_s == pytest.approx(tau1)
    # the first sample only starts the finite difference: the lag runs from t[0]
    ref = -0.6 * (1.0 - np.exp(-(t - t[0]) / tau1))
    np.testing.assert_allclose(x1, ref, rtol=1e-9, atol=1e-12)


def test_rolling_under_demand_bounds_theta_hat_by_mu_s_over_demand() -> None:
    """0.6 of friction on a rolling wheel proves theta <= mu_s / 0.6 = 1.5 (mu_s 0.9):
    once x1 has settled theta_hat sits at the bound; it only ever falls."""
    mu_s = SS.tire.mu_s
    _t, thetas, x1, _ = run_rolling(0.6, rolling=True)
    bound = np.full_like(x1, np.inf)
    np.divide(mu_s, np.abs(x1), out=bound, where=x1 != 0.0)
    np.testing.assert_allclose(thetas, np.minimum(2.5, bound), rtol=1e-12)
    assert thetas[-1] == pytest.approx(mu_s / 0.6, rel=1e-4)
    assert np.all(np.diff(thetas) <= 0.0)


@pytest.mark.parametrize("trigger", [0.0, 0.05])
def test_a_violated_bound_is_restored_with_headroom(trigger: float) -> None:
    """With grip_margin = 0.3, whenever the model could hold less than 1 + trigger
    times the measured |x1| (theta_hat |x1| (1 + trigger) > mu_s), theta_hat drops to
    mu_s / (1.3 |x1|), so the model again holds 1.3 times the measured friction; in
    between it stays. It ends between the headroom bound and the trigger's."""
    mu_s = SS.tire.mu_s
    _, thetas, x1, _ = run_rolling(0.6, rolling=True, margin=0.3, trigger=trigger)
    drops = np.flatnonzero(np.diff(thetas) < 0.0) + 1
    assert len(drops) >= 2  # x1 rose through several clamps
    np.testing.assert_allclose(thetas[drops], mu_s / (1.3 * np.abs(x1[drops])), rtol=1e-12)
    # just before each drop theta_hat was still allowed by the trigger
    before = thetas[drops - 1] * np.abs(x1[drops - 1]) * (1.0 + trigger)
    assert np.all(before <= mu_s + 1e-12)
    assert mu_s / (1.3 * 0.6) <= thetas[-1] <= mu_s / ((1.0 + trigger) * 0.6)
    held = np.setdiff1d(np.arange(1, len(thetas)), drops)
    assert np.all(thetas[held] == thetas[held - 1])


def test_no_bound_when_the_demand_is_below_the_models_grip() -> None:
    """0.2 of demand bounds theta by 4.5, above theta_hat = 2.5: nothing changes."""
    _, thetas, x1, _ = run_rolling(0.2, rolling=True)
    assert np.all(thetas == 2.5)
    assert x1[-1] == pytest.approx(-0.2, rel=1e-4)


def test_no_bound_while_slipping() -> None:
    """At the grip limit |x1| is mu_s / theta: the headroom would hold theta_hat below
    the road's theta against eq. (12), so a slipping wheel is not bounded (x1 is still
    measured: the lag runs through slips)."""
    _, thetas, x1, _ = run_rolling(0.6, rolling=False)
    assert np.all(thetas == 2.5)
    assert x1[-1] == pytest.approx(-0.6, rel=1e-4)


def test_a_wheel_at_rest_measures_no_friction() -> None:
    """A wheel rolling under 0.3 of braking friction locks (omega 0 from the sample at
    0.7 s) while its brake's pressure rises to three times the torque; the brake holds
    it with whatever the road gives, so the torque is no measure of the friction:
    x1_meas keeps its value from the last interval that turned (where the lag had
    brought it to 0.3, half a per cent off) until the wheel turns again and the
    wheel equation holds once more."""
    m = ObserverModel.from_design(SS, dataclasses.replace(_gains(), grip_bound=True))
    m = dataclasses.replace(m, foh=False)
    t, omega, tq = rolling_wheel(0.3)
    omega = omega.copy()
    lock = t >= 0.7
    omega[lock & (t < 1.0)] = 0.0
    ob = WheelObserver(m, 2.5, float(omega[0]))
    x1 = []
    for k in range(1, len(t)):
        torque = 3.0 * tq if lock[k] and t[k] < 1.0 else tq
        ob.step(0.01, float(omega[k]), torque, False, None, False, False)
        x1.append(ob.x1_meas)
    x1a = np.array(x1)
    held = (t[1:] >= 0.7) & (t[1:] < 1.0 + 0.005)  # and the interval that leaves rest
    before = x1a[np.flatnonzero(t[1:] < 0.7)[-1]]
    assert before == pytest.approx(-0.3, rel=5e-3)
    assert np.all(x1a[held] == before)
    assert x1a[-1] != before  # measured again once the wheel turns (the ramp back)


def test_a_wheel_released_at_rest_measures_the_road_spinning_it_up() -> None:
    """A wheel locked under its brake (omega 0, the pressure's torque) whose brake is
    then released at rest (torque 0 at a sample still at rest): the next interval, in
    which the road spins it up to 2 m/s, is the wheel equation with no brake to hold
    it, ``mu = -r omega_dot / (alpha - g)`` (``alpha - g = r^2 Fn / J``), and is
    measured; the intervals at rest
    under the brake before are not."""
    m = ObserverModel.from_design(SS, dataclasses.replace(_gains(), grip_bound=True))
    m = dataclasses.replace(m, foh=False)
    ob = WheelObserver(m, 2.5, 8.0 / SS.r_m)
    tq = 900.0
    ob.step(0.01, 7.9 / SS.r_m, tq, False, None, False, False)
    held = ob.x1_meas
    for omega, torque in ((0.0, tq), (0.0, 3.0 * tq), (0.0, 0.0)):
        ob.step(0.01, omega, torque, False, None, False, False)
        assert ob.x1_meas == held  # at rest under the brake, and released at rest
    ob.step(0.01, 2.0 / SS.r_m, 0.0, False, None, False, False)
    mu = -(SS.r_m * (2.0 / SS.r_m) / 0.01) / (SS.A[2, 0] - SS.A[1, 0])  # alpha - g
    assert ob.mu_meas == pytest.approx(mu, rel=1e-9)
    assert ob.x1_meas != held


def test_switched_off_is_the_papers_observer() -> None:
    """Off, theta_hat is left alone; x1 is still measured (the engine's breakaway test
    reads it), and exactly as when the bound is on."""
    _, thetas, x1, m = run_rolling(0.6, rolling=True, on=False)
    _, _, x1_on, _ = run_rolling(0.6, rolling=True, on=True)
    assert not m.grip_bound_on and m.grip_tau_s > 0.0
    assert np.all(thetas == 2.5)
    assert np.array_equal(x1, x1_on) and x1[-1] == pytest.approx(-0.6, rel=1e-4)
