"""The engine's slip gating: which samples rule 1 judges, and when.

Synthetic wheel speeds (10 ms frames, all four wheels in each) go straight into the
engine built from the default configuration; ``Engine.judged_sink`` reports every
residual rule 1 judges. What is asserted is the gating of the engine module doc:
a wheel is judged only while it slips alone, a common-mode slip holds judging off for
``rules.common_mode_hold_s``, and a lone-slip episode is judged only once it has been
confirmed ``rules.lone_slip_min_s`` after it began -- with every held sample judged
then, in order, exactly once.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from pathlib import Path

import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.core.engine import (
    NEWTON_SLACK_G,
    TORQUE_FIT_MIN_WINDOWS,
    TORQUE_SLOPE_OK,
    Engine,
)
from tfdaemon.core.params import GRAVITY_M_S2
from tfdaemon.core.types import Rule, WheelInputs, WheelState

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
R_M = 0.3  # config/tfdaemon.yaml vehicle.wheel_radius_m
V_M_S = 20.0
DT_S = 0.01
SLIP_M_S = 1.0  # twice rules.excitation_min_slip_m_s


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


#: the state file of a car in service on four tires of one rolling radius, learnt: its
#: excitation threshold is the configured one (a first drive's, which allows for radii
#: not learnt yet, is tests/core/test_rolling_radius.py's)
IN_SERVICE = {"version": 1, "radius_learned_s": 3600.0,
              "wheels": {w: {"radius_log": 0.0} for w in ("FL", "FR", "RL", "RR")}}


def in_service(eng: Engine) -> Engine:
    assert eng.restore_state(IN_SERVICE) == []
    return eng


def engine(gains: Gains, **rules: float) -> Engine:
    overrides = {"rules.arm_learning_s": 0.0, **{f"rules.{k}": v for k, v in rules.items()}}
    cfg = load_config(CONFIG, overrides=overrides)
    assert cfg.vehicle.wheel_radius_m == R_M
    return in_service(build_engine(cfg, gains=gains)[0])


def drive(slips: dict[int, list[tuple[float, float]]], t_end_s: float = 4.0):
    """Frames at 100 Hz; wheel w slips by SLIP_M_S inside each (t0, t1) of slips[w]."""
    n = round(t_end_s / DT_S)
    for k in range(n):
        t = round(k * DT_S, 6)
        om = []
        for w in range(4):
            slip = any(t0 <= t < t1 for t0, t1 in slips.get(w, []))
            om.append((V_M_S - (SLIP_M_S if slip else 0.0)) / R_M)
        yield WheelInputs(t, tuple(om), (0.0, 0.0, 0.0, 0.0))


def run(eng: Engine, slips, t_end_s: float = 4.0, *, watch: int | None = None):
    """Feed the drive; returns (judged (wheel, t, value) list, events, sink sizes of
    ``watch`` after each frame as (t, n))."""
    sink: list[tuple[int, float, float]] = []
    eng.judged_sink = sink
    events = []
    sizes = []
    for inp in drive(slips, t_end_s):
        events += eng.on_inputs(inp)
        if watch is not None:
            sizes.append((inp.t_s, sum(1 for w, _t, _v in sink if w == watch)))
    return sink, events, sizes


def judged_times(sink, wheel: int) -> list[float]:
    return [round(t, 6) for w, t, _v in sink if w == wheel]


def test_a_lone_slip_is_judged_from_its_first_sample(gains: Gains) -> None:
    sink, _ev, _ = run(engine(gains, lone_slip_min_s=0.0), {0: [(1.0, 1.5)]})
    times = judged_times(sink, 0)
    assert times[0] == pytest.approx(1.0) and times[-1] == pytest.approx(1.49)
    assert len(times) == 50
    assert not judged_times(sink, 2) and not judged_times(sink, 3)


def test_waiting_for_confirmation_judges_the_same_samples_later(gains: Gains) -> None:
    slips = {0: [(1.0, 1.5)]}
    now, _, _ = run(engine(gains, lone_slip_min_s=0.0), slips)
    later, _, sizes = run(engine(gains, lone_slip_min_s=0.15), slips, watch=0)
    # exactly the same (wheel, t, residual) triples, in the same order
    assert [x for x in later if x[0] == 0] == [x for x in now if x[0] == 0]
    # none before the confirmation at 1.15 s, then the 15 held ones at once
    assert all(n == 0 for t, n in sizes if t < 1.15 - 1e-9)
    at = dict(sizes)
    assert at[1.15] == 16  # 1.00 .. 1.14 held, 1.15 itself judged directly
    assert at[1.16] == 17


def test_a_second_wheel_within_the_wait_vetoes_the_slip(gains: Gains) -> None:
    # FL slips alone first, FR joins 80 ms later: a front-wheel-drive car pulling away
    slips = {0: [(1.0, 1.3)], 1: [(1.08, 1.3)]}
    eng = engine(gains, lone_slip_min_s=0.15)
    sink, _, _ = run(eng, slips)
    assert not judged_times(sink, 0) and not judged_times(sink, 1)
    assert eng.lone_slips["vetoed"] >= 1
    # without the wait, FL's first 80 ms are judged
    sink0, _, _ = run(engine(gains, lone_slip_min_s=0.0), slips)
    assert judged_times(sink0, 0)[:8] == pytest.approx([1.0 + k * DT_S for k in range(8)])


def test_a_short_lone_slip_is_confirmed_after_it_ended(gains: Gains) -> None:
    # 50 ms alone, nothing else: confirmed at 1.15 s although it ended at 1.05 s
    eng = engine(gains, lone_slip_min_s=0.15)
    sink, _, sizes = run(eng, {0: [(1.0, 1.05)]}, watch=0)
    assert judged_times(sink, 0) == pytest.approx([1.0, 1.01, 1.02, 1.03, 1.04])
    assert dict(sizes)[1.14] == 0 and dict(sizes)[1.15] == 5
    assert eng.lone_slips["confirmed"] == 1 and eng.lone_slips["vetoed"] == 0


def test_held_violations_raise_the_alarm_on_confirmation(gains: Gains) -> None:
    # a threshold every residual exceeds: the alarm is the debounce of held samples
    for wait, t_alarm in ((0.0, 1.02), (0.15, 1.15)):
        eng = engine(gains, lone_slip_min_s=wait, residual_threshold_rad_s=1e-12)
        _, events, _ = run(eng, {0: [(1.0, 1.5)]})
        faults = [e for e in events if e.new == WheelState.JUMP_FAULT]
        assert [(e.wheel, round(e.t_s, 6)) for e in faults] == [(0, t_alarm)], wait
        assert sum(n for (w, _r), n in eng.alarms.items() if w == 0) == 1


def test_common_mode_slip_holds_judging_off(gains: Gains) -> None:
    # RL and RR slip together at 1.0-1.1 s (hold until 2.1 s); FL alone twice after
    slips = {2: [(1.0, 1.1)], 3: [(1.0, 1.1)], 0: [(1.5, 1.7), (2.5, 2.7)]}
    sink, _, _ = run(engine(gains, lone_slip_min_s=0.0, common_mode_hold_s=1.0), slips)
    times = judged_times(sink, 0)
    assert times and min(times) == pytest.approx(2.5) and max(times) < 2.7
    assert not judged_times(sink, 2) and not judged_times(sink, 3)
    sink, _, _ = run(engine(gains, lone_slip_min_s=0.0, common_mode_hold_s=0.0), slips)
    assert min(judged_times(sink, 0)) == pytest.approx(1.5)


def test_reset_drops_held_samples(gains: Gains) -> None:
    eng = engine(gains, lone_slip_min_s=0.15, residual_threshold_rad_s=1e-12)
    sink: list[tuple[int, float, float]] = []
    eng.judged_sink = sink
    events = []
    for inp in drive({0: [(1.0, 1.5)]}, 2.0):
        if inp.t_s == pytest.approx(1.1):
            eng.reset_alarms(0)  # an operator reset while 10 samples are held
        events += eng.on_inputs(inp)
    # the held samples from before the reset are gone: judged from 1.10 s on
    assert judged_times(sink, 0)[0] == pytest.approx(1.1)


def test_slips_in_turn_are_a_vehicle_event(gains: Gains) -> None:
    # ABS cycling the front wheels in turn: never two at once, each one alone
    slips = {0: [(1.0, 1.1), (1.6, 1.7)], 1: [(1.3, 1.4)]}
    sink, _, _ = run(engine(gains, lone_slip_min_s=0.0, common_mode_hold_s=1.0), slips)
    assert max(judged_times(sink, 0)) < 1.1  # FL's first slip only
    assert not judged_times(sink, 1)  # FR 0.2 s after FL
    sink, _, _ = run(engine(gains, lone_slip_min_s=0.0, common_mode_hold_s=0.0), slips)
    assert max(judged_times(sink, 0)) >= 1.6 and judged_times(sink, 1)


#: the car brakes (drives) this long before the tests' events, rolling: the torque
#: check's windows that judge the torque map (engine.TORQUE_FIT_MIN_WINDOWS)
LEAD_S = 6.0


def newton_drive(accel_m_s2: float, wheel_slip, t_end_s: float = 2.0, scale: float = 1.0,
                 lead_s: float = LEAD_S):
    """Frames at 100 Hz of a car that brakes (``accel_m_s2`` < 0) or drives at a
    constant acceleration from 20 m/s, each wheel road contact carrying the friction
    that gives it (``mu = a / g``, the paper's eq. 4 over four equal wheels) with the
    torque its wheel equation needs (``J omega_dot = -r mu Fn - T``; ``scale`` times
    it sent, a torque map that far off) at the speed ``wheel_slip(w, t)`` [m/s] below
    the car's, ``t`` counted from ``lead_s``; yields (inputs, the car's speed)."""
    veh = load_config(CONFIG).vehicle
    r, j, fn = veh.wheel_radius_m, veh.wheel_inertia_kg_m2, veh.normal_force_n
    mu = accel_m_s2 / GRAVITY_M_S2
    n = round((lead_s + t_end_s) / DT_S)
    prev: list[float] | None = None
    for k in range(n):
        t = round(k * DT_S, 6)
        v = 25.0 + accel_m_s2 * t
        om = [(v - wheel_slip(w, round(t - lead_s, 6))) / r for w in range(4)]
        dots = ([accel_m_s2 / r] * 4 if prev is None
                else [(a - b) / DT_S for a, b in zip(om, prev, strict=True)])
        prev = om
        tq = tuple(scale * (-r * mu * fn - j * d) for d in dots)
        yield WheelInputs(round(t - lead_s, 6), tuple(om), tq), v


def newton_slack_m_s(accel_m_s2: float, span_s: float) -> float:
    """How far the event's reference may move from the car's speed over ``span_s``: the
    acceleration the torques imply (the true one here) over the torque check's plausible
    scales (engine.TORQUE_SLOPE_OK), give or take engine.NEWTON_SLACK_G."""
    lo, hi = TORQUE_SLOPE_OK
    a = abs(accel_m_s2)
    return (max(a / lo - a, a - a / hi) + NEWTON_SLACK_G * GRAVITY_M_S2) * span_s


@pytest.mark.parametrize("accel_m_s2, dip_m_s", [(-2.0, 3.0), (2.0, -3.0)])
def test_in_a_vehicle_event_the_reference_is_the_wheel_nearest_the_vehicle(
        gains: Gains, accel_m_s2: float, dip_m_s: float) -> None:
    """Both front wheels in an ABS cycle (the car brakes: 3 and 2 m/s slower than
    it) or a TCS cycle (it drives: faster), the rear wheels rolling at the car's
    speed. The median of the four speeds is the mean of a slipping and a rolling wheel,
    1 m/s off, and would make the rolling rear wheels slip; the event's reference is
    the fastest wheel while the car brakes, the slowest while it drives."""
    eng = engine(gains)
    dips = (dip_m_s, dip_m_s * 2.0 / 3.0, 0.0, 0.0)
    for inp, _v in newton_drive(accel_m_s2, lambda w, t: dips[w] if t >= 1.0 else 0.0):
        eng.on_inputs(inp)
    assert eng.common_mode
    slips = eng.slip_measured_m_s
    assert slips[0] == pytest.approx(dip_m_s, abs=1e-9)
    assert slips[1] == pytest.approx(dip_m_s * 2.0 / 3.0, abs=1e-9)
    assert slips[2] == pytest.approx(0.0, abs=1e-9) and slips[3] == pytest.approx(0.0, abs=1e-9)


def all_slip(accel_m_s2: float):
    """An ABS (TCS) stop, the front wheels in their cycles 3 m/s off the car from 0.5
    s, in which all four then slip at once from 1 s, by 4 m/s more each second (wheel
    w 1 + 0.1 w times that)."""
    sign = -1.0 if accel_m_s2 < 0.0 else 1.0

    def slip(w: int, t: float) -> float:
        front = 3.0 if w < 2 and t >= 0.5 else 0.0
        return -sign * (front + 4.0 * max(t - 1.0, 0.0) * (1.0 + 0.1 * w))
    return slip


def worst_reference_error(eng: Engine, frames) -> float:
    """The largest |reference - the car's speed| [m/s] from 1 s on."""
    worst = 0.0
    for inp, v in frames:
        eng.on_inputs(inp)
        if inp.t_s >= 1.0:
            worst = max(worst, abs(eng._v_m_s - v))
    return worst


