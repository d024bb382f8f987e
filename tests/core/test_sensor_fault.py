"""Wheel-speed plausibility: SENSOR_FAULT (engine module doc, "Wheel-speed sensors").

Synthetic 100 Hz frames of all four wheels go straight into the engine built from the
default configuration. What is asserted is what a fleet operator relies on: a wheel
whose sensor reads 0, or freezes, while the car moves enters SENSOR_FAULT after
``rules.sensor_fault_s`` and leaves it as long after its signal is good again; it
raises no tire alarm, learns nothing, and is left out of the others' reference; a wheel
that locks under its brake or spins under its drive is a slip, never a sensor fault.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tfdaemon.app import Gains, build_engine, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.core.engine import SENSOR_RATIO_MAX, Engine
from tfdaemon.core.types import WheelInputs, WheelState

CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
R_M = 0.3  # config/tfdaemon.yaml vehicle.wheel_radius_m
DT_S = 0.01
FL, FR, RL, RR = range(4)

Speeds = Callable[[float], tuple[float, float, float, float]]  # t -> omega per wheel
Torques = Callable[[float], tuple[float, float, float, float]]


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


def engine(gains: Gains, **rules: float) -> Engine:
    cfg = load_config(CONFIG, overrides={f"rules.{k}": v for k, v in rules.items()})
    assert cfg.vehicle.wheel_radius_m == R_M
    assert cfg.rules.sensor_fault_s == 2.0  # the default the timings below assume
    return build_engine(cfg, gains=gains)[0]


def frames(speeds: Speeds, t_end_s: float, torques: Torques | None = None
           ) -> Iterator[WheelInputs]:
    for k in range(round(t_end_s / DT_S)):
        t = round(k * DT_S, 6)
        tq = torques(t) if torques else (0.0, 0.0, 0.0, 0.0)
        yield WheelInputs(t, speeds(t), tq)


def run(eng: Engine, speeds: Speeds, t_end_s: float, torques: Torques | None = None):
    """Feed the drive; the events, and per frame (t, FL's state)."""
    events = []
    states = []
    for inp in frames(speeds, t_end_s, torques):
        events += eng.on_inputs(inp)
        states.append((inp.t_s, eng.states[FL]))
    return events, states


def cruise(v_m_s: float = 20.0) -> Speeds:
    w = v_m_s / R_M
    return lambda t: (w, w, w, w)


def with_fl(base: Speeds, fl: Callable[[float, float], float]) -> Speeds:
    """``base`` with FL's speed replaced by ``fl(t, base FL)``."""
    def f(t: float) -> tuple[float, float, float, float]:
        s = base(t)
        return (fl(t, s[0]), s[1], s[2], s[3])
    return f


def entered(events, state: WheelState) -> list[tuple[int, float]]:
    return [(ev.wheel, round(ev.t_s, 2)) for ev in events if ev.new == state]


def test_a_dead_sensor_enters_sensor_fault_after_sensor_fault_s_and_leaves_after_as_long(
        gains: Gains) -> None:
    eng = engine(gains)
    # FL reads 0 from 3 s to 10 s while the car cruises at 20 m/s
    speeds = with_fl(cruise(), lambda t, w: 0.0 if 3.0 <= t < 10.0 else w)
    events, _ = run(eng, speeds, 14.0)
    assert entered(events, WheelState.SENSOR_FAULT) == [(FL, 5.0)]
    left = [ev for ev in events if ev.wheel == FL and ev.old == WheelState.SENSOR_FAULT]
    assert len(left) == 1 and left[0].t_s == pytest.approx(12.0, abs=0.011)
    # no tire alarm on any wheel, and nothing learnt while the signal was broken
    assert not [ev for ev in events
                if ev.new in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT)]
    assert sum(eng.alarms.values()) == 0
    assert eng.sensor_faults == [1, 0, 0, 0]
    assert eng.sensor_fault_time_s[FL] == pytest.approx(7.0, abs=0.05)
    assert eng.observers[FL] is not None
    assert eng.observers[FL].theta_hat == pytest.approx(eng.theta0)
    assert eng.learned_s[FL] == 0.0 and eng.judged_s[FL] == 0.0
    assert eng.snapshot(FL).sensor_faults == 1
    assert eng.export_state()["wheels"]["FL"]["theta_hat"] == pytest.approx(eng.theta0)


