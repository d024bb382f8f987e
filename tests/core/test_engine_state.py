"""Learned state across a restart: what ``Engine.export_state`` writes, a new engine
restores, so its next slip is judged as the engine that wrote it would have judged it.

The drive is the one of ``test_a_step_of_grip_does_not_become_the_reference``: FL
slips at 2.0 s carrying 0.3 (reads mu_s / 0.3 = 3.0), the road drops between the
slips, and FL slips again at 4.0 s carrying 0.2 (reads 4.5, a step of 1.5 against
3.0 in a lone slip along the brake torque: the breakaway step raises JUMP_FAULT at
once). The daemon is restarted at 3.0 s, between the slips, on a new time base (a
reboot: the monotonic clock starts again), with the wall clock carrying on.
"""

from __future__ import annotations

import json
import math

import pytest
from test_engine_gating import CONFIG, braking, engine_theta0

from tfdaemon.app import Gains, resolve_gains
from tfdaemon.config import load_config
from tfdaemon.core.engine import Engine
from tfdaemon.core.types import WheelInputs

STARTS = [2.0, 4.0]
DEMAND = [(0.0, 0.3), (2.6, 0.2)]
RESTART_S = 3.0
T_END_S = 4.5
WALL_OFFSET_S = 1.8e9  # wall clock minus the first process's time base
NEW_BASE_S = -2000.0  # the second process's time base runs this far from the first's


@pytest.fixture(scope="module")
def gains() -> Gains:
    return resolve_gains(load_config(CONFIG))


def frames() -> list[WheelInputs]:
    return list(braking(DEMAND, [(t0, t0 + 0.3) for t0 in STARTS], T_END_S, v0_m_s=40.0))


def feed(eng: Engine, inputs: list[WheelInputs], shift_s: float = 0.0) -> list:
    events = []
    for inp in inputs:
        events += eng.on_inputs(WheelInputs(inp.t_s + shift_s, inp.omega_rad_s,
                                            inp.torque_nm))
    return events


def restarted(gains: Gains, restore_grip: bool) -> tuple[Engine, list[str], dict]:
    """Run to RESTART_S, write the state (through JSON), start a new engine on the new
    time base, restore, and drive on; returns it, the restore problems, the state."""
    drive = frames()
    before = [f for f in drive if f.t_s < RESTART_S]
    after = [f for f in drive if f.t_s >= RESTART_S]
    first = engine_theta0(gains, 2.8)
    feed(first, before)
    state = json.loads(json.dumps(first.export_state(wall_offset_s=WALL_OFFSET_S),
                                  allow_nan=False))
    second = engine_theta0(gains, 2.8)
    now_s = RESTART_S + NEW_BASE_S
    problems = (second.restore_state(state, wall_offset_s=WALL_OFFSET_S - NEW_BASE_S,
                                     now_s=now_s)
                if restore_grip else second.restore_state(state))
    feed(second, after, NEW_BASE_S)
    return second, problems, state


def test_the_grip_reference_survives_a_restart(gains: Gains) -> None:
    mu_s = load_config(CONFIG).tire.mu_s
    straight = engine_theta0(gains, 2.8)
    feed(straight, frames())
    assert straight.step_alarms[0] == 1  # the step raises at its first reading
    assert straight._grip_ref[0] == pytest.approx(mu_s / 0.3, rel=0.01)  # still 3.0

    eng, problems, state = restarted(gains, restore_grip=True)
    assert problems == []
    g = state["wheels"]["FL"]["grip"]
    assert g["ref_theta"] == pytest.approx(mu_s / 0.3, rel=0.01)
    assert g["ref_t_wall_s"] - WALL_OFFSET_S == pytest.approx(2.20, abs=0.011)
    assert state["wheels"]["RL"]["grip"]["ref_theta"] is None  # the rears never slipped
    # judged as without the restart: the same step alarm, the reference kept
    assert eng.step_alarms == straight.step_alarms
    assert eng._grip_ref[0] == pytest.approx(straight._grip_ref[0])
    assert eng._grip_ref_t[0] - NEW_BASE_S == pytest.approx(straight._grip_ref_t[0])
    assert eng.breakaway_theta[0] == pytest.approx(mu_s / 0.2, rel=0.01)

    # without it (the file of an older version), 4.5 becomes the reference: no alarm
    lost, problems, _ = restarted(gains, restore_grip=False)
    assert problems == []
    assert lost.step_alarms[0] == 0
    assert lost._grip_ref[0] == pytest.approx(mu_s / 0.2, rel=0.01)


def test_a_reading_from_the_future_is_dropped(gains: Gains) -> None:
    """The wall clock set back since the file was written (no RTC at boot): the
    readings would lie ahead of now, where no drift can be measured; dropped, said."""
    first = engine_theta0(gains, 2.8)
    feed(first, [f for f in frames() if f.t_s < RESTART_S])
    state = first.export_state(wall_offset_s=WALL_OFFSET_S)
    second = engine_theta0(gains, 2.8)
    problems = second.restore_state(state, wall_offset_s=WALL_OFFSET_S - 3600.0,
                                    now_s=RESTART_S)
    assert any("FL.grip.ref" in p and "future" in p for p in problems), problems
    assert second._grip_ref[0] == math.inf and second.breakaway_theta[0] == math.inf
    # set forward instead: restored, an hour old (its drift allowance is 360)
    third = engine_theta0(gains, 2.8)
    assert third.restore_state(state, wall_offset_s=WALL_OFFSET_S + 3600.0,
                               now_s=RESTART_S) == []
    assert RESTART_S - third._grip_ref_t[0] == pytest.approx(3600.0 + 0.80, abs=0.011)