@pytest.mark.parametrize("accel_m_s2", [-2.0, 2.0])
def test_when_every_wheel_slips_the_reference_follows_the_cars_deceleration(
        gains: Gains, accel_m_s2: float) -> None:
    """:func:`all_slip`, the wheels carrying the same friction throughout: the fastest
    (slowest) wheel, RL, is 4.75 m/s off the car at 2 s. The reference moves at most
    at the rate the measured friction allows the car (within the torque check's
    plausible scales, engine.TORQUE_SLOPE_OK, and engine.NEWTON_SLACK_G), so it and
    each wheel's measured slip are within that of the truth: 3 m/s after the second."""
    slip = all_slip(accel_m_s2)
    eng = engine(gains)
    worst = worst_reference_error(eng, newton_drive(accel_m_s2, slip))
    assert eng.common_mode
    direction = "brake" if accel_m_s2 < 0.0 else "drive"
    fit = eng.torque_fit()[direction]
    assert fit["windows"] >= TORQUE_FIT_MIN_WINDOWS and fit["slope"] == pytest.approx(1.0, rel=0.05)
    bound = newton_slack_m_s(accel_m_s2, 1.0) + 0.05
    assert worst <= bound < 4.0  # the fastest (slowest) wheel's 4.75 m/s
    for w in range(4):
        assert abs(eng.slip_measured_m_s[w] - slip(w, 1.99)) <= bound


@pytest.mark.parametrize("lead_s, scale", [(0.0, 1.0), (LEAD_S, 3.0)])
def test_torques_the_torque_check_has_not_accepted_are_no_evidence_of_the_cars_speed(
        gains: Gains, lead_s: float, scale: float) -> None:
    """:func:`all_slip` braking, from the first sample (the torque check has judged no
    map yet, engine.TORQUE_FIT_MIN_WINDOWS), or after the lead with torques three
    times too large (a slope the check rejects, outside engine.TORQUE_SLOPE_OK): the
    torques say nothing of the car's speed, and the reference is the fastest wheel,
    4.75 m/s below the car at the end."""
    eng = engine(gains)
    worst = worst_reference_error(
        eng, newton_drive(-2.0, all_slip(-2.0), lead_s=lead_s, scale=scale))
    fit = eng.torque_fit()["brake"]
    lo, hi = TORQUE_SLOPE_OK
    assert (fit["windows"] < TORQUE_FIT_MIN_WINDOWS
            or not lo <= (fit["slope"] or 0.0) <= hi)
    assert worst > 4.5  # RL's 4.75 m/s (the curve the four speeds suggest moves it)


def test_a_wheel_released_from_abs_does_not_lift_the_reference(gains: Gains) -> None:
    """An ABS stop: both front wheels cycle 3 m/s below the car from 0.5 s; at 1 s RR,
    released from its own cycle, spins up past the car by 0.5 m/s for three samples
    (its bristles unwinding). The fastest wheel is then no speed the car can have: the
    reference moves from the car's speed by the slack of those 30 ms alone, and the
    rolling RL measures no slip (the excitation threshold is 0.5 m/s)."""
    eng = engine(gains)

    def slip(w: int, t: float) -> float:
        if w < 2:
            return 3.0 if t >= 0.5 else 0.0
        return -0.5 if w == 3 and 1.0 <= t < 1.03 else 0.0

    worst = 0.0
    rl = 0.0
    for inp, v in newton_drive(-2.0, slip, t_end_s=1.2):
        eng.on_inputs(inp)
        if inp.t_s >= 0.9:
            worst = max(worst, eng._v_m_s - v)
            rl = max(rl, abs(eng.slip_measured_m_s[2]))
    assert eng.common_mode
    assert worst <= newton_slack_m_s(-2.0, 0.03) + 0.01 < 0.15
    assert rl < 0.1


def test_without_a_torque_signal_the_event_reference_is_the_median(gains: Gains) -> None:
    """No torque says whether the car brakes or drives: the median stays."""
    eng = engine(gains)
    for k in range(200):
        t = round(k * DT_S, 6)
        d = (3.0, 2.0) if t >= 1.0 else (0.0, 0.0)
        eng.on_inputs(WheelInputs(t, ((V_M_S - d[0]) / R_M, (V_M_S - d[1]) / R_M,
                                      V_M_S / R_M, V_M_S / R_M), (0.0,) * 4))
    assert eng.common_mode
    assert eng.slip_measured_m_s[2] == pytest.approx(-1.0, abs=1e-9)


# -- the breakaway test (rules.breakaway_dtheta_min) -------------------------------
#
# All four wheels brake the car with the torque that, by the wheel equation J omega_dot
# = -r mu Fn - T, makes each road contact carry the friction `demand` (|mu|), and the
# car decelerates at what the four carry (g mean |mu|, the paper's eq. 4); FL then
# slips away from the others. The observer measures that
# friction through the lag sigma1 / sigma0 (x1_meas), so the theta FL broke away at is
# mu_s / demand: an independent value the engine's reading is checked against.

DECEL_M_S2 = 2.0