def test_the_state_file_keeps_no_sensor_fault(gains: Gains) -> None:
    """SENSOR_FAULT is not latched: a restarted daemon judges the signal anew."""
    eng = engine(gains)
    run(eng, with_fl(cruise(), lambda t, w: 0.0 if t >= 1.0 else w), 4.0)
    assert eng.states[FL] == WheelState.SENSOR_FAULT
    fresh = engine(gains)
    fresh.restore_state(eng.export_state())
    assert fresh.states[FL] == WheelState.INIT
    assert not fresh.sensor_bad[FL]


def test_a_short_dropout_is_not_a_sensor_fault(gains: Gains) -> None:
    eng = engine(gains)
    events, _ = run(eng, with_fl(cruise(), lambda t, w: 0.0 if 3.0 <= t < 4.9 else w), 8.0)
    assert entered(events, WheelState.SENSOR_FAULT) == []
    assert eng.sensor_faults == [0, 0, 0, 0]


def test_a_frozen_signal_is_a_sensor_fault_once_the_car_changed_speed(gains: Gains) -> None:
    """FL repeats its 2 s value while the car slows from 20 m/s at 1 m/s^2: it reads the
    same while the others moved 0.5 m/s (excitation_min_slip_m_s) at 2.5 s, and is in
    SENSOR_FAULT sensor_fault_s later -- long before it is 50 % off."""
    def slowing(t: float) -> tuple[float, float, float, float]:
        w = max(20.0 - max(t - 2.0, 0.0), 5.0) / R_M
        return (w, w, w, w)
    frozen_at = slowing(2.0)[0]
    eng = engine(gains)
    events, _ = run(eng, with_fl(slowing, lambda t, w: frozen_at if t >= 2.0 else w), 8.0)
    (wheel, t), = entered(events, WheelState.SENSOR_FAULT)
    assert wheel == FL and t == pytest.approx(4.5, abs=0.011)
    assert sum(eng.alarms.values()) == 0


def test_a_frozen_signal_at_a_steady_speed_says_nothing(gains: Gains) -> None:
    """At a steady speed a repeated value is what a good sensor reads too."""
    eng = engine(gains)
    events, _ = run(eng, cruise(), 6.0)
    assert entered(events, WheelState.SENSOR_FAULT) == []


def test_a_locked_wheel_under_its_brake_is_a_slip_not_a_sensor_fault(gains: Gains) -> None:
    """FL reads 0 for 3 s with 600 N m of brake torque on it (a lock the torque explains):
    no SENSOR_FAULT. The same reading with a brake drag of 5 N m is one."""
    def lock(t: float, w: float) -> float:
        return 0.0 if 2.0 <= t < 5.0 else w

    def braked(nm: float) -> Torques:
        return lambda t: (nm if 2.0 <= t < 5.0 else 0.0, 0.0, 0.0, 0.0)

    events, _ = run(engine(gains), with_fl(cruise(), lock), 6.0, braked(600.0))
    assert entered(events, WheelState.SENSOR_FAULT) == []
    events, _ = run(engine(gains), with_fl(cruise(), lock), 6.0, braked(5.0))
    assert entered(events, WheelState.SENSOR_FAULT) == [(FL, 4.0)]


def test_a_dead_sensor_stays_in_sensor_fault_while_the_car_brakes(gains: Gains) -> None:
    """A dead FL reads 0 while the car brakes, as a locked wheel would: such samples say
    nothing of the sensor, so FL neither leaves SENSOR_FAULT nor is judged (the
    shipped scenario sensor-fl-dead left the state under the brake and raised JUMP_FAULT
    and SHIFT_FAULT on the 0 readings before this was so)."""
    def slowing(t: float) -> tuple[float, float, float, float]:
        w = (25.0 - 3.0 * max(t - 4.0, 0.0)) / R_M
        return (0.0, w, w, w)
    eng = engine(gains)
    events, _ = run(eng, slowing, 7.0, lambda t: (400.0,) * 4 if t >= 4.0 else (0.0,) * 4)
    assert entered(events, WheelState.SENSOR_FAULT) == [(FL, 2.0)]
    assert eng.states[FL] == WheelState.SENSOR_FAULT
    assert sum(eng.alarms.values()) == 0


