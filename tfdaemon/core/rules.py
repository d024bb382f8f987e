"""Fault rules 1 and 2 (Section 3, after Theorem 1) with debounce, latching and gating.

Rule 1 (jump faults):  alarm if ``|y - y_hat| > (2/r) dbar`` (or a calibrated threshold).
Rule 2 (shift faults): alarm if ``|theta_hat - theta_bar| > dtheta_max``.

What the paper leaves open, and what is done here:

* **Debounce.** A rule raises its alarm after N consecutive violating samples
  (``jump_trigger_samples``, ``shift_trigger_samples``) and clears it after M
  consecutive clean samples (``clear_samples``), so one noisy sample neither
  raises nor clears an alarm.
* **Latching.** With ``latch`` a raised alarm stays until :meth:`WheelRules.reset`.
* **Excitation gating.** theta is unobservable while the wheel does not slip
  (``phi -> 0`` as ``vr -> 0``): theta_hat then keeps its last value and says
  nothing about the road. Rule 2 judges theta_hat only while the wheel is excited
  (the engine measures it) or was within ``excitation_hold_s``;
  otherwise the wheel is UNOBSERVABLE, its shift counters are frozen, and a
  raised shift alarm is neither confirmed nor cleared.
* **Staleness.** No wheel-speed sample for ``stale_timeout_s`` makes the wheel
  STALE (not a fault); see :meth:`WheelRules.check_stale`.
* **Sensor faults.** The engine sets ``sensor_fault`` while the wheel's speed signal
  is implausible (SENSOR_FAULT, not a tire fault and never latched; see
  :mod:`tfdaemon.core.engine`, "Wheel-speed sensors").

The state shown for a wheel, by priority: JUMP_FAULT, SHIFT_FAULT, SENSOR_FAULT,
STALE, UNOBSERVABLE, OK (INIT before the first sample). A fault outranks the rest
because an alarm must stay visible while its wheel is silent or its sensor broken.
"""

from __future__ import annotations

from typing import Final

from .params import RuleParams, ThetaBand
from .types import Rule, WheelState

# Enum members as module constants: compiled (mypyc) code reads these as C statics
# instead of looking the member up on the class at every sample.
_INIT: Final = WheelState.INIT
_OK: Final = WheelState.OK
_UNOBSERVABLE: Final = WheelState.UNOBSERVABLE
_STALE: Final = WheelState.STALE
_JUMP_FAULT: Final = WheelState.JUMP_FAULT
_SHIFT_FAULT: Final = WheelState.SHIFT_FAULT
_SENSOR_FAULT: Final = WheelState.SENSOR_FAULT
_JUMP: Final = Rule.JUMP
_SHIFT: Final = Rule.SHIFT
_NONE: Final = Rule.NONE
_NO_RULES: Final[tuple[Rule, ...]] = ()


class RuleUpdate:
    """What one sample changed: the new state and which alarms were raised or cleared.

    Read-only (``Final``); a native struct when built with mypyc.
    """

    __slots__ = ("cleared", "raised", "state")

    def __init__(
        self, state: WheelState, raised: tuple[Rule, ...], cleared: tuple[Rule, ...]
    ) -> None:
        self.state: Final = state
        self.raised: Final = raised
        self.cleared: Final = cleared

    def __repr__(self) -> str:
        return f"RuleUpdate(state={self.state!r}, raised={self.raised!r}, cleared={self.cleared!r})"


