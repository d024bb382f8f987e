"""The paper's two faults and the fault-free drives, as assertions on alarm events.

The drives come from the plant simulator (separate code from the observer, its
own L-stable integrator) through the sensor model (10 ms frames with jitter,
drops, noise and 0.01 km/h quantisation), into the engine built from the
default configuration: the same path as the daemon minus the CAN framing
(tests/system/test_replay_paths.py covers the framing).
"""

from __future__ import annotations

import pytest

from tfdaemon.core.types import WHEELS, Rule


def alarms_of(engine, drive, watch=None) -> list[tuple[float, str, str]]:
    """(t, wheel, rule) for every alarm the rules raise, in order (``watch(inp)`` after
    each frame, if given)."""
    out = []
    for inp in drive.wheel_inputs():
        before = dict(engine.alarms)
        engine.on_inputs(inp)
        if watch is not None:
            watch(inp)
        for (w, rule), n in engine.alarms.items():
            if n > before.get((w, rule), 0):
                out.append((inp.t_s, WHEELS[w], rule.name.lower()))
    return out


def test_paper_jump_alarm_on_the_faulty_wheel_within_half_a_second(drive, engine_for) -> None:
    sc, d = drive("paper-jump")
    (fault,) = sc.expect.faults
    assert (fault.wheel, fault.type, fault.onset_s) == ("FL", "jump", 5.0)
    eng = engine_for()
    alarms = alarms_of(eng, d)
    assert alarms, "no alarm at all"
    assert all(t >= fault.onset_s for t, _w, _r in alarms), f"alarm before the fault: {alarms}"
    assert {w for _t, w, _r in alarms} == {"FL"}, f"alarm on a healthy wheel: {alarms}"
    t_first, _w, rule = alarms[0]
    assert rule in ("jump", "shift")
    assert t_first - fault.onset_s <= 0.5, f"first alarm {t_first - fault.onset_s:.2f} s late"


def test_paper_shift_rule2_within_one_second_of_leaving_the_band(drive, engine_for) -> None:
    sc, d = drive("paper-shift")
    (fault,) = sc.expect.faults
    assert fault.type == "shift" and fault.leaves_band_s is not None
    eng = engine_for()
    i = WHEELS.index(fault.wheel)
    peak = [0.0]  # the faulty wheel's largest theta_hat once theta has left the band

    def watch(inp) -> None:
        obs = eng.observers[i]
        if inp.t_s >= fault.leaves_band_s and obs is not None:
            peak[0] = max(peak[0], obs.theta_hat)

    alarms = alarms_of(eng, d, watch)
    assert all(t >= fault.onset_s for t, _w, _r in alarms), f"alarm before the drift: {alarms}"
    assert {w for _t, w, _r in alarms} <= {fault.wheel}, f"alarm on a healthy wheel: {alarms}"
    shifts = [t for t, w, r in alarms if w == fault.wheel and r == "shift"]
    assert shifts, f"rule 2 never fired: {alarms}"
    lag = shifts[0] - fault.leaves_band_s
    assert -1.0 <= lag <= 1.0, f"rule 2 {lag:+.2f} s from theta leaving the band"
    # theta_hat followed theta out of the band on the faulty wheel only (at its peak:
    # where the wheel runs at its limit the rolling-grip bound takes 30 % off a theta_hat
    # that is right, to give the model headroom, so the last sample proves nothing)
    assert peak[0] > sc.expect.band.high
    for k in range(4):
        if k != i:
            assert sc.expect.band.low <= eng.snapshot(k).theta_hat <= sc.expect.band.high


@pytest.mark.parametrize("name", ["brake-accel", "dry-wet-snow"])
def test_fault_free_drives_raise_nothing(drive, engine_for, name: str) -> None:
    sc, d = drive(name)
    assert sc.expect.fault_free
    eng = engine_for()
    assert alarms_of(eng, d) == []
    assert sum(eng.alarms.values()) == 0


def test_a_dead_speed_sensor_is_a_sensor_fault_and_no_tire_alarm(drive, engine_for) -> None:
    """sensor-fl-dead: FL's signal reads 0 from 10 s to 20 s of a fault-free drive that
    cruises, brakes and accelerates. FL is in SENSOR_FAULT from rules.sensor_fault_s
    after the break to as long after the signal is back (under the brake at 17-20 s
    too), no other wheel ever is, and no wheel raises a tire alarm."""
    sc, d = drive("sensor-fl-dead")
    assert sc.expect.fault_free
    eng = engine_for()
    events = []
    for inp in d.wheel_inputs():
        events += eng.on_inputs(inp)
    bad = [(WHEELS[ev.wheel], round(ev.t_s, 1), ev.new.name) for ev in events
           if "SENSOR_FAULT" in (ev.new.name, ev.old.name)]
    assert [(w, t) for w, t, _ in bad] == [("FL", 12.0), ("FL", 22.0)], bad
    assert bad[0][2] == "SENSOR_FAULT" and bad[1][2] != "SENSOR_FAULT"
    assert sum(eng.alarms.values()) == 0
    assert eng.sensor_faults == [1, 0, 0, 0]


def test_demo_scenario_alarms_fl_within_the_first_half_minute(drive, engine_for) -> None:
    _sc, d = drive("demo")
    eng = engine_for()
    alarms = alarms_of(eng, d)
    assert alarms and alarms[0][1] == "FL" and 20.0 <= alarms[0][0] <= 21.0, alarms
    assert {w for _t, w, _r in alarms} == {"FL"}


def test_latched_alarm_stays_to_the_end_and_theta_hat_learns_the_new_theta(
    drive, engine_for, cfg
) -> None:
    """Latched (the default) the jump stays raised to the end of the drive, while
    theta_hat learns the new theta (3, inside the normal band, so rule 2 rightly stays
    quiet). Unlatched, the same alarm is raised at the same sample."""
    import dataclasses

    _sc, d = drive("paper-jump")
    assert cfg.rules.latch
    eng = engine_for()
    first = alarms_of(eng, d)[0]
    assert eng.alarms[(0, Rule.JUMP)] == 1 and eng.states[0].name == "JUMP_FAULT"
    assert 2.5 < eng.snapshot(0).theta_hat < 3.5
    unlatched = dataclasses.replace(cfg, rules=dataclasses.replace(cfg.rules, latch=False))
    eng2 = engine_for(unlatched)
    assert alarms_of(eng2, d)[0] == first
