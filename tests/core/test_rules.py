"""Fault rules 1 and 2: debounce, latching, excitation gating, staleness."""

from tfdaemon.core.params import PAPER_BAND, RuleParams
from tfdaemon.core.rules import WheelRules
from tfdaemon.core.types import Rule, WheelState

P = RuleParams(
    residual_threshold_rad_s=0.5,
    jump_trigger_samples=3,
    shift_trigger_samples=4,
    clear_samples=5,
    excitation_min_slip_m_s=0.05,
    excitation_hold_s=0.1,
    stale_timeout_s=0.05,
    latch=False,
)


def feed(r: WheelRules, n: int, t0: float, res: float, th: float, slip: float, dt: float = 0.01):
    ups = []
    for k in range(n):
        ups.append(r.update(t0 + k * dt, res, th, abs(slip) >= 0.05))
    return ups


def test_jump_needs_n_consecutive_violations() -> None:
    r = WheelRules(P, PAPER_BAND)
    ups = feed(r, 2, 0.0, 0.6, 2.5, 0.1)
    assert all(u.state == WheelState.OK for u in ups)
    r.update(0.02, 0.1, 2.5, True)  # one clean sample resets the count
    ups = feed(r, 3, 0.03, -0.6, 2.5, 0.1)
    assert [u.state for u in ups] == [WheelState.OK, WheelState.OK, WheelState.JUMP_FAULT]
    assert ups[-1].raised == (Rule.JUMP,)


def test_jump_clears_after_m_clean_samples_unless_latched() -> None:
    for latch in (False, True):
        p = RuleParams(**{**P.__dict__, "latch": latch})
        r = WheelRules(p, PAPER_BAND)
        feed(r, 3, 0.0, 1.0, 2.5, 0.1)
        ups = feed(r, 5, 0.03, 0.0, 2.5, 0.1)
        if latch:
            assert ups[-1].state == WheelState.JUMP_FAULT and not any(u.cleared for u in ups)
            r.reset()
            assert r.update(0.1, 0.0, 2.5, True).state == WheelState.OK
        else:
            assert [u.state for u in ups][-2:] == [WheelState.JUMP_FAULT, WheelState.OK]
            assert ups[-1].cleared == (Rule.JUMP,)


def test_shift_judged_only_with_excitation() -> None:
    r = WheelRules(P, PAPER_BAND)
    # theta_hat far out of the band [0.5, 4.5], but the wheel never slips: no judgement.
    ups = feed(r, 50, 0.0, 0.0, 5.0, 0.0)
    assert all(u.state == WheelState.UNOBSERVABLE for u in ups)
    # Now excited: 4 samples raise SHIFT_FAULT.
    ups = feed(r, 4, 1.0, 0.0, 5.0, 0.2)
    assert ups[-1].state == WheelState.SHIFT_FAULT and ups[-1].raised == (Rule.SHIFT,)
    # Excitation ends: the alarm stays (no evidence either way), and does not clear.
    ups = feed(r, 20, 2.0, 0.0, 2.5, 0.0)
    assert all(u.state == WheelState.SHIFT_FAULT for u in ups)
    # Excited again and in band: clears after 5 clean samples.
    ups = feed(r, 5, 3.0, 0.0, 2.5, 0.2)
    assert ups[-1].state == WheelState.OK and ups[-1].cleared == (Rule.SHIFT,)


def test_excitation_hold_then_unobservable() -> None:
    r = WheelRules(P, PAPER_BAND)
    assert r.update(0.0, 0.0, 2.5, True).state == WheelState.OK
    assert r.update(0.05, 0.0, 2.5, False).state == WheelState.OK  # within hold (0.1 s)
    assert r.update(0.2, 0.0, 2.5, False).state == WheelState.UNOBSERVABLE


def test_stale_is_not_a_fault_and_recovers() -> None:
    r = WheelRules(P, PAPER_BAND)
    assert r.check_stale(0.0) == WheelState.INIT
    r.update(0.0, 0.0, 2.5, True)
    assert r.check_stale(0.04) == WheelState.OK
    assert r.check_stale(0.06) == WheelState.STALE
    assert r.update(0.07, 0.0, 2.5, True).state == WheelState.OK
    # A raised fault outranks STALE so the alarm stays visible.
    feed(r, 3, 0.08, 1.0, 2.5, 0.2)
    assert r.check_stale(1.0) == WheelState.JUMP_FAULT


def test_alarms_raised_from_outside_the_rules_clear_as_theirs_do() -> None:
    """raise_jump (the engine's breakaway step) and raise_shift (its breakaway band) set
    the alarm once (a second call says it was raised already); unlatched, rule 1's or
    rule 2's clean samples clear it."""
    r = WheelRules(P, PAPER_BAND)
    feed(r, 3, 0.0, 0.0, 2.5, 0.1)
    assert r.raise_shift() and not r.raise_shift()
    assert r.update(0.03, 0.0, 2.5, True).state == WheelState.SHIFT_FAULT
    assert r.raise_jump() and not r.raise_jump()
    assert r.update(0.04, 0.0, 2.5, True).state == WheelState.JUMP_FAULT  # jump shown first
    ups = feed(r, 5, 0.05, 0.0, 2.5, 0.1)
    assert ups[-1].state == WheelState.OK
    assert sorted(rule for u in ups for rule in u.cleared) == [Rule.JUMP, Rule.SHIFT]