def test_a_brake_torque_from_before_a_gap_explains_no_lock_after_it(gains: Gains) -> None:
    """A drive ends braking at 450 N m per wheel; the bus is silent for 5 minutes; the
    next stream's first frame carries the speeds only (its torque frames come after,
    0 N m) and FL reads 0 while the car cruises at 20 m/s. The old brake torque is no
    lock now (``TORQUE_STALE_PERIODS``): FL is a dead sensor, in SENSOR_FAULT after
    ``sensor_fault_s``, never a slip that is read or judged. (Found on the vcan tier:
    the last torque of the replayed drive, held over the gap, made the dead-sensor
    test's FL read as a lone slip, and offline it raised JUMP_FAULT.)"""
    eng = engine(gains)
    w = 20.0 / R_M
    braking = [WheelInputs(round(k * DT_S, 6), (w, w, w, w), (450.0,) * 4) for k in range(200)]
    for inp in braking:
        eng.on_inputs(inp)
    t0 = 300.0
    events = []
    for k in range(600):
        t = round(t0 + k * DT_S, 6)
        events += eng.on_inputs(WheelInputs(t, (0.0, w, w, w), (None,) * 4))
        events += eng.on_inputs(WheelInputs(t + 0.002, (None,) * 4, (0.0,) * 4))
    assert entered(events, WheelState.SENSOR_FAULT) == [(FL, t0 + 2.0)]
    assert sum(eng.alarms.values()) == 0
    assert eng.breakaway_theta[FL] == float("inf")  # no reading: no slip
    assert eng.lone_slips["confirmed"] == 0, eng.lone_slips


def test_an_abs_release_is_a_slip_not_an_implausible_sample(gains: Gains) -> None:
    """FL dips to 30 % of the car's speed under 800 N m of brake torque, then the ABS
    releases the brake (0 N m) and the road turns FL back to the car's speed over 0.4 s:
    every sample is explained by the brake torque of the last common_mode_hold_s, none
    is held, so the rules judge the whole slip."""
    w = 20.0 / R_M

    def fl(t: float, _w: float) -> float:
        if 2.0 <= t < 2.2:
            return 0.3 * w
        if 2.2 <= t < 2.6:
            return w * (0.3 + 0.7 * (t - 2.2) / 0.4)
        return w

    eng = engine(gains)
    events, _ = run(eng, with_fl(cruise(), fl), 4.0,
                    lambda t: (800.0 if 2.0 <= t < 2.2 else 0.0, 0.0, 0.0, 0.0))
    assert entered(events, WheelState.SENSOR_FAULT) == []
    assert eng.sensor_held_samples == [0, 0, 0, 0]
    assert eng.excited_s[FL] > 0.3  # the slip was seen
    # the same dip with the brake released at once and FL staying low is held
    eng = engine(gains)
    run(eng, with_fl(cruise(), lambda t, w_: 0.3 * w if 2.0 <= t < 3.0 else w_), 4.0)
    assert eng.sensor_held_samples[FL] > 90


def test_a_spinning_driven_wheel_is_a_slip_not_a_sensor_fault(gains: Gains) -> None:
    eng = engine(gains)
    spin = with_fl(cruise(5.0), lambda t, w: 2.5 * w if 1.0 <= t < 5.0 else w)
    events, _ = run(eng, spin, 6.0, lambda t: (-400.0, 0.0, 0.0, 0.0))
    assert entered(events, WheelState.SENSOR_FAULT) == []


def test_an_undriven_wheel_beside_two_spinning_ones_is_plausible(gains: Gains) -> None:
    """Pulling away on ice: both driven front wheels spin at 2.5 times the car's speed
    for 3 s. The median of the others is a front wheel's speed for each rear wheel, but
    in a vehicle event the reference is the slowest wheel while the car drives: the rear
    wheels, rolling at the car's speed, are plausible (none held); the fronts are slips."""
    base = cruise(4.0)

    def f(t: float) -> tuple[float, float, float, float]:
        s = base(t)
        k = 2.5 if 1.0 <= t < 4.0 else 1.0
        return (k * s[0], k * s[1], s[2], s[3])
    eng = engine(gains)
    events, _ = run(eng, f, 5.0, lambda t: (-300.0, -300.0, 0.0, 0.0))
    assert entered(events, WheelState.SENSOR_FAULT) == []
    assert eng.sensor_held_samples == [0, 0, 0, 0]


