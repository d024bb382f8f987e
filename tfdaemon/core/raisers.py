"""What can raise an alarm, and how a person reads it (not on the hot path: the events
carry the name and two numbers, these words are only put together for display)."""

from __future__ import annotations

from typing import Final

#: What can raise an alarm (``FaultEvent.raised_by``, the replay's JSON ``raised_by``):
#: name -> (the label a person reads, the quantity compared, the comparison, its unit).
#: ``residual``: rule 1, ``|judged residual| > rules.residual_threshold_rad_s`` (the
#: judged residual is the wheel's less its axle mate's with ``differential_residual``);
#: ``band``: rule 2, ``|theta_hat - theta_bar| > dtheta_max``; ``breakaway_step``: a
#: grip reading less the wheel's reference against ``breakaway_dtheta_min`` plus the
#: drift allowed since the reference; ``breakaway_gain``: the step the other way (the
#: reference less the reading); ``breakaway_band``: a reading against ``theta_bar +
#: dtheta_max + breakaway_dtheta_min``; ``slide``: the slide test, the sliding
#: reading over the aged rolling bound against ``1 + rules.slide_error``;
#: ``restored``: a latched alarm read back from the state file.
RAISERS: Final[dict[str, tuple[str, str, str, str]]] = {
    "residual": ("rule 1 (residual)", "|residual|", ">", " rad/s"),
    "band": ("rule 2 (band)", "|theta_hat - theta_bar|", ">", ""),
    "breakaway_step": ("breakaway step", "theta read - reference", ">=", ""),
    "breakaway_gain": ("breakaway step (more grip)", "reference - theta read", ">=", ""),
    "breakaway_band": ("breakaway band", "theta read", ">=", ""),
    "slide": ("slide test", "sliding theta / rolling bound", ">", ""),
    "restored": ("restored from the state file (latched)", "", "", ""),
}


def describe_raise(raised_by: str, value: float, threshold: float) -> str:
    """What raised an alarm and what it compared, for a person:
    ``"rule 1 (residual): |residual| 7.30 > 5.00 rad/s"`` (see :data:`RAISERS`)."""
    known = RAISERS.get(raised_by)
    if known is None:
        return raised_by or "unknown"
    label, quantity, op, unit = known
    if not quantity or value != value or threshold != threshold:  # (NaN: not known)
        return label
    shown = abs(value) if quantity.startswith("|") else value
    return f"{label}: {quantity} {shown:.2f} {op} {threshold:.2f}{unit}"