class WheelRules:
    """The rule state machine of one wheel. Pure: time comes in as an argument."""

    __slots__ = (
        "_band",
        "_clear_n",
        "_dtheta_max",
        "_hold_s",
        "_jump_n",
        "_latch",
        "_p",
        "_shift_n",
        "_theta_bar",
        "_thr",
        "jump_active",
        "jump_clean",
        "jump_count",
        "last_excited_s",
        "last_sample_s",
        "sensor_fault",
        "shift_active",
        "shift_clean",
        "shift_count",
        "stale",
        "started",
    )

    def __init__(self, params: RuleParams, band: ThetaBand) -> None:
        self._p = params
        self._band = band
        # what every sample reads, as plain attributes (params and band are frozen)
        self._thr = float(params.residual_threshold_rad_s)
        self._jump_n = int(params.jump_trigger_samples)
        self._shift_n = int(params.shift_trigger_samples)
        self._clear_n = int(params.clear_samples)
        self._latch = bool(params.latch)
        self._hold_s = float(params.excitation_hold_s)
        self._theta_bar = float(band.theta_bar)
        self._dtheta_max = float(band.dtheta_max)
        self.jump_active = False
        self.shift_active = False
        self.jump_count = 0
        self.jump_clean = 0
        self.shift_count = 0
        self.shift_clean = 0
        self.last_excited_s: float | None = None
        self.last_sample_s: float | None = None
        self.stale = False
        self.started = False
        self.sensor_fault = False  # set and cleared by the engine (not latched)

    @property
    def params(self) -> RuleParams:
        return self._p

    def end_excitation(self) -> None:
        """End rule 2's ``excitation_hold_s`` now: a vehicle event began, and the
        theta_hat it adapts against the quarter-car model's errors is not judged."""
        self.last_excited_s = None

    def observable(self, t_s: float) -> bool:
        """Whether rule 2 may judge theta_hat at ``t_s``."""
        return self.last_excited_s is not None and (
            t_s - self.last_excited_s <= self._hold_s
        )

    def state(self, t_s: float) -> WheelState:
        if self.jump_active:
            return _JUMP_FAULT
        if self.shift_active:
            return _SHIFT_FAULT
        if not self.started:
            return _INIT
        if self.sensor_fault:
            return _SENSOR_FAULT
        if self.stale:
            return _STALE
        if not self.observable(t_s):
            return _UNOBSERVABLE
        return _OK

    def update(
        self,
        t_s: float,
        residual_rad_s: float,
        theta_hat: float,
        excited: bool,
        *,
        judge_residual: bool = True,
    ) -> RuleUpdate:
        """Apply rules 1 and 2 to one wheel-speed sample.

        Args:
            t_s: sample time [s].
            residual_rad_s: y - y_hat after the observer step [rad/s].
            theta_hat: the observer's estimate.
            excited: whether the wheel slips measurably now (see the engine).
            judge_residual: False on a sample right after a resynchronisation,
                where the residual carries no information.
        """
        raised = _NO_RULES  # tuples built only when a rule changes (rare)
        cleared = _NO_RULES
        self.started = True
        self.stale = False
        self.last_sample_s = t_s
        if excited:
            self.last_excited_s = t_s

        # Rule 1: |y - y_hat| > threshold.
        if judge_residual:
            change = self.judge_residual(residual_rad_s)
            if change > 0:
                raised = (_JUMP,)
            elif change < 0:
                cleared = (_JUMP,)

        # Rule 2: |theta_hat - theta_bar| > dtheta_max, judged only with excitation.
        if self.observable(t_s):
            if abs(theta_hat - self._theta_bar) > self._dtheta_max:
                self.shift_count += 1
                self.shift_clean = 0
                if not self.shift_active and self.shift_count >= self._shift_n:
                    self.shift_active = True
                    raised = (*raised, _SHIFT)
            else:
                self.shift_count = 0
                self.shift_clean += 1
                if self.shift_active and not self._latch and self.shift_clean >= self._clear_n:
                    self.shift_active = False
                    cleared = (*cleared, _SHIFT)
        return RuleUpdate(
            self.state(t_s),
            raised,
            cleared,
        )

    def judge_residual(self, residual_rad_s: float) -> int:
        """Rule 1 on one judged residual: +1 if it raised the alarm, -1 if it cleared
        it, else 0. (``update`` calls it; the engine also calls it for the samples of a
        lone slip it judged only once the slip proved to be lone.)"""
        if abs(residual_rad_s) > self._thr:
            self.jump_count += 1
            self.jump_clean = 0
            if not self.jump_active and self.jump_count >= self._jump_n:
                self.jump_active = True
                return 1
        else:
            self.jump_count = 0
            self.jump_clean += 1
            if self.jump_active and not self._latch and self.jump_clean >= self._clear_n:
                self.jump_active = False
                return -1
        return 0

    def raise_jump(self) -> bool:
        """Raise the jump alarm from outside rule 1 (the engine's breakaway step);
        True if it was not raised already. It clears as rule 1's does."""
        if self.jump_active:
            return False
        self.jump_active = True
        self.jump_clean = 0
        return True

    def raise_shift(self) -> bool:
        """Raise the shift alarm from outside rule 2 (the engine's breakaway band);
        True if it was not raised already. It clears as rule 2's does."""
        if self.shift_active:
            return False
        self.shift_active = True
        self.shift_clean = 0
        return True

    def check_stale(self, now_s: float) -> WheelState:
        """Mark the wheel STALE when its last sample is older than ``stale_timeout_s``.

        Only staleness depends on ``now_s``; every other state is the one at the last
        sample, so the clock that ticks (log time in replay, the monotonic clock live)
        cannot change what the samples say.
        """
        if self.started and self.last_sample_s is not None:
            self.stale = now_s - self.last_sample_s > self._p.stale_timeout_s
            return self.state(self.last_sample_s)
        return self.state(now_s)

    def reset(self) -> None:
        """Clear every alarm (latched ones included) and the debounce counters."""
        self.jump_active = self.shift_active = False
        self.jump_count = self.jump_clean = self.shift_count = self.shift_clean = 0

    def active_rule(self) -> Rule:
        if self.jump_active:
            return _JUMP
        if self.shift_active:
            return _SHIFT
        return _NONE