def braking(demand: list[tuple[float, float]], slips: list[tuple[float, float]],
            t_end_s: float, v0_m_s: float = 25.0, fr_slips: bool = False,
            wheel_demand: dict[int, list[tuple[float, float]]] | None = None,
            fr_only: tuple[float, ...] | None = None, slip_m_s: float = SLIP_M_S):
    """Frames at 100 Hz; ``demand`` holds (from_s, |mu|) steps (``wheel_demand`` may
    give a wheel its own); FL slips inside each (t0, t1) of ``slips``, ramping from 0
    to ``slip_m_s`` over 0.1 s from t0 (the other wheels roll; FR slips with FL when
    ``fr_slips``, in the slips starting at ``fr_only`` only if given). A negative
    ``slip_m_s`` turns the wheels faster than the vehicle, against their torque."""
    veh = load_config(CONFIG).vehicle
    r, j, fn = veh.wheel_radius_m, veh.wheel_inertia_kg_m2, veh.normal_force_n
    steps = [(wheel_demand or {}).get(w, demand) for w in range(4)]
    n = round(t_end_s / DT_S)
    v = v0_m_s
    for k in range(n):
        t = round(k * DT_S, 6)
        mus = [[m for t0, m in st if t >= t0][-1] for st in steps]
        decel = GRAVITY_M_S2 * sum(mus) / 4.0  # the friction carried brakes the car
        if k:
            v -= decel * DT_S
        omega_dot = -decel / r
        torques = tuple(r * mu * fn - j * omega_dot for mu in mus)  # J w' = -r (-mu) Fn - T
        slip = sum(slip_m_s * min(max((t - t0) / 0.1, 0.0), 1.0)
                   for t0, t1 in slips if t < t1)
        fr = sum(slip_m_s * min(max((t - t0) / 0.1, 0.0), 1.0) for t0, t1 in slips
                 if t < t1 and (fr_only is None or t0 in fr_only)) if fr_slips else 0.0
        om = [(v - slip) / R_M, (v - fr) / R_M] + [v / R_M] * 2
        yield WheelInputs(t, tuple(om), torques)


def run_braking(eng: Engine, demand=((0.0, 0.3),), slip_from_s: float = 2.0,
                t_end_s: float = 2.6, **kw):
    sink: list[tuple[int, float, float]] = []
    eng.judged_sink = sink
    for inp in braking(list(demand), [(slip_from_s, math.inf)], t_end_s, **kw):
        eng.on_inputs(inp)
    return sink


def engine_theta0(gains: Gains, theta0: float, **rules: float) -> Engine:
    overrides = {"rules.arm_learning_s": 0.0, "observer.theta_init": theta0,
                 **{f"rules.{k}": v for k, v in rules.items()}}
    return in_service(build_engine(load_config(CONFIG, overrides=overrides), gains=gains)[0])


def test_the_breakaway_reading_is_the_theta_of_the_friction_carried(gains: Gains) -> None:
    mu_s = load_config(CONFIG).tire.mu_s
    eng = engine_theta0(gains, 1.0)
    run_braking(eng)
    assert eng.lone_slips["confirmed"] == 1
    assert eng.breakaway_theta[0] == pytest.approx(mu_s / 0.3, rel=0.01)
    assert eng.breakaway_theta[1:] == [math.inf] * 3  # no episode on the other wheels


def test_the_breakaway_reading_looks_back_one_window(gains: Gains) -> None:
    # 0.6 carried until 1.0 s, 0.3 from then on, the slip at 2.0 s: a 0.5 s window
    # reads 0.3; a 3 s window still sees the 0.6
    mu_s = load_config(CONFIG).tire.mu_s
    demand = ((0.0, 0.6), (1.0, 0.3))
    for window, carried in ((0.5, 0.3), (3.0, 0.6)):
        eng = engine_theta0(gains, 1.0, breakaway_window_s=window)
        run_braking(eng, demand)
        assert eng.breakaway_theta[0] == pytest.approx(mu_s / carried, rel=0.01), window


def test_a_slip_at_the_grip_theta_hat_promised_is_not_judged(gains: Gains) -> None:
    """theta_hat 0.1 short of the threshold below the breakaway theta: the wheel only
    reached its own limit; 0.1 beyond: a loss of grip, judged as before (the slide
    test off). With it on, the wheel's first slip has the rolling bound to go by: it
    carried 0.3 and slides carrying 0.3, no loss, so theta_hat's error is not judged."""
    mu_s = load_config(CONFIG).tire.mu_s
    d = load_config(CONFIG).rules.breakaway_dtheta_min
    theta_brk = mu_s / 0.3
    near = engine_theta0(gains, theta_brk - d + 0.1, slide_error=0.0)
    assert not judged_times(run_braking(near), 0)
    assert near.lone_slips["grip_consistent"] == 1 and near.lone_slips["confirmed"] == 1
    far = engine_theta0(gains, theta_brk - d - 0.1, slide_error=0.0)
    times = judged_times(run_braking(far), 0)
    assert times and times[0] == pytest.approx(2.05, abs=0.011)  # from the slip's start
    assert far.lone_slips["grip_consistent"] == 0
    # 0 switches the test off: the same slip as `near` is judged
    off = engine_theta0(gains, theta_brk - d + 0.1, breakaway_dtheta_min=0.0, slide_error=0.0)
    assert judged_times(run_braking(off), 0) == times
    bound = engine_theta0(gains, theta_brk - d - 0.1)
    assert not judged_times(run_braking(bound), 0)
    assert bound.lone_slips["grip_consistent"] == 1
    assert bound.roll_bound_theta[0] == pytest.approx(theta_brk, rel=0.02)


def test_a_vehicle_event_ends_rule_2s_hold(gains: Gains) -> None:
    """theta_hat starts outside the band (5.5 > theta_bar + dtheta_max = 4.5). FL slips
    alone for 30 ms: rule 2 keeps judging for excitation_hold_s (0.5 s) after, and its
    10-sample debounce raises SHIFT_FAULT. If FR starts slipping right after FL (a
    vehicle event), the hold ends there: 3 judged samples, no alarm."""
    cfg = load_config(CONFIG)
    assert cfg.band.theta_bar + cfg.band.dtheta_max < 5.5
    assert cfg.rules.shift_trigger_samples == 10 and cfg.rules.excitation_hold_s == 0.5
    alone = {0: [(1.0, 1.03)]}
    event = {0: [(1.0, 1.03)], 1: [(1.03, 1.3)]}
    for slips, raised in ((alone, True), (event, False)):
        eng = engine_theta0(gains, 5.5, lone_slip_min_s=0.0)
        _, events, _ = run(eng, slips)
        shifts = [e for e in events if e.new == WheelState.SHIFT_FAULT]
        assert bool(shifts) == raised, slips
        if raised:
            assert shifts[0].wheel == 0 and 1.08 < shifts[0].t_s < 1.53


def fl_slips(gains: Gains, starts: list[float], demand: list[tuple[float, float]],
             theta0: float = 2.8, events: list | None = None, fr_slips: bool = False,
             slip_m_s: float = SLIP_M_S, **rules: float) -> tuple[Engine, list[list[float]]]:
    """FL slips for 0.3 s from each of ``starts`` under the ``demand`` steps (FR with
    it when ``fr_slips``); returns the engine and, per slip, the times rule 1 judged
    (the engine's events are added to ``events`` if given)."""
    eng = engine_theta0(gains, theta0, **rules)
    sink: list[tuple[int, float, float]] = []
    eng.judged_sink = sink
    for inp in braking(demand, [(t0, t0 + 0.3) for t0 in starts], starts[-1] + 0.5,
                       v0_m_s=40.0, fr_slips=fr_slips, slip_m_s=slip_m_s):
        evs = eng.on_inputs(inp)
        if events is not None:
            events += evs
    times = judged_times(sink, 0)
    bounds = [*starts, math.inf]
    return eng, [[t for t in times if bounds[k] <= t < bounds[k + 1]]
                 for k in range(len(starts))]


def two_slips(gains: Gains, gap_s: float, **rules: float) -> tuple[Engine, list[float]]:
    """FL slips at 2.0 s carrying 0.3 (reads mu_s/0.3 = 3.0; with theta_hat 2.8 that
    slip shows no loss of grip), then, ``gap_s`` later, carrying 0.2 (reads 4.5: 1.5
    less grip); returns the engine and the judged times of the second slip."""
    eng, judged = fl_slips(gains, [2.0, 2.0 + gap_s], [(0.0, 0.3), (2.6, 0.2)], **rules)
    return eng, judged[1]


def test_a_lone_slip_is_judged_against_the_wheels_previous_reading(gains: Gains) -> None:
    """1.5 less grip than the reading gap_s before is a jump while 0.75 + 0.1 gap_s
    (breakaway_dtheta_min + breakaway_drift_per_s * gap) is smaller: at 5 s (1.25), not
    at 10 s (1.75), where the road may have changed in between; drift 0 judges both."""
    cfg = load_config(CONFIG)
    mu_s = cfg.tire.mu_s
    assert (cfg.rules.breakaway_dtheta_min, cfg.rules.breakaway_drift_per_s) == (0.75, 0.1)
    near, times = two_slips(gains, 5.0)
    assert times and times[0] == pytest.approx(7.05, abs=0.011)
    assert near.lone_slips["grip_consistent"] == 1  # the first slip only
    assert near.breakaway_theta[0] == pytest.approx(mu_s / 0.2, rel=0.01)
    # read at the confirmation, lone_slip_min_s after the slip began
    assert near.breakaway_t_s[0] - times[0] == pytest.approx(cfg.rules.lone_slip_min_s,
                                                             abs=0.011)
    far, times = two_slips(gains, 10.0)
    assert times == [] and far.lone_slips["grip_consistent"] == 2
    assert far.slip_theta_hat[0] < mu_s / 0.2 - 0.75  # theta_hat alone would judge it
    _, times = two_slips(gains, 10.0, breakaway_drift_per_s=0.0)
    assert times and times[0] == pytest.approx(12.05, abs=0.011)


