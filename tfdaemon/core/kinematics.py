r"""Wheel kinematics in a curve: each wheel's ground speed against the vehicle's.

Pure functions, no state, no I/O; the engine calls them once per frame.

A car in a curve at the low lateral accelerations of everyday driving (Ackermann
steering, tire slip angles neglected) turns about a point on the line of its rear axle.
With ``kappa`` the curvature of the rear axle centre's path [1/m] (> 0 turning left),
``b`` the track and ``L`` the wheelbase, write the **side ratio** ``u = kappa b / 2``
(the inner rear wheel runs ``u`` slower than the axle centre) and ``lam = L / b``
(``kappa L = 2 lam u``). A wheel rolling free has the ground speed ``k_i v``, ``v`` the
axle centre's speed, with the **speed factors**

    k_RL = 1 - u,                          k_RR = 1 + u,
    k_FL = sqrt((1 - u)^2 + (2 lam u)^2),  k_FR = sqrt((1 + u)^2 + (2 lam u)^2).

At a junction turn (rear axle centre on a 9 m radius, b = 1.55 m, L = 2.7 m: u = 0.086)
the inner rear wheel turns 0.914 times the axle centre's speed and the outer front one
1.128 times: 1.1 m/s between them at 5 m/s, twice the default excitation threshold, so
against the median of the four wheels the outer front wheel "slips" by 0.55 m/s where
it only rolls on a longer path. The engine therefore compares each wheel with ``k_i``
times the vehicle's speed, the median of the normalised speeds ``omega_j / k_j``.

The side ratio is measured from the wheel speeds themselves (no yaw-rate or steering
signal needed), from either axle while both of its wheels roll:

* rear axle: ``u = (RR - RL) / (RR + RL)`` (exact);
* front axle: ``rho = (FR^2 - FL^2) / (FR^2 + FL^2) = 2 u / (1 + a u^2)`` with
  ``a = 1 + 4 lam^2``, so ``u = rho / (1 + sqrt(1 - a rho^2))`` (the root near 0,
  written without the cancellation of ``(1 - sqrt(1 - a rho^2)) / (a rho)``); no
  curve gives ``a rho^2 > 1``.

A wheel that slips moves its own axle's reading of ``u`` (by ``s / 2v`` for a slip
``s`` of one wheel, within one frame when the slip starts) but not the other axle's,
while a curve moves both readings alike and only as fast as the driver steers. So the
engine takes the two readings' mean where they agree, one axle's reading only while
the other axle's wheels slip, and holds the curve otherwise; and it takes no reading
further from its last than ``KAPPA_RATE_MAX`` allows in the time since
(:func:`side_ratio_rate_max`): one wheel's slip cannot bend the others' references.
(Tried and dropped: keeping, of two readings, the one nearer the last estimate, which
followed a slip growing no faster than steering into a wrong curve; and the curve
under which the four normalised speeds agree best by their sum of absolute
deviations, under which one wheel off by ``s`` and two off by ``s / 2`` weigh the
same.)

A curve is also bounded by physics: no road car corners beyond ``LATERAL_G_MAX`` (so
``|kappa| <= LATERAL_G_MAX g / v^2``), nor tighter than ``RADIUS_MIN_M`` at the rear
axle centre; a reading beyond either (a broken sensor reading 0 gives ``|u| = 1``) is
no curve.

Rolling radius
--------------
Tires differ in their effective rolling radius: a new tire beside a worn one, another
make, a space-saver, a tire losing pressure. A tire on ``r_i`` turns at ``v / r_i``:
1 % smaller reads 1 % fast, 0.36 m/s at 130 km/h, most of the default excitation
threshold before any slip. So each wheel's speed is measured in units of its own
rolling radius: ``omega_i exp(c_i)``, with ``c_i`` its log radius against the four's
geometric mean (only relative radii can be seen from the wheel speeds; the
``c_i`` sum to 0). :func:`radius_update` learns ``c`` while the car cruises
(the engine's gate: all four wheels live, at ``RADIUS_LEARN_MIN_SPEED_M_S`` or more,
no wheel slipped within ``common_mode_hold_s``, no wheel braked or driven beyond
``RADIUS_TORQUE_MU`` of its friction's worth), an exponential mean over
``RADIUS_LEARN_TAU_S`` of cruising of ``d_i = mean_j ln omega_j - ln omega_i``:

    c_i <- c_i + (dt / tau) clip(d_i - c_i, +-RADIUS_STEP_MAX),

re-centred so that the ``c_i`` sum to 0, within ``+-RADIUS_LOG_MAX``. Until it has
converged, a wheel's speed may still be off by what is not learnt yet,
:func:`radius_uncertainty`: ``RADIUS_PRIOR`` (1.5 %) at first, less the clip's
``RADIUS_STEP_MAX`` per ``RADIUS_LEARN_TAU_S`` of cruising, then decaying with the
mean's own time constant (0.3 % after 4 min, 0.016 % after 7). The engine adds it to
the excitation threshold, so that a tire's unknown radius is never read as slip. A frame whose
deviations ``d_i - c_i`` reach ``RADIUS_SPREAD_MAX`` teaches nothing (a slip or a
tight curve). The curve is not taken out of ``d``: a tire smaller on one side reads
as a curve the other way, and the two can only be told apart over time, because the
road bends both ways while the tire stays. A bend is a zero-mean disturbance that the
clip and the long mean keep small (a bend of 150 m at 25 m/s held for 10 s moves ``c``
by at most 0.05 %); the radii then take out the side bias the curve read would carry.
"""

