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