def test_a_slip_in_a_vehicle_event_is_read_too(gains: Gains) -> None:
    """FL and FR slip together: no lone slip, no judged sample, and both readings are
    the theta of the friction carried (the reference of the wheels' next lone slip).
    FL's slip begins a sample after FR's (the event's reference arrives between their
    samples), so its reading's window (half to a whole breakaway_window_s back) opens
    inside the slip's ramp, where the wheel's inertia takes 2 % of the friction."""
    mu_s = load_config(CONFIG).tire.mu_s
    eng = engine_theta0(gains, 1.0)
    assert not judged_times(run_braking(eng, fr_slips=True), 0)
    assert eng.lone_slips["confirmed"] == 0
    assert eng.breakaway_theta[:2] == pytest.approx([mu_s / 0.3] * 2, rel=0.025)
    assert all(2.0 < t < 2.6 for t in eng.breakaway_t_s[:2])


def test_a_step_of_grip_does_not_become_the_reference(gains: Gains) -> None:
    """3.0, then 4.5 two seconds later (a step: judged), then 4.5 again 0.6 s after
    that: still a step against 3.0, so judged too. Had the first reading of the new
    grip become the reference, the third slip would look like no loss at all."""
    starts = [2.0, 4.0, 4.6]
    eng, judged = fl_slips(gains, starts, [(0.0, 0.3), (2.6, 0.2)])
    assert judged[0] == [] and judged[1] and judged[2]
    assert eng.lone_slips["grip_consistent"] == 1  # the first slip only
    assert eng.slip_theta_hat[0] < 4.5 - 0.75  # theta_hat has not learnt 4.5 yet


# -- the breakaway step (rules.breakaway_step_readings) ---------------------------
#
# Two ABS stops as the engine sees them: FL and FR slip together for 0.2 s every
# 0.5 s (a vehicle event, so rule 1 judges nothing), each cycle read. Both carry 0.3
# (read about mu_s / 0.3) until FL's grip drops at 2.6 s, between the stops, to carry
# 0.2 (reads about mu_s / 0.2: a step of 1.2-1.4 against the last reading of the
# first stop, beyond 0.75 + 0.1/s of drift). The second stop's cycles read it.

CYCLES = [2.0, 2.5, 3.5, 4.0, 4.5]


def abs_stop(gains: Gains, fl: float = 0.2, fr: float = 0.3, fr0: float = 0.3,
             fl0: float = 0.3, slip_m_s: float = SLIP_M_S, step_s: float = 2.6,
             **rules: float):
    """An ABS stop: both front wheels slip 0.2 s from each of CYCLES, carrying fl0 and
    fr0, then fl and fr from ``step_s`` (2.6: inside the cycle from 2.5 s)."""
    eng = engine_theta0(gains, 2.5, **rules)
    sink: list[tuple[int, float, float]] = []
    eng.judged_sink = sink
    events = []
    demand = {0: [(0.0, fl0), (step_s, fl)], 1: [(0.0, fr0), (step_s, fr)]}
    for inp in braking([(0.0, 0.3)], [(t0, t0 + 0.2) for t0 in CYCLES], 5.0, v0_m_s=40.0,
                       fr_slips=True, wheel_demand=demand, slip_m_s=slip_m_s):
        events += eng.on_inputs(inp)
    return eng, events, sink


def test_steps_of_grip_in_an_abs_stop_raise_a_jump_on_that_wheel(gains: Gains) -> None:
    mu_s = load_config(CONFIG).tire.mu_s
    rules = load_config(CONFIG).rules
    assert rules.breakaway_step_readings == 2 and rules.breakaway_step_at_once_dtheta == 1.5
    eng, events, sink = abs_stop(gains)
    assert sink == [] and eng.lone_slips["confirmed"] == 0  # rule 1 is blind here
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [(e.wheel, e.rule) for e in raised] == [(0, Rule.JUMP)]
    # the second step, read in the cycle from 4.0 s (FL's reading waits for FR's, read
    # in the same sample, so FL's state shows it at its next one); the first, 1.1
    # above the reference, is no step to raise at once
    assert 4.1 <= raised[0].t_s <= 4.35
    assert eng.step_alarms == [1, 0, 0, 0] and eng.alarms[(0, Rule.JUMP)] == 1
    # the reading: the friction carried, less the wheel's inertia share of the slip
    assert eng.breakaway_theta[0] == pytest.approx(mu_s / 0.2, rel=0.08)
    assert eng.breakaway_theta[1] == pytest.approx(mu_s / 0.3, rel=0.08)
    # one and three readings in a row: one cycle earlier and later; 0: off
    _, events, _ = abs_stop(gains, breakaway_step_readings=1)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert len(raised) == 1 and 3.6 <= raised[0].t_s <= 3.8
    _, events, _ = abs_stop(gains, breakaway_step_readings=3)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert len(raised) == 1 and 4.6 <= raised[0].t_s <= 4.8
    eng, events, _ = abs_stop(gains, breakaway_step_readings=0)
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert eng.step_alarms == [0, 0, 0, 0]


def test_a_step_large_against_a_low_reference_raises_at_once(gains: Gains) -> None:
    """FL and FR carry 0.6 in the first stop (read about 1.5); FL carries 0.33 from
    2.6 s (reads about 2.6): a step of about 1.1, less than the 1.5 that raises at once
    anywhere, but 70 % of FL's reference and of FR's reading. With the default
    rules.breakaway_step_at_once_ratio 0.5 (a reading's error is relative to it) it is
    raised at the first reading of the second stop; with 0 (off), at the second. The
    first stop's step of 1.2 against 2.9 (40 %) waits for the second reading under
    0.5 too."""
    assert load_config(CONFIG).rules.breakaway_step_at_once_ratio == 0.5
    low = {"fl0": 0.6, "fr0": 0.6, "fr": 0.6, "fl": 0.33}
    eng, events, _ = abs_stop(gains, **low)
    assert eng._read_along == [True, True, False, False]  # slips along the torque
    assert eng._grip_ref[0] == pytest.approx(1.5, abs=0.1)
    assert 1.0 <= eng.breakaway_theta[0] - eng._grip_ref[0] < 1.5
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [e.wheel for e in raised] == [0] and 3.6 <= raised[0].t_s <= 3.8
    assert eng.step_alarms == [1, 0, 0, 0]
    _, events, _ = abs_stop(gains, breakaway_step_at_once_ratio=0.0, **low)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [e.wheel for e in raised] == [0] and 4.1 <= raised[0].t_s <= 4.35
    _, events, _ = abs_stop(gains)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [e.wheel for e in raised] == [0] and 4.1 <= raised[0].t_s <= 4.35


def test_a_step_read_in_a_slip_against_the_torque_waits_for_a_second_reading(
    gains: Gains,
) -> None:
    """A lone slip in which FL turns 1 m/s *faster* than the others under its braking
    torque: no breakaway (a braked wheel turns no faster than the car) but the
    reference speed's error (outside a vehicle event the reference is the median; an
    outer wheel in a curve turns faster than it). Carrying 0.2 after 0.3, FL reads
    4.1 against its 2.85, a step of 45 %, but a step read against the torque does not
    raise at once (before this test, 4.06 against 2.61 was the one false alarm of 200
    fault-free hours); the slide test reads only friction opposing the slip. Along the
    torque the same slip raises at once."""
    events: list = []
    eng, _ = fl_slips(gains, [2.0, 3.0], [(0.0, 0.3), (2.6, 0.2)], events=events,
                      slip_m_s=-SLIP_M_S)
    assert eng.lone_slips["confirmed"] == 2 and eng._read_along[0] is False
    assert 0.85 <= eng.breakaway_theta[0] - eng._grip_ref[0] < 0.5 * 3.0
    assert [e for e in events if e.new == WheelState.JUMP_FAULT] == []
    assert eng.step_alarms == [0, 0, 0, 0]
    events = []
    eng, _ = fl_slips(gains, [2.0, 3.0], [(0.0, 0.3), (2.6, 0.2)], events=events)
    assert [e.raised_by for e in events if e.new == WheelState.JUMP_FAULT] == [
        "breakaway_step"]


def lone_steps(gains: Gains, carried: float, **rules: float) -> tuple[Engine, list]:
    """FL slips alone at 2.0 s carrying 0.3 (reads mu_s / 0.3 = 3.0, the reference)
    and at 3.0 s carrying ``carried``; returns the engine and the jump events."""
    events: list = []
    eng, _ = fl_slips(gains, [2.0, 3.0], [(0.0, 0.3), (2.6, carried)], events=events,
                      **rules)
    return eng, [e for e in events if e.new == WheelState.JUMP_FAULT]