from __future__ import annotations

import math
from typing import Final

LATERAL_G_MAX: Final = 1.2
"""The largest lateral acceleration a road car corners with [g] (sports tires on dry
asphalt reach 1.0-1.2 g): a side ratio needing more is no curve."""

RADIUS_MIN_M: Final = 3.0
"""The tightest radius of the rear axle centre's path [m] (a passenger car's full lock
puts its outer front wheel on 5-6 m, its rear axle centre on about 4 m)."""

KAPPA_RATE_MAX: Final = 0.5
"""The fastest change of the path's curvature [1/(m s)]: a steering wheel turned at
1000 deg/s (an evasive manoeuvre) through a 14:1 ratio turns the front wheels 1.25
rad/s, ``dkappa/dt = ddelta/dt / L`` = 0.46 1/(m s) on a 2.7 m wheelbase."""

GRAVITY: Final = 9.80665

RADIUS_LEARN_MIN_SPEED_M_S: Final = 40.0 / 3.6
"""Rolling radii are learnt at 40 km/h and more (the speed from which UN R141 asks an
indirect TPMS to work): below it the speed quantum (0.01 km/h) and tight curves weigh
more, and the slip a radius spread causes is small anyway."""

RADIUS_LEARN_TAU_S: Final = 60.0
"""The time constant of the rolling-radius mean [s of cruising]: the RAV4 log's wheel
speeds scatter about 0.3 % per sample, 0.01 % over a minute at 50 Hz."""

RADIUS_STEP_MAX: Final = 0.003
"""The largest deviation one frame teaches (0.3 %, clipped): a slip or a bend the gate
let through moves ``c`` by at most this over ``RADIUS_LEARN_TAU_S``."""

RADIUS_SPREAD_MAX: Final = 0.04
"""A frame with a wheel 4 % off its learnt radius teaches nothing (a slip, a tight
curve, a bump): a tire-to-tire spread up to 3 % is learnt from the first frame."""

RADIUS_LOG_MAX: Final = 0.08
"""The largest log radius a wheel may learn against the others (8 %; a space-saver
is made within about 3 % of the tire it replaces, a flat tire about 2-3 % smaller)."""

RADIUS_PRIOR: Final = 0.015
"""How far a wheel's rolling radius may lie from the four's mean before any is learnt
(1.5 %: tires of one size within +-1 % of their nominal, new against worn)."""

RADIUS_TORQUE_MU: Final = 0.1
"""The gate's torque: a wheel braked or driven with more than this friction's worth
(``|T| > 0.1 r Fn``, about 0.1 g) slips by its slip stiffness, which is no radius."""


def side_ratio_rear(omega_rl: float, omega_rr: float) -> float:
    """``u`` from the rear wheels' speeds (any unit; NaN when both are 0)."""
    s = omega_rl + omega_rr
    return (omega_rr - omega_rl) / s if s > 0.0 else math.nan