@pytest.mark.parametrize(
    ("grip", "what"),
    [
        ("x", "FL.grip: not a mapping"),
        ({"ref_theta": "3.0", "ref_t_wall_s": 1.0}, "FL.grip.ref: not a grip reading"),
        ({"ref_theta": 3.0}, "FL.grip.ref: not a grip reading"),
        ({"ref_theta": -1.0, "ref_t_wall_s": 1.0}, "FL.grip.ref: not a grip reading"),
        ({"ref_theta": 99.0, "ref_t_wall_s": 1.0}, "FL.grip.ref: not a grip reading"),
        ({"last_theta": True, "last_t_wall_s": 1.0}, "FL.grip.last: not a grip reading"),
        ({"last_theta": 0.0, "last_t_wall_s": 1.0}, "FL.grip.last: not a grip reading"),
        ({"step_run": -1}, "FL.grip.step_run: not a count"),
        ({"band_run": 1.5}, "FL.grip.band_run: not a count"),
    ],
)
def test_a_bad_grip_entry_is_reported_and_ignored(gains: Gains, grip, what: str) -> None:
    eng = engine_theta0(gains, 2.8)
    state = eng.export_state(wall_offset_s=0.0)
    state["wheels"]["FL"]["grip"] = grip
    problems = eng.restore_state(state, wall_offset_s=0.0, now_s=10.0)
    assert any(what in p for p in problems), problems
    assert eng._grip_ref[0] == math.inf and eng._step_run[0] == 0 and eng._band_run[0] == 0


def test_a_last_reading_above_the_ceiling_is_restored_but_no_reference_is(gains: Gains) -> None:
    """A slip that carried next to no friction reads above breakaway_theta_max: it is
    the wheel's last reading (shown on the dashboard) but never its reference."""
    eng = engine_theta0(gains, 2.8)
    high = eng._reading_max + 1.0
    state = eng.export_state(wall_offset_s=0.0)
    state["wheels"]["FL"]["grip"].update(last_theta=high, last_t_wall_s=5.0,
                                         ref_theta=high, ref_t_wall_s=5.0)
    problems = eng.restore_state(state, wall_offset_s=0.0, now_s=10.0)
    assert problems == ["state.wheels.FL.grip.ref: not a grip reading; ignored"]
    assert eng.breakaway_theta[0] == high and eng.breakaway_t_s[0] == 5.0
    assert eng._grip_ref[0] == math.inf



def test_the_rolling_bound_survives_a_restart(gains: Gains) -> None:
    """The slide test alone (the breakaway step off): FL carried 0.3 rolling until
    2.6 s, so its slip at 4.0 s carrying 0.2 slides below what it carried (theta_s =
    g / 0.2 = 4.0 against 3.0 + 0.14 of drift) and raises. Restarted at 3.0 s, the
    state file keeps the bound and its wall-clock time: the same alarm. Without it
    the new process knows only the 0.2 it saw carried since (mu_s / 0.2 = 4.5), and
    that slip is no loss."""
    mu_s = load_config(CONFIG).tire.mu_s
    rules = {"breakaway_step_readings": 0}
    straight = engine_theta0(gains, 2.8, **rules)
    feed(straight, frames())
    assert straight.slide_alarms == [1, 0, 0, 0]
    # carried before the first slip: the rolling samples within common_mode_hold_s
    # after it (where the abrupt end of the synthetic slip at 2.3 s overshoots the
    # measured friction by a few per cent) do not count
    assert straight.roll_bound_theta[0] == pytest.approx(mu_s / 0.3, rel=0.01)
    assert straight.roll_bound_t_s[0] < 2.05

    drive = frames()
    for restore_grip in (True, False):
        first = engine_theta0(gains, 2.8, **rules)
        feed(first, [f for f in drive if f.t_s < RESTART_S])
        state = json.loads(json.dumps(first.export_state(wall_offset_s=WALL_OFFSET_S),
                                      allow_nan=False))
        g = state["wheels"]["FL"]["grip"]
        assert g["roll_theta"] == pytest.approx(first.roll_bound_theta[0])
        assert g["roll_t_wall_s"] - WALL_OFFSET_S == pytest.approx(first.roll_bound_t_s[0])
        assert first.roll_bound_t_s[0] <= 2.61
        second = engine_theta0(gains, 2.8, **rules)
        if restore_grip:
            assert second.restore_state(state, wall_offset_s=WALL_OFFSET_S - NEW_BASE_S,
                                        now_s=RESTART_S + NEW_BASE_S) == []
            assert second.roll_bound_t_s[0] - NEW_BASE_S == pytest.approx(
                first.roll_bound_t_s[0])
        else:
            assert second.restore_state(state) == []
        feed(second, [f for f in drive if f.t_s >= RESTART_S], NEW_BASE_S)
        assert second.slide_alarms == ([1, 0, 0, 0] if restore_grip else [0, 0, 0, 0])