def test_one_step_read_in_a_lone_slip_raises_at_once(gains: Gains) -> None:
    """Carrying 0.23 FL reads 3.87: 0.87 less grip than 1 s before, a step beyond
    0.75 + 0.1/s of drift, but only 29 % of the reference, nothing to raise at once
    in an ABS stop. Read in a lone slip (the way a tire fault shows) it raises the
    jump at once, at the reading (lone_slip_min_s after the slip began);
    rules.breakaway_step_at_once_lone false leaves it to a second reading. Carrying
    0.24 (reads 3.71, within drift) is no step and raises nothing."""
    cfg = load_config(CONFIG)
    assert cfg.rules.breakaway_step_at_once_lone is True
    eng, raised = lone_steps(gains, 0.23)
    assert eng.lone_slips["confirmed"] == 2
    assert 0.85 <= eng.breakaway_theta[0] - 3.0 < 0.3 * 3.0
    assert [(e.wheel, e.rule) for e in raised] == [(0, Rule.JUMP)]
    # at the reading: the slip crosses the threshold half-way up its 0.1 s ramp
    assert raised[0].t_s == pytest.approx(eng.breakaway_t_s[0], abs=0.011)
    assert eng.breakaway_t_s[0] == pytest.approx(3.05 + cfg.rules.lone_slip_min_s, abs=0.011)
    assert eng.step_alarms == [1, 0, 0, 0]
    # (the slide test off: it judges this slip at once too, see the slide tests below)
    eng, raised = lone_steps(gains, 0.23, breakaway_step_at_once_lone=False, slide_error=0.0)
    assert raised == [] and eng.step_alarms == [0, 0, 0, 0]
    eng, raised = lone_steps(gains, 0.23, breakaway_step_at_once_lone=False)
    assert [e.raised_by for e in raised] == ["slide"] and eng.step_alarms == [0, 0, 0, 0]
    eng, raised = lone_steps(gains, 0.24, slide_error=0.0)
    assert raised == [] and eng.step_alarms == [0, 0, 0, 0]
    # no step, but (slide_error 0: readings without error) less grip than the reference
    # beyond drift, which no road explains: not the reference either
    assert eng._grip_ref[0] == pytest.approx(load_config(CONFIG).tire.mu_s / 0.3, rel=0.01)
    assert eng.breakaway_theta[0] > eng._grip_ref[0] + 0.1


def test_a_loss_of_grip_read_as_a_staircase_is_one_step(gains: Gains) -> None:
    """FL slips alone four times, 0.6-1.2 s apart, carrying 0.8, 0.55, 0.4 and 0.3:
    it reads 1.13, 1.61, 2.09, 2.80 (the way a drop of grip reads in ABS cycles: the
    breakaway window's peak friction from before the drop fades out). No reading is
    breakaway_dtheta_min (0.75) above the one before, but the third is 0.97 above the
    first, 0.81 beyond drift: a step, raised at once (read in a lone slip). A reading
    beyond the readings' error and drift but short of a step is no road and not the
    wheel's known grip, so it does not become the reference; the engine before this
    rule moved the reference up each time and raised nothing (drive jump-first-50 of
    tuning seed 20261228: FR read 1.12, 1.65, 2.30, 3.33 after its theta jumped by 2.3
    in an ABS stop, and was missed). slide_error 0 turns the slide test off."""
    events: list = []
    eng, _ = fl_slips(gains, [2.0, 3.0, 3.6, 4.2],
                      [(0.0, 0.8), (2.6, 0.55), (3.4, 0.4), (4.0, 0.3)], theta0=1.0,
                      events=events, slide_error=0.0)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [(e.wheel, e.raised_by) for e in raised] == [(0, "breakaway_step")]
    assert raised[0].t_s == pytest.approx(3.81, abs=0.011)  # at the third reading
    assert eng._grip_ref[0] == pytest.approx(load_config(CONFIG).tire.mu_s / 0.8, rel=0.01)
    assert eng.step_alarms == [1, 0, 0, 0]


def test_a_step_counts_only_if_the_axle_mate_reads_no_step(gains: Gains) -> None:
    """FL reads 1.2 less grip while FR reads 0.35 less (carrying 0.27, no step): FL's
    steps count. With FR at 2.5 less too (carrying 0.15) both wheels of the axle step
    at once: the axle, not a tire, and neither counts. (Both are read in the same
    sample, FL first: FL's reading waits for FR's, or FR's reading of the stop before
    would let FL's count.)"""
    eng, events, _ = abs_stop(gains, fl=0.2, fr=0.27)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [e.wheel for e in raised] == [0] and eng.step_alarms == [1, 0, 0, 0]
    eng, events, _ = abs_stop(gains, fl=0.2, fr=0.15)
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert eng.step_alarms == [0, 0, 0, 0]


def test_a_step_counts_only_if_the_wheel_reads_less_grip_than_its_mate(
    gains: Gains,
) -> None:
    """FR carries 0.2 throughout (its grip reads about mu_s / 0.2 every cycle); FL
    carries 0.3 in the first stop and 0.2 in the second: a step against FL's own
    reference, but FL reads what its mate reads. That is FL's reference having been
    low, not a tire losing grip: nothing is raised."""
    eng, events, _ = abs_stop(gains, fl=0.2, fr=0.2, fr0=0.2)
    assert eng.breakaway_theta[0] == pytest.approx(eng.breakaway_theta[1], abs=0.1)
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert eng.step_alarms == [0, 0, 0, 0]



def test_steps_above_the_projection_bound_count_up_to_the_reading_ceiling(
    gains: Gains,
) -> None:
    """A tire losing grip on snow reads above observer.theta_max (6): FL carrying 0.12
    reads 6.5-7.5 (mu_s / 0.12 less the wheel's inertia share), a step of 3.5 or more
    against its 3.0, and raises the jump as at 0.2. With rules.breakaway_theta_max at
    the projection bound those readings are dropped and nothing is raised; FL carrying
    0.05 (reads 18, an ABS release's friction) is no grip reading under the default
    ceiling of 12 either."""
    cfg = load_config(CONFIG)
    assert cfg.observer.theta_max == 6.0 and cfg.rules.breakaway_theta_max == 12.0
    mu_s = cfg.tire.mu_s
    eng, events, _ = abs_stop(gains, fl=0.12)
    assert 6.5 <= eng.breakaway_theta[0] <= mu_s / 0.12 + 0.5
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [(e.wheel, e.rule) for e in raised] == [(0, Rule.JUMP)]
    # a step of 3.5 and more: raised at once, at the first reading of the second stop
    assert 3.6 <= raised[0].t_s <= 3.8 and eng.step_alarms == [1, 0, 0, 0]
    _, events, _ = abs_stop(gains, fl=0.12, breakaway_step_at_once_dtheta=0.0,
                            breakaway_step_at_once_ratio=0.0)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert len(raised) == 1 and 4.1 <= raised[0].t_s <= 4.35  # 0: the second reading
    eng, events, _ = abs_stop(gains, fl=0.12, breakaway_theta_max=6.0)
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert eng.step_alarms == [0, 0, 0, 0]
    eng, events, _ = abs_stop(gains, fl=0.05)
    assert eng.breakaway_theta[0] > 12.0
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert eng.step_alarms == [0, 0, 0, 0]


# -- the breakaway band (rules.breakaway_band_readings) ----------------------------
#
# A shift in an ABS stop: FL and FR slip together for 0.15 s every 0.25 s from 2.0 s,
# each cycle read. FL's grip falls a little every cycle (theta mu_s / demand from 3.0
# to 7.2 in steps of 0.3: each less than a step against the reading before), FR's stays
# at 3.0. Rule 2 judges nothing in a vehicle event, and no reading is a step.

BAND_CYCLES = [2.0 + 0.25 * k for k in range(16)]
BAND_THETAS = [3.0 + 0.3 * k for k in range(15)]


def band_stop(gains: Gains, fr_follows: bool = False, fr_slips: bool = True,
              **rules: float):
    mu_s = load_config(CONFIG).tire.mu_s
    eng = engine_theta0(gains, 2.5, **rules)
    fl = [(0.0, 0.3)] + [(t0 - 0.05, mu_s / th)
                         for t0, th in zip(BAND_CYCLES[1:], BAND_THETAS, strict=False)]
    demand = {0: fl, 1: fl if fr_follows else [(0.0, 0.3)]}
    events = []
    reads: list[tuple[float, float, float]] = []
    seen = -math.inf
    for inp in braking([(0.0, 0.3)], [(t0, t0 + 0.15) for t0 in BAND_CYCLES], 6.0,
                       v0_m_s=40.0, fr_slips=fr_slips, wheel_demand=demand):
        events += eng.on_inputs(inp)
        if eng.breakaway_t_s[0] != seen:
            seen = eng.breakaway_t_s[0]
            reads.append((seen, eng.breakaway_theta[0], eng.breakaway_theta[1]))
    return eng, events, reads