def side_ratio_front(omega_fl: float, omega_fr: float, lam: float) -> float:
    """``u`` from the front wheels' speeds, ``lam`` = wheelbase / track (NaN when no
    curve explains them, or both are 0)."""
    a2 = omega_fl * omega_fl
    b2 = omega_fr * omega_fr
    s = a2 + b2
    if not s > 0.0:
        return math.nan
    rho = (b2 - a2) / s
    disc = 1.0 - (1.0 + 4.0 * lam * lam) * rho * rho
    if disc < 0.0:
        return math.nan
    return rho / (1.0 + math.sqrt(disc))


def side_ratio_max(v_m_s: float, track_m: float) -> float:
    """The largest ``|u|`` physics allows at the axle centre's speed ``v_m_s``."""
    kappa = 1.0 / RADIUS_MIN_M
    if v_m_s > 0.0:
        kappa = min(kappa, LATERAL_G_MAX * GRAVITY / (v_m_s * v_m_s))
    return 0.5 * track_m * kappa


def side_ratio_rate_max(track_m: float) -> float:
    """The fastest change of ``u`` physics allows [1/s]."""
    return 0.5 * track_m * KAPPA_RATE_MAX


def speed_factors(u: float, lam: float) -> tuple[float, float, float, float]:
    """``(k_FL, k_FR, k_RL, k_RR)`` for the side ratio ``u`` (exactly 1 at ``u = 0``)."""
    if u == 0.0:
        return (1.0, 1.0, 1.0, 1.0)
    y = 2.0 * lam * u
    y2 = y * y
    lo = 1.0 - u
    hi = 1.0 + u
    return (math.sqrt(lo * lo + y2), math.sqrt(hi * hi + y2), lo, hi)


def radius_update(c: list[float], omega: list[float], alpha: float) -> bool:
    """One step of the rolling-radius mean (module doc, "Rolling radius"): ``c`` the 4
    log radii (updated in place), ``omega`` the 4 wheel speeds of one frame (> 0),
    ``alpha = dt / RADIUS_LEARN_TAU_S``. Returns False (``c`` unchanged) for a frame
    that teaches nothing (a speed <= 0, or a deviation of ``RADIUS_SPREAD_MAX``)."""
    w0, w1, w2, w3 = omega[0], omega[1], omega[2], omega[3]
    if not (w0 > 0.0 and w1 > 0.0 and w2 > 0.0 and w3 > 0.0):
        return False
    l0, l1, l2, l3 = math.log(w0), math.log(w1), math.log(w2), math.log(w3)
    m = 0.25 * (l0 + l1 + l2 + l3)
    e = [m - l0 - c[0], m - l1 - c[1], m - l2 - c[2], m - l3 - c[3]]
    for k in range(4):
        if abs(e[k]) >= RADIUS_SPREAD_MAX:
            return False
    for k in range(4):
        ek = e[k]
        ek = RADIUS_STEP_MAX if ek > RADIUS_STEP_MAX else (
            -RADIUS_STEP_MAX if ek < -RADIUS_STEP_MAX else ek)
        c[k] += alpha * ek
    mean = 0.25 * (c[0] + c[1] + c[2] + c[3])
    for k in range(4):
        ck = c[k] - mean
        c[k] = RADIUS_LOG_MAX if ck > RADIUS_LOG_MAX else (
            -RADIUS_LOG_MAX if ck < -RADIUS_LOG_MAX else ck)
    return True


def radius_uncertainty(learned_s: float) -> float:
    """How far (relative) a wheel's speed may be off for its rolling radius after
    ``learned_s`` seconds of learning from nothing (module doc, "Rolling radius"): the
    prior, less the clip's pace, then the exponential mean's decay."""
    lin = RADIUS_PRIOR - RADIUS_STEP_MAX * learned_s / RADIUS_LEARN_TAU_S
    if lin > RADIUS_STEP_MAX:
        return lin
    t1 = (RADIUS_PRIOR - RADIUS_STEP_MAX) * RADIUS_LEARN_TAU_S / RADIUS_STEP_MAX
    return RADIUS_STEP_MAX * math.exp(-(learned_s - t1) / RADIUS_LEARN_TAU_S)