def test_the_ratio_limit_is_beyond_a_full_lock_turn(gains: Gains) -> None:
    """The inner rear wheel of a full-lock turn (0.68 of the others' median, module
    doc) is plausible; a wheel at 0.45 of it, with no torque, is not."""
    assert 1.0 - 0.68 < SENSOR_RATIO_MAX
    for factor, expect in ((0.68, []), (0.45, [(FL, 3.0)])):
        eng = engine(gains)
        events, _ = run(eng, with_fl(cruise(8.0), lambda t, w, f=factor: f * w
                                     if t >= 1.0 else w), 4.0)
        assert entered(events, WheelState.SENSOR_FAULT) == expect, factor


def test_two_dead_front_wheels_are_both_found_and_nothing_is_learnt(gains: Gains) -> None:
    """The issue's dyno log: both front wheels read 0 while the rear wheels turn (no
    torque signal). Both fronts enter SENSOR_FAULT; with two wheels left there is no
    reference speed, so no wheel adapts or is judged. With the test off, every wheel
    adapts for 22 s against the median of two zeros and two turning wheels."""
    def dyno(t: float) -> tuple[float, float, float, float]:
        w = min(5.0 + 2.0 * t, 40.0)
        return (0.0, 0.0, w, w)
    eng = engine(gains)
    events, _ = run(eng, dyno, 30.0)
    assert sorted(entered(events, WheelState.SENSOR_FAULT)) == [(FL, 4.5), (FR, 4.5)]  # 3 m/s + 2 s
    assert sum(eng.alarms.values()) == 0
    assert eng.learned_s == [0.0, 0.0, 0.0, 0.0]
    off = build_engine(load_config(CONFIG, overrides={"rules.sensor_fault_s": 0.0}),
                       gains=gains)[0]
    run(off, dyno, 30.0)
    assert min(off.learned_s) > 20.0


def test_a_sensor_fault_wheel_is_left_out_of_the_reference(gains: Gains) -> None:
    """With FL dead, an RR that slips alone by 1 m/s is measured against FR and RL
    (3 live wheels), not the median of four with a 0 in it."""
    eng = engine(gains)
    base = with_fl(cruise(), lambda t, w: 0.0)
    def f(t: float) -> tuple[float, float, float, float]:
        s = base(t)
        return (s[0], s[1], s[2], s[3] - (1.0 / R_M if t >= 4.0 else 0.0))
    run(eng, f, 4.5)
    assert eng.states[FL] == WheelState.SENSOR_FAULT
    assert eng.slip_measured_m_s[RR] == pytest.approx(1.0, abs=1e-6)


def test_the_axle_mate_of_a_blind_wheel_is_not_judged(gains: Gains) -> None:
    """With FL in SENSOR_FAULT, FR slipping alone (as it would beside a spinning FL when
    the front axle pulls away) is not judged; RR slipping alone still is."""
    def f(t: float) -> tuple[float, float, float, float]:
        w = 20.0 / R_M
        slip = 1.0 / R_M
        return (0.0, w - (slip if 4.0 <= t < 4.5 else 0.0), w,
                w - (slip if 6.0 <= t < 6.5 else 0.0))  # (after common_mode_hold_s)
    eng = engine(gains, arm_learning_s=0.0)
    sink: list[tuple[int, float, float]] = []
    eng.judged_sink = sink
    run(eng, f, 7.0)
    assert eng.states[FL] == WheelState.SENSOR_FAULT
    judged = {w for w, _t, _v in sink}
    assert judged == {RR}, judged
    assert eng.learned_s[FR] > 0.3  # it adapted, as in a vehicle event


def test_sensor_fault_s_zero_turns_the_test_off(gains: Gains) -> None:
    cfg = load_config(CONFIG, overrides={"rules.sensor_fault_s": 0.0})
    eng = build_engine(cfg, gains=gains)[0]
    events, _ = run(eng, with_fl(cruise(), lambda t, w: 0.0 if t >= 1.0 else w), 5.0)
    assert entered(events, WheelState.SENSOR_FAULT) == []