def test_readings_out_of_the_band_in_an_abs_stop_raise_a_shift(gains: Gains) -> None:
    cfg = load_config(CONFIG)
    assert cfg.rules.breakaway_band_readings == 2
    out = cfg.band.theta_bar + cfg.band.dtheta_max + cfg.rules.breakaway_dtheta_min  # 5.25
    eng, events, reads = band_stop(gains)
    ths = [th for _t, th, _m in reads]
    # the readings rise by less than a step each time, and end out of the band
    assert all(b - a < 0.75 for a, b in itertools.pairwise(ths)), ths
    assert max(ths) >= out + 0.5 and all(2.5 <= m <= 3.5 for _t, _th, m in reads)
    raised = [e for e in events if e.new in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT)]
    assert [(e.wheel, e.new, e.rule) for e in raised] == [(0, WheelState.SHIFT_FAULT, Rule.SHIFT)]
    assert eng.band_alarms == [1, 0, 0, 0] and eng.step_alarms == [0, 0, 0, 0]
    assert eng.alarms[(0, Rule.SHIFT)] == 1 and eng.alarms[(0, Rule.JUMP)] == 0
    # at the second reading in a row at or above theta_bar + dtheta_max + dtheta_min
    # (FL's reading waits for FR's, taken in the same sample: FL's state shows the
    # alarm at its next sample)
    t_out = [t for t, th, _m in reads if th >= out]
    assert raised[0].t_s == pytest.approx(t_out[1] + DT_S, abs=1e-6)
    # 0: off; one reading: at the first
    eng, events, _ = band_stop(gains, breakaway_band_readings=0)
    assert not [e for e in events if e.new == WheelState.SHIFT_FAULT]
    assert eng.band_alarms == [0, 0, 0, 0]
    _, events, _ = band_stop(gains, breakaway_band_readings=1)
    raised = [e for e in events if e.new == WheelState.SHIFT_FAULT]
    assert len(raised) == 1 and raised[0].t_s == pytest.approx(t_out[0] + DT_S, abs=1e-6)


def test_the_band_counts_only_against_a_mate_reading_inside_it(gains: Gains) -> None:
    """Both front wheels read the same falling grip (the axle, not a tire), or FR does
    not slip at all (no reading to compare: a wheel rolling free while the others slip
    reads high too): no band alarm."""
    eng, _events, reads = band_stop(gains, fr_follows=True)
    assert max(m for _t, _th, m in reads) >= 5.25
    assert eng.band_alarms == [0, 0, 0, 0]
    eng, _events, _ = band_stop(gains, fr_slips=False)
    assert eng.breakaway_theta[1] == math.inf and eng.band_alarms == [0, 0, 0, 0]


def test_a_step_of_more_grip_raises_a_jump_against_a_mate_that_reads_less(
    gains: Gains,
) -> None:
    """A jump *down* in theta: FL carries 0.9 from 3.0 s, between two ABS cycles (reads
    1.0, 1.9 more grip than its 2.9) while FR keeps 0.3: JUMP_FAULT on FL at the first
    such reading (rules.breakaway_gain_readings 1), counted as a breakaway step: the
    reading of the cycle from 3.5 s, lone_slip_min_s after it began. (A gain inside a
    cycle is read as a mix of both frictions, and can become the reference.)
    Off with 0, nothing when FR gains the same grip (the road, not a tire), and
    nothing for a gain of 1.1 (FL at 0.5): a gain must be as large as a step raised
    at once (rules.breakaway_step_at_once_dtheta, 1.5; a healthy wheel on snow read
    1.1 more grip twice, one friction peak in two windows)."""
    cfg = load_config(CONFIG)
    assert cfg.rules.breakaway_gain_readings == 1
    eng, events, sink = abs_stop(gains, fl=0.9, step_s=3.0)
    assert sink == []
    assert eng.breakaway_theta[0] == pytest.approx(cfg.tire.mu_s / 0.9, rel=0.15)
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [(e.wheel, e.rule) for e in raised] == [(0, Rule.JUMP)]
    assert 3.6 <= raised[0].t_s <= 3.75 and eng.step_alarms == [1, 0, 0, 0]
    eng, events, _ = abs_stop(gains, fl=0.9, step_s=3.0, breakaway_gain_readings=0)
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]
    eng, events, _ = abs_stop(gains, fl=0.9, fr=0.9, step_s=3.0)
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert eng.step_alarms == [0, 0, 0, 0]
    eng, events, _ = abs_stop(gains, fl=0.5, step_s=3.0)
    assert eng.breakaway_theta[1] - eng.breakaway_theta[0] < 1.5
    assert not [e for e in events if e.new == WheelState.JUMP_FAULT]


def test_a_gain_counts_only_against_a_mate_read_after_the_reference(gains: Gains) -> None:
    """Both front wheels carry 0.2 in a stop (read about 4.4 each, FL's reference),
    then FL alone carries 0.4 in a slip at 3.5 s (reads about 2.2, a gain of 2). FR's
    latest reading is from the same cycle as FL's reference, 0.85 s old: it shows the
    road of the reference, not of now, so nothing is raised. With FR read in that slip
    too (still 4.4), FL's gain counts."""
    demand = {0: [(0.0, 0.2), (3.4, 0.4)], 1: [(0.0, 0.2)]}

    def stop(fr_only: tuple[float, ...]) -> tuple[Engine, list]:
        eng = engine_theta0(gains, 2.5)
        events = []
        for inp in braking([(0.0, 0.2)], [(2.0, 2.2), (2.5, 2.7), (3.5, 3.7)], 4.5,
                           v0_m_s=40.0, fr_slips=True, wheel_demand=demand,
                           fr_only=fr_only):
            events += eng.on_inputs(inp)
        return eng, [e for e in events if e.new == WheelState.JUMP_FAULT]

    eng, raised = stop((2.0, 2.5))
    assert eng.breakaway_t_s[1] < 3.0 and eng.breakaway_t_s[0] > 3.5
    assert eng.breakaway_theta[1] - eng.breakaway_theta[0] >= 1.5 + 0.1 * 0.85
    assert raised == [] and eng.step_alarms == [0, 0, 0, 0]
    eng, raised = stop((2.0, 2.5, 3.5))
    assert [(e.wheel, e.rule) for e in raised] == [(0, Rule.JUMP)]
    assert eng.step_alarms == [1, 0, 0, 0]


# -- what raised an alarm (issue 18) -------------------------------------------------
#
# Each fault event names its raiser and the quantity that raiser compared with its
# threshold: rule 1's judged residual, rule 2's theta_hat - theta_bar, or a breakaway
# reading against its reference or the band; the residual of the moment says nothing
# about a breakaway alarm.


def _faults(events: list) -> list:
    return [e for e in events if e.new in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT)]


def test_a_rule_1_alarm_names_rule_1_and_the_residual_it_judged(gains: Gains) -> None:
    eng = engine(gains, lone_slip_min_s=0.15, residual_threshold_rad_s=1e-12)
    _, events, _ = run(eng, {0: [(1.0, 1.5)]})
    (ev,) = _faults(events)
    assert (ev.rule, ev.raised_by, ev.threshold) == (Rule.JUMP, "residual", 1e-12)
    assert abs(ev.value) > ev.threshold
    assert eng.raised_by(0, Rule.JUMP) == ("residual", ev.value, ev.threshold)
    assert eng.step_alarms == [0, 0, 0, 0]


def test_a_rule_2_alarm_names_rule_2_and_theta_hats_distance_from_theta_bar(
    gains: Gains,
) -> None:
    band = load_config(CONFIG).band
    eng = engine_theta0(gains, 5.5, lone_slip_min_s=0.0)
    _, events, _ = run(eng, {0: [(1.0, 1.03)]})
    (ev,) = _faults(events)
    assert (ev.rule, ev.raised_by, ev.threshold) == (Rule.SHIFT, "band", band.dtheta_max)
    assert ev.value > band.dtheta_max and ev.value == pytest.approx(5.5 - band.theta_bar, abs=0.5)


def test_a_breakaway_step_names_the_step_and_the_reading_against_its_reference(
    gains: Gains,
) -> None:
    rules = load_config(CONFIG).rules
    _, events, _ = abs_stop(gains)
    (ev,) = _faults(events)
    assert (ev.rule, ev.raised_by) == (Rule.JUMP, "breakaway_step")
    # theta read less the reference, against breakaway_dtheta_min plus the drift allowed
    # since the reference was read (at most the 2.6 s between the stops)
    assert ev.value >= ev.threshold >= rules.breakaway_dtheta_min
    assert ev.threshold <= rules.breakaway_dtheta_min + rules.breakaway_drift_per_s * 2.6
    assert 1.0 <= ev.value <= 1.6  # reads mu_s / 0.2 against mu_s / 0.3 (about 1.3)
    # the step the other way: more grip than the reference
    _, events, _ = abs_stop(gains, fl=0.9, step_s=3.0)
    (ev,) = _faults(events)
    assert (ev.rule, ev.raised_by) == (Rule.JUMP, "breakaway_gain")
    assert ev.value >= ev.threshold >= rules.breakaway_step_at_once_dtheta


def test_a_breakaway_band_alarm_names_the_band_and_the_reading(gains: Gains) -> None:
    cfg = load_config(CONFIG)
    out = cfg.band.theta_bar + cfg.band.dtheta_max + cfg.rules.breakaway_dtheta_min
    _, events, _ = band_stop(gains)
    (ev,) = _faults(events)
    assert (ev.rule, ev.raised_by) == (Rule.SHIFT, "breakaway_band")
    assert ev.threshold == pytest.approx(out) and ev.value >= out


def test_describe_raise_names_the_rule_and_its_comparison() -> None:
    from tfdaemon.core.raisers import describe_raise

    assert describe_raise("residual", -7.3, 5.0) == (
        "rule 1 (residual): |residual| 7.30 > 5.00 rad/s")
    assert describe_raise("band", -2.31, 2.0) == (
        "rule 2 (band): |theta_hat - theta_bar| 2.31 > 2.00")
    assert describe_raise("breakaway_step", 1.31, 0.93) == (
        "breakaway step: theta read - reference 1.31 >= 0.93")
    assert describe_raise("breakaway_gain", 1.8, 1.5) == (
        "breakaway step (more grip): reference - theta read 1.80 >= 1.50")
    assert describe_raise("breakaway_band", 5.6, 5.25) == (
        "breakaway band: theta read 5.60 >= 5.25")
    assert describe_raise("restored", math.nan, math.nan) == (
        "restored from the state file (latched)")
    assert describe_raise("", math.nan, math.nan) == "unknown"


# -- the slide test (engine module doc, "The first slip") ----------------------------


def g_of(slip_m_s: float) -> float:
    """The Stribeck curve g(v) of config/tfdaemon.yaml's tire, eq. (1)."""
    tire = load_config(CONFIG).tire
    return tire.mu_c + (tire.mu_s - tire.mu_c) * math.exp(
        -math.sqrt(abs(slip_m_s) / tire.vs_m_s))


def ratio_range(carried: float, sliding: float, age_s: float) -> tuple[float, float]:
    """What the slide test should read of a ``braking`` slip: theta_s / U from the
    steady slide (SLIP_M_S, friction ``sliding``) to the worst of the 0.1 s ramp up
    to it, where the wheel decelerates by SLIP_M_S / 0.1 s more than the vehicle with
    the same torque, so the wheel equation carries ``J SLIP_M_S / (0.1 r^2 Fn)`` less
    friction, at the threshold's slip; U = mu_s / carried + tau age_s."""
    cfg = load_config(CONFIG)
    veh = cfg.vehicle
    drop = veh.wheel_inertia_kg_m2 * SLIP_M_S / (0.1 * veh.wheel_radius_m ** 2
                                                 * veh.normal_force_n)
    u = cfg.tire.mu_s / carried + cfg.band.tau_per_s * age_s
    steady = g_of(SLIP_M_S) / sliding / u
    ramp = g_of(cfg.rules.excitation_min_slip_m_s) / (sliding - drop) / u
    return steady, ramp


def first_slip(gains: Gains, carried: float, sliding: float, *, fr_slips: bool = False,
               **rules: float) -> tuple[Engine, list]:
    """FL rolls carrying ``carried`` until 2.9 s and ``sliding`` from then, and slips
    at 3.0 s for 0.3 s (its first slip: no reading before it); returns the engine and
    its JUMP_FAULT events."""
    events: list = []
    eng, _ = fl_slips(gains, [3.0], [(0.0, carried), (2.9, sliding)], theta0=2.5,
                      events=events, fr_slips=fr_slips, **rules)
    return eng, [e for e in events if e.new == WheelState.JUMP_FAULT]


def test_a_wheel_that_slides_below_what_it_carried_raises_at_its_first_slip(
        gains: Gains) -> None:
    """FL carried 0.3 rolling (theta <= mu_s / 0.3 = 3.0) until 0.1 s before it slips
    carrying 0.2 (a jump under a steady demand): theta_s = g(1 m/s) / 0.2 = 4.0, 1.33
    times the bound aged by tau: the slide test raises at the slip's confirmation,
    lone_slip_min_s after it began, with the ratio it read (x1_meas lags the friction
    by sigma1 / sigma0 = 0.12 s, so by then it reads at least 0.95 of the steady
    slide's ratio). The breakaway reading of that slip is the friction carried
    (mu_s / 0.3 = 3.0) and the 0.1 s since: no step (in the lumped LuGre plant it is
    the carried friction itself), and with the test off
    nothing is raised at that slip."""
    cfg = load_config(CONFIG)
    eng, raised = first_slip(gains, 0.3, 0.2)
    steady, ramp = ratio_range(0.3, 0.2, 0.1)
    assert 1.3 < steady < ramp < 1.7
    assert [(e.wheel, e.raised_by) for e in raised] == [(0, "slide")]
    assert steady * 0.95 <= raised[0].value <= ramp * 1.02
    assert raised[0].threshold == pytest.approx(1.0 + cfg.rules.slide_error)
    # the slip crosses the threshold half-way up its 0.1 s ramp, and is confirmed
    # lone_slip_min_s later
    assert raised[0].t_s == pytest.approx(3.05 + cfg.rules.lone_slip_min_s, abs=0.021)
    assert eng.slide_alarms == [1, 0, 0, 0] and eng.step_alarms == [0, 0, 0, 0]
    assert eng.roll_bound_theta[0] == pytest.approx(cfg.tire.mu_s / 0.3, rel=0.01)
    # the breakaway reading sees mostly what was carried: less than a step above it
    assert 0 < eng.breakaway_theta[0] - cfg.tire.mu_s / 0.3 < cfg.rules.breakaway_dtheta_min
    eng, raised = first_slip(gains, 0.3, 0.2, slide_error=0.0)
    assert raised == [] and eng.slide_alarms == [0, 0, 0, 0]


def test_a_wheel_that_slips_at_its_own_limit_raises_nothing(gains: Gains) -> None:
    """FL carries 0.3 and slides carrying 0.3: theta_s / U is g(1 m/s) / mu_s = 0.89
    in the steady slide (the Stribeck drop of a healthy wheel at its limit), up to
    1.01 in the ramp, where this synthetic slip carries 0.03 less. The engine's
    largest ratio lies there; nothing is raised."""
    eng, raised = first_slip(gains, 0.3, 0.3)
    assert raised == [] and eng.slide_alarms == [0, 0, 0, 0]
    steady, ramp = ratio_range(0.3, 0.3, 0.1)
    assert steady * 0.98 <= eng.slide_ratio_max[0] <= ramp * 1.02 < 1.1


def test_the_slide_test_judges_no_slip_in_a_vehicle_event(gains: Gains) -> None:
    """The same loss with FR slipping at once (two wheels: the road, or an ABS stop)
    is no lone slip: the slide test judges nothing (healthy wheels in ABS stops on snow
    read up to 1.23 times their bound on the tuning drives)."""
    eng, raised = first_slip(gains, 0.3, 0.2, fr_slips=True)
    assert all(e.raised_by != "slide" for e in raised) and eng.slide_alarms == [0, 0, 0, 0]
    assert eng.slide_ratio_max == [0.0, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("slip_at_s", [3.0, 12.0])
def test_the_rolling_bound_ages_by_tau(gains: Gains, slip_at_s: float) -> None:
    """FL carries 0.3 from 0 to 0.5 s only, then 0.22, and slides carrying 0.22: the
    bound 3.0 allows tau (0.1/s) of drift per second since. At 3.0 s it reads theta_s
    = 3.6 against 3.25 (1.12 steady) and raises. By 12.0 s the old bound has aged past
    what carrying 0.22 proves (mu_s / 0.22 = 4.09, tighter from 10.9 s on), and the
    slip is a healthy wheel at its limit: nothing."""
    cfg = load_config(CONFIG)
    eng = engine_theta0(gains, 2.5)
    events: list = []
    bounds = []
    for inp in braking([(0.0, 0.3), (0.5, 0.22)], [(slip_at_s, slip_at_s + 0.3)],
                       slip_at_s + 0.8, v0_m_s=40.0):
        events += eng.on_inputs(inp)
        if inp.t_s == slip_at_s:
            bounds.append((eng.roll_bound_theta[0], eng.roll_bound_t_s[0]))
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    (theta_roll, t_roll), = bounds
    if slip_at_s < 5:
        # (x1_meas rises to 0.3 with its 0.12 s lag from 0 at start-up: 98 % by 0.5 s)
        assert 0.4 <= t_roll <= 0.51 and theta_roll == pytest.approx(
            cfg.tire.mu_s / 0.3, rel=0.03)
        steady, ramp = ratio_range(0.3, 0.22, slip_at_s + 0.05 - t_roll)
        assert steady > 1.0 + cfg.rules.slide_error
        assert [e.raised_by for e in raised] == ["slide"]
        assert steady * 0.98 <= raised[0].value <= ramp * 1.02
    else:
        assert t_roll > 10.8 and theta_roll == pytest.approx(cfg.tire.mu_s / 0.22, rel=0.01)
        steady, ramp = ratio_range(0.22, 0.22, 0.0)
        assert raised == [] and eng.slide_ratio_max[0] <= ramp * 1.02


def test_coverage_counts_the_time_a_wheel_could_be_judged(gains: Gains) -> None:
    """FL slips alone for 0.3 s: 0.3 s excited, and judged 0.3 s plus rule 2's hold of
    excitation_hold_s after; the others roll: nothing. With FR slipping 0.1 s before
    it, FL's slip is a vehicle event: excited (alone again from 2.3 s), not judged."""
    hold = load_config(CONFIG).rules.excitation_hold_s
    eng = engine(gains)
    run(eng, {0: [(2.0, 2.3)]})
    assert eng.excited_s[0] == pytest.approx(0.3, abs=0.011)
    assert eng.judged_s[0] == pytest.approx(0.3 + hold, abs=0.021)
    assert eng.excited_s[1:] == [0.0, 0.0, 0.0] and eng.judged_s[1:] == [0.0, 0.0, 0.0]
    assert eng.snapshot(0).judged_s == eng.judged_s[0]
    both = engine(gains)
    run(both, {0: [(2.1, 2.4)], 1: [(2.0, 2.3)]})
    assert both.excited_s[0] >= 0.09 and both.judged_s[0] == 0.0


# -- the torque check (counters only: engine.TORQUE_MU_MAX, Engine.torque_fit) --------


@pytest.mark.parametrize("scale", [1.0, 10.0, -1.0])
def test_the_torque_check_reads_the_mappings_scale_from_the_vehicles_deceleration(
        gains: Gains, scale: float) -> None:
    """All four wheels roll and brake the car with torques that, through the wheel
    equation, carry 0.3 of friction each (``braking``: 0.3 g). The mapping is right,
    ten times too large, or of the wrong sign. The friction a torque implies is then
    mu = -(scale T + J omega_dot) / (r Fn), computed here from the helper's own
    numbers; the check fits the wheels' mean against the vehicle's acceleration in g,
    so the braking slope is mu / (-0.3) (1 for the right mapping), and a rolling wheel
    carrying more than 1.5 counts as implausible. Rule decisions do not read these
    counters."""
    veh = load_config(CONFIG).vehicle
    r, j, fn = veh.wheel_radius_m, veh.wheel_inertia_kg_m2, veh.normal_force_n
    omega_dot = -0.3 * GRAVITY_M_S2 / r
    torque = r * 0.3 * fn - j * omega_dot
    mu = -(scale * torque + j * omega_dot) / (r * fn)
    eng = engine(gains)
    for inp in braking([(0.0, 0.3)], [], 8.0, v0_m_s=30.0):
        eng.on_inputs(WheelInputs(inp.t_s, inp.omega_rad_s,
                                  tuple(scale * x for x in inp.torque_nm)))
    fit = eng.torque_fit()
    assert fit["drive"] == {"windows": 0, "slope": None}
    assert fit["brake"]["windows"] >= 14  # 8 s of 0.5 s windows, after the lag
    assert fit["brake"]["slope"] == pytest.approx(mu / -0.3, rel=0.03)
    if scale == 1.0:
        assert fit["brake"]["slope"] == pytest.approx(1.0, rel=0.03)
    assert all(n > 700 for n in eng.torque_rolling)
    if abs(mu) > 1.5:
        assert all(n >= 0.9 * m for n, m in zip(eng.torque_implausible, eng.torque_rolling,
                                                strict=True))
        assert eng.torque_mu_max[0] == pytest.approx(abs(mu), rel=0.03)
    else:
        assert eng.torque_implausible == [0, 0, 0, 0]


def test_the_torque_check_counts_no_window_with_a_wheel_slipping(gains: Gains) -> None:
    """FL slips from 1 s on (its 0.1 s ramp crosses the excitation threshold at 1.05 s,
    and against the curve read at 1.06 s: while the slip is small both axles' readings
    of a curve agree and their mean takes a quarter of it): from then no wheel rolls
    quietly, so no window and no rolling sample counts."""
    eng = engine(gains)
    for inp in braking([(0.0, 0.3)], [(1.0, math.inf)], 6.0, v0_m_s=30.0):
        eng.on_inputs(inp)
    assert eng.torque_fit()["brake"]["windows"] <= 2
    assert eng.torque_rolling == [106, 106, 106, 106]


def test_a_slip_cut_off_by_a_gap_is_not_read_after_it(gains: Gains) -> None:
    """FL starts to slip alone 0.05 s before the frames stop (a bus off, the end of a
    log); they come back 5 s later with all four wheels rolling. What FL did in the gap
    is unknown: its slip is neither confirmed nor read at the first samples after it
    (it was, from the rolling wheel's friction then, a "grip reading" of a slip that
    was over)."""
    eng = engine(gains)
    w = V_M_S / R_M
    for inp in drive({0: [(1.95, 2.0)]}, 2.0):
        eng.on_inputs(inp)
    assert eng._slip_since[0] is not None  # slipping, not read yet (lone_slip_min_s)
    for k in range(100):
        eng.on_inputs(WheelInputs(round(7.0 + k * DT_S, 6), (w, w, w, w), (0.0,) * 4))
    assert eng.breakaway_theta[0] == math.inf  # no reading
    assert eng.lone_slips["confirmed"] == 0


def rear_axle_event(fl_steps: list[tuple[float, float]], slide_at_s: float,
                    ) -> Iterator[WheelInputs]:
    """Frames at 100 Hz: both rear wheels slip from 1.0 to 2.0 s, ramping to 1 m/s over
    0.1 s (ABS cycling the rear axle: a vehicle event) while the front wheels roll, FL carrying the
    ``fl_steps`` (from_s, |mu|) friction; FL slips alone for 0.3 s from
    ``slide_at_s`` (ramping to SLIP_M_S over 0.1 s), its torque unchanged."""
    veh = load_config(CONFIG).vehicle
    r, j, fn = veh.wheel_radius_m, veh.wheel_inertia_kg_m2, veh.normal_force_n
    omega_dot = -DECEL_M_S2 / r
    for k in range(round((slide_at_s + 0.8) / DT_S)):
        t = round(k * DT_S, 6)
        mu = [m for t0, m in fl_steps if t >= t0][-1]
        v = 25.0 - DECEL_M_S2 * t
        rear = min(max((t - 1.0) / 0.1, 0.0), 1.0) if t < 2.0 else 0.0
        fl = SLIP_M_S * min(max((t - slide_at_s) / 0.1, 0.0), 1.0) if t < slide_at_s + 0.3 \
            else 0.0
        om = ((v - fl) / R_M, v / R_M, (v - rear) / R_M, (v - rear) / R_M)
        tq = r * 0.3 * fn - j * omega_dot
        yield WheelInputs(t, om, (r * mu * fn - j * omega_dot, tq, tq, tq))


def test_a_wheel_rolling_while_the_other_axle_slips_bounds_its_theta(gains: Gains) -> None:
    """FL carries 0.1 until 1.0 s, then 0.3 while ABS cycles the rear axle (1-2 s), then
    0.2, and slides alone at 3.5 s carrying 0.2 (theta_s = g(1 m/s) / 0.2 = 4.0). Its
    own axle's torques were not modulated, so what it carried then proves theta <=
    mu_s / 0.3 = 3.0, and the slide reads 1.27 times that bound aged by tau: the slide
    test raises. Counting only samples with no wheel slipping within
    common_mode_hold_s, as before this rule, the bound was mu_s / 0.2 = 4.5, carried
    rolling after the event, and the slide read healthy (drive jump-first-209 of tuning
    seed 20261228: a rear wheel that carried 0.71 while the front wheels cycled, whose
    theta then jumped from 1.0 to 3.4, slid at its bound of 3.33 and was missed)."""
    cfg = load_config(CONFIG)
    eng = engine_theta0(gains, 2.5)
    events: list = []
    bound = None
    for inp in rear_axle_event([(0.0, 0.1), (1.0, 0.3), (2.0, 0.2)], 3.5):
        events += eng.on_inputs(inp)
        if inp.t_s == 3.5:
            bound = (eng.roll_bound_theta[0], eng.roll_bound_t_s[0])
    assert bound is not None
    assert bound[0] == pytest.approx(cfg.tire.mu_s / 0.3, rel=0.03) and 1.0 < bound[1] < 2.0
    raised = [e for e in events if e.new == WheelState.JUMP_FAULT]
    assert [(e.wheel, e.raised_by) for e in raised] == [(0, "slide")]
    assert eng.lone_slips["confirmed"] == 1


def test_lone_slips_read_beyond_the_band_raise_a_shift_without_a_mate_reading(
        gains: Gains) -> None:
    """FL slips alone twice, 1 s apart, carrying 0.16: each slip reads mu_s / 0.16 =
    5.6, beyond the band and breakaway_dtheta_min (5.25), while FR rolls and has no
    reading. Slips alone along the wheel's torque carried their friction (as the slips
    rule 2 judges did), so the second reading raises SHIFT_FAULT by the breakaway band
    (breakaway_band_readings 2), at the reading, while theta_hat (from 2.0) is still
    inside the band. Before, a band reading counted only against a mate reading, and
    a driven rear wheel that read 5.8-6.1 in ten lone slips was left to rule 2, 4.6 s
    after its theta left the band (drive shift-4 of tuning seed 20261228). With FR
    slipping alike (no lone slip, the axle's road) nothing counts."""
    cfg = load_config(CONFIG)
    band_out = cfg.band.theta_bar + cfg.band.dtheta_max + cfg.rules.breakaway_dtheta_min
    events: list = []
    eng, _ = fl_slips(gains, [2.0, 3.0], [(0.0, 0.16)], theta0=2.0, events=events)
    raised = [e for e in events if e.new in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT)]
    assert [(e.wheel, e.new, e.raised_by) for e in raised] == [
        (0, WheelState.SHIFT_FAULT, "breakaway_band")]
    assert raised[0].t_s == pytest.approx(eng.breakaway_t_s[0], abs=1e-9)
    assert 3.0 < raised[0].t_s < 3.3
    assert eng.breakaway_theta[0] == pytest.approx(cfg.tire.mu_s / 0.16, rel=0.01)
    assert eng.breakaway_theta[0] > band_out
    assert eng.observers[0].theta_hat < cfg.band.theta_bar + cfg.band.dtheta_max
    assert eng.breakaway_theta[1] == math.inf and eng.band_alarms == [1, 0, 0, 0]
    events = []
    eng, _ = fl_slips(gains, [2.0, 3.0], [(0.0, 0.16)], theta0=2.0, events=events,
                      fr_slips=True)
    assert eng.band_alarms == [0, 0, 0, 0] and eng.lone_slips["confirmed"] == 0
