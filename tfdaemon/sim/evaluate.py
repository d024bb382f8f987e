"""Detection quality: a seeded, randomized scenario matrix through the real replay path.

``tfdaemon evaluate`` builds simulated drives (:mod:`tfdaemon.sim.plant`, vectorised
over vehicles with :func:`~tfdaemon.sim.plant.simulate_batch`), turns each into the
CAN frames of the configured DBC (:func:`tfdaemon.sim.drive.drive_frames`) and replays them
through :func:`tfdaemon.replay.replay_log` -- the codec and engine of the daemon, never
a copy. Every drive is scored against the plant's truth.

The matrix
----------
Each drive draws (from ``numpy.random.default_rng([seed, kind, index])``, so any drive
is reproducible on its own):

* the driving style: ``highway`` (cruise with overtakes and slow-downs in traffic),
  ``city`` (stop-and-go), ``braking`` (cruise with hard and emergency stops, ABS);
* the road: dry, wet or snow (theta 1, 2.5, 4), with probability 0.4 a change to
  another surface at 0.05/s, plus a per-wheel bounded road variation (amplitude 0.2,
  |theta_dot| <= 0.05/s): together |theta_dot| <= tau = 0.1 and theta inside the band,
  the paper's modelled disturbance;
* the curves (``MatrixSpec.curves``, on by default; not in ``jump-first`` and
  ``limit`` drives), from the route's own random stream: bends at exponential gaps
  (mean 45 s on the highway, 30 s in the city and on ``braking`` trips) of 6-25 s /
  3-8 s / 4-12 s, each with the radius at which its peak lateral acceleration
  ``v^2 kappa`` on the target speed is a drawn share of 2 / 3 / 3 m/s^2 (at most 0.6
  of the road's grip), and no tighter than 150 / 25 / 20 m; in the city also a
  junction turn of 8-12 m at each pull-away from a stop: steered in at the stop, held
  with the drive torque on until the car reaches the speed of a drawn lateral
  acceleration there (3.5-6 m/s on a dry road), steered out while it accelerates on
  (the case that raised false alarms on a plant with curves). The simulated car's
  track and wheelbase are drawn within 3 % of the configured ones (the engine's);
* the tires' rolling radii (``MatrixSpec.tire_spread``, 1 % by default): each wheel's
  within +-1 % of the nominal radius (new beside worn, another make), from the
  vehicle's own random stream. Each drive's engine starts with the radii it learnt
  itself on a 5-minute straight cruise of the same car at 90 km/h, through the car's
  own speed sensors (noise, quantum, jitter and drops; ``learning_cruise``), as a car
  in service starts from its state file; ``radii_learnt`` off: from nothing (the first
  drive on new tires);
* the sensors: speed noise 0 / 0.01 / 0.03 rad/s, resolution 0.01 or 0.05 km/h, jitter
  0 / 0.3 / 1 ms, dropped frames 0 / 0.1 / 1 %, torque noise 0 / 1 / 5 N m;
* for fault drives: the wheel, the onset (85 % inside a braking or acceleration
  manoeuvre, else anywhere), and the fault: a ``jump`` of theta by |dtheta| in
  [0.5, 3] (80 % upwards, i.e. less grip) or a ``shift`` (a drift at 0.2-1.0/s,
  more than tau, 80 % upwards to 5.5-6, else downwards to 0.3). Faults that would
  take theta below 0.2 are flipped upwards;
* ``jump-limit`` drives (``--limit-jumps``): a jump placed where it makes its wheel
  slip -- inside a manoeuvre, on a loaded wheel, with dtheta large enough that the new
  friction limit falls below the wheel's demand (at least ``U(1.5, 3)``). Random
  placement gives few observable jumps (most happen while no wheel slips); these
  give the jump target its sample size.

Excitation labelling (from the plant's truth, never from the observer)
----------------------------------------------------------------------
On the truth grid, with the engine's own settings (``rules.excitation_min_slip_m_s``,
``rules.min_speed_m_s``, ``rules.common_mode_wheels``), a wheel ``i`` is *excited alone*
at time t when

    ref = median_k omega_k(t) / k_k(t),   s_i = r (k_i(t) ref - omega_i(t)),
    |s_i| >= excitation_min_slip,   r ref >= min_speed,
    #{k : |s_k| >= excitation_min_slip} < common_mode_wheels

(the engine's excitation test, on the true wheel speeds; ``k_i`` is wheel i's true
speed factor in a curve, 1 on a straight road). A fault is **observable**
when its wheel is excited alone for at least ``min_excited_s`` (0.1 s) in total within
``[t_ref, t_ref + window_s]``: ``t_ref`` is the onset and ``window_s`` 0.5 s for a jump
(the jump itself must make the wheel slip, "occurring while excited"); ``t_ref`` is the
time the true theta leaves the band and ``window_s`` 2 s for a shift. The targets apply
to observable faults; the others are reported separately (detected or not).

A shift is also labelled *provable* (``shift_provable``) when its wheel is excited alone
for ``min_excited_s`` within that window while theta is beyond the band by the grip
reading's relative error ``rules.slide_error`` (above ``(1 + e) (theta_bar +
dtheta_max)``, or below ``(theta_bar - dtheta_max) / (1 + e)``): then one reading, exact
to within e, proves the band left. A wheel excited only just past the band's edge is
observable but not provable. The provable ones are reported apart; the target keeps
the observable label.

That label counts the wheels slipping at the same instant. The engine also treats
slips of different wheels within ``rules.common_mode_hold_s`` as one vehicle event
(ABS cycles the wheels in turn); ``outside_vehicle_events`` marks the observable faults
whose wheel is excited alone for ``min_excited_s`` with, in addition, fewer than
``common_mode_wheels`` wheels slipping within that hold on the truth: the part rule 1
is designed to judge. It is a reported subset; the targets keep the label above.

Scoring
-------
* A fault is *detected* when its wheel enters JUMP_FAULT or SHIFT_FAULT at or after
  the onset (either rule; the first rule is reported). Latency: alarm time minus onset
  (jump) or minus the time theta leaves the band (shift).
* A fault is *masked* when its wheel already carries a (latched) false alarm from
  before the onset: the fault cannot change the wheel's state. The targets are
  computed on unmasked faults; the masked ones are counted next to them.
* A *wrong-wheel* alarm: an alarm on another wheel of a fault drive at or after the
  onset. Alarms before the onset (any wheel) are false alarms of a healthy car and
  are reported as ``early_alarm_drives`` (they are not in the false-alarm rate, which
  comes from the fault-free hours only).
* *False alarms*: alarms raised (``engine.alarms``, latched: at most one per wheel and
  rule per drive) on fault-free drives, per 1000 simulated hours.
* *UNOBSERVABLE share*: the time each wheel spends in UNOBSERVABLE, from the engine's
  state changes, on the fault-free drives, by driving style.
* The judged rule-1 residual (what rule 1 compares with the threshold) is recorded on
  the fault-free drives (see :mod:`tfdaemon.calibrate`), and the threshold
  ``tfdaemon calibrate`` would derive from them is reported next to the configured one
  and the paper's ``(2/r) dbar``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np

from tfdaemon.core.params import GRAVITY_M_S2, ModelParams
from tfdaemon.core.types import WHEELS
from tfdaemon.logio import LogFrame
from tfdaemon.sim import profiles as pr
from tfdaemon.sim.plant import (
    Drive,
    DriverSpec,
    IntegratorOptions,
    PlantCase,
    SensorSpec,
    SlipControl,
    SpeedSensorSpec,
    TorqueSensorSpec,
    compile_thetas,
    measure_speed,
    simulate_batch,
)
from tfdaemon.sim.stats import clopper_pearson, poisson_rate, quantile_ci

Kind = Literal["jump", "jump-limit", "jump-first", "shift", "none", "limit"]
STYLES: tuple[str, ...] = ("highway", "city", "braking")
SURFACES: tuple[str, ...] = ("dry", "wet", "snow")
_KIND_CODE = {"none": 0, "jump": 1, "shift": 2, "jump-limit": 3, "jump-first": 4, "limit": 5}
#: the fault-free kinds: their alarms are false alarms, their hours fault-free hours
FREE_KINDS: Final = ("none", "limit")

#: The plant's relative tolerance here (its default is 1e-5): ABS/TCS cycling on snow
#: costs the integrator 5x more steps at 1e-5, and 1e-4 keeps the wheel speeds well
#: below the 0.01 km/h sensor resolution of error in between.
PLANT_RTOL = 1e-4

#: Lowest true theta a fault may give (below, the fault is flipped upwards).
THETA_FLOOR = 0.2

#: Targets on the default configuration (issues 7 and 19).
TARGET_JUMP_MIN_DTHETA = 1.5
TARGET_DETECTION = 0.99
#: The jump target's exact (Clopper-Pearson) 95 % lower bound must reach this too.
TARGET_DETECTION_LOWER = 0.98
TARGET_JUMP_P95_S = 0.5
TARGET_SHIFT_LATENCY_S = 2.0
TARGET_SHIFT_DETECTION = 0.95
TARGET_FREE_HOURS = 200.0

#: Identifiability of a jump (module doc): the wheel carried at least its new grip times
#: ``1 + IDENT_CARRY_MARGIN`` within ``IDENT_PRE_S`` before the onset, or its grip was
#: read (it slipped) less than ``(|dtheta| - IDENT_READ_MARGIN) / tau`` before it.
IDENT_CARRY_MARGIN = 0.15
IDENT_PRE_S = 3.0
IDENT_READ_MARGIN = 0.5

#: Seeds that were looked at while the detector was changed (its rules were fitted to
#: their misses): a report on one of them is a tuning result, not a figure to quote.
#: 1 and 2: the eight rule changes; 11 and 23: issue 19's measurements; 3: kept back
#: in issue 19 and since reported; 20261220: fixed fresh for the slide test, whose
#: false alarm on it led to the quiet rolling bound (1 and 2 were looked at for both);
#: 20261221: fixed fresh for the quiet bound, whose ABS-stop false alarms led to the
#: event reference speed; 20261222: fixed fresh for the event reference, whose late
#: shifts were traced with the engine's internals; 20261225 (quoted in 32ff807) is
#: counted with them, as the README has counted it since, to be safe; 20261226 and
#: 20261227: their false alarms led to the curve read's fixes; 20261228 (quoted for
#: f94cb30): its missed jumps and late shifts led to the staircase, the other axle's
#: event and the lone band reading; 20261229 (the first 200-hour run, of 036b9b4): its
#: false alarms were replayed through the next engine. Fresh seeds for the README are
#: fixed before a run.
TUNING_SEEDS: frozenset[int] = frozenset({1, 2, 3, 11, 23, 20261220, 20261221, 20261222,
                                          20261223, 20261224, 20261225, 20261226,
                                          20261227, 20261228, 20261229})


@dataclass(frozen=True)
class MatrixSpec:
    """The size and shape of a matrix run.

    Attributes:
        seed: master seed; drive k of kind K uses ``default_rng([seed, K, k])``.
        jump_drives, shift_drives: fault drives of each type (random placement).
        limit_jump_drives: jump drives placed to make their wheel slip (at the limit).
        first_slip_jump_drives: jump drives at the wheel's first slip of the drive after
            a stretch of high demand (a third of them 1-2 s after an ABS stop instead).
        limit_free_drives: fault-free drives of ``fault_drive_s`` at the healthy limit:
            the trip of a first-slip jump without the jump, in which one wheel, whose
            tire has less grip than the others from the start, is driven past its grip
            and slips alone (the slide test's healthy case).
        fault_drive_s: duration of a fault drive [s].
        hours: simulated fault-free hours (split into drives of ``free_drive_s``).
        free_drive_s: duration of one fault-free drive [s].
        batch: fault-free vehicles simulated together on one trip (vectorised plant).
        jump_window_s, shift_window_s, min_excited_s: the observability label (module doc).
        abs_variety: draw each vehicle's ABS/TCS modulator (thresholds, release and
            re-apply rates) instead of the plant's default one.
        curves: drive the trips through curves (module doc, "The matrix"); off, every
            road is straight (the matrix before curves).
        tire_spread: each tire's rolling radius within this fraction of the nominal
            (module doc, "The matrix"); 0: four identical tires.
        radii_learnt: each drive's engine starts with the rolling radii it learnt on a
            5-minute cruise of the same car (a car in service, whose state file keeps
            them); off, from nothing (the first drive on new tires).
        road_nuisances: the fault-free drives also meet split friction and patches
            under one side (:func:`road_nuisances`), which a healthy car must not read
            as a tire fault.
    """

    seed: int = 1
    jump_drives: int = 150
    limit_jump_drives: int = 60
    shift_drives: int = 60
    first_slip_jump_drives: int = 0
    limit_free_drives: int = 0
    fault_drive_s: float = 40.0
    hours: float = 2.0
    free_drive_s: float = 600.0
    batch: int = 4
    jump_window_s: float = 0.5
    shift_window_s: float = 2.0
    min_excited_s: float = 0.1
    abs_variety: bool = False
    curves: bool = True
    tire_spread: float = 0.01
    radii_learnt: bool = True
    road_nuisances: bool = False

    def __post_init__(self) -> None:
        for name in ("jump_drives", "limit_jump_drives", "shift_drives",
                     "first_slip_jump_drives", "limit_free_drives", "batch"):
            if getattr(self, name) < 0 or (name == "batch" and self.batch < 1):
                raise ValueError(f"{name} must be >= {1 if name == 'batch' else 0}")
        for name in ("fault_drive_s", "free_drive_s", "jump_window_s", "shift_window_s",
                     "min_excited_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if self.fault_drive_s < 20:
            raise ValueError("fault_drive_s must be >= 20 s (onsets lie in [8 s, T - 6 s])")
        if not (math.isfinite(self.hours) and self.hours >= 0):
            raise ValueError(f"hours must be >= 0, got {self.hours!r}")
        if not (math.isfinite(self.tire_spread) and 0.0 <= self.tire_spread <= 0.05):
            raise ValueError(f"tire_spread must be in [0, 0.05], got {self.tire_spread!r}")

    @property
    def free_drives(self) -> int:
        return math.ceil(self.hours * 3600.0 / self.free_drive_s - 1e-9) if self.hours else 0


@dataclass(frozen=True)
class FaultTruth:
    """Ground truth of the fault of one drive (None on fault-free drives)."""

    type: Literal["jump", "shift"]
    wheel: int
    onset_s: float
    magnitude: float  # jump: dtheta (signed); shift: drift rate [1/s] (signed)
    leaves_band_s: float | None  # shift: when the true theta leaves the band


@dataclass(frozen=True)
class DriveSpec:
    """One drive of the matrix: how it was drawn and the plant case."""

    kind: Kind
    index: int
    style: str
    road: str
    sensor: dict[str, float]
    case: PlantCase
    fault: FaultTruth | None
    manoeuvres: tuple[tuple[float, float], ...]
    vehicle: int = 0


# ---------------------------------------------------------------------------
# Drawing drives
# ---------------------------------------------------------------------------


def _speed_profile(style: str, duration: float, rng: np.random.Generator,
                   a_brake_lim: float = 9.0, a_drive_lim: float = 3.0,
                   ) -> tuple[float, list[tuple[float, float]], list[tuple[float, float]], float,
                              list[float]]:
    """(v0, knots, manoeuvre windows (from, to), max decel, manoeuvre accelerations).

    ``a_brake_lim`` / ``a_drive_lim`` [m/s^2] are the decelerations/accelerations at
    which the most loaded wheel reaches its friction limit on the drive's worst
    surface. Highway and city drivers adapt to them: a manoeuvre asks
    ``U(0.2, 0.9)`` of the limit, and one in seven ``U(0.9, 1.3)`` (ABS/TCS). The
    ``braking`` style ignores them (hard and emergency stops).
    """
    knots: list[tuple[float, float]] = []
    man: list[tuple[float, float]] = []
    acc: list[float] = []  # target acceleration of each manoeuvre [m/s^2] (< 0 brakes)

    def frac() -> float:
        return float(rng.uniform(0.9, 1.3) if rng.random() < 1 / 7 else rng.uniform(0.2, 0.9))

    def brake(a: float) -> float:
        return min(a, frac() * a_brake_lim) if style != "braking" else a

    def drive(a: float) -> float:  # every style pulls away within the grip
        return max(0.2, min(a, frac() * a_drive_lim))

    if style == "highway":
        v = float(rng.uniform(25.0, 33.0))
        t = 0.0
        knots.append((0.0, v))
        t += float(rng.uniform(3.0, 10.0))
        while t < duration:
            knots.append((t, v))
            if rng.random() < 0.5:  # slow-down in traffic, then back
                dv = rng.uniform(6, 12)
                a_dn, a_up = brake(rng.uniform(1.0, 3.0)), drive(rng.uniform(0.8, 1.8))
            else:  # overtake
                dv = -rng.uniform(3, 6)
                a_dn, a_up = brake(rng.uniform(0.5, 1.2)), drive(rng.uniform(0.5, 1.2))
            v1 = v - float(dv)
            t1 = t + abs(float(dv)) / float(a_dn if dv > 0 else a_up)
            knots.append((t1, v1))
            man.append((t, t1 + 0.5))
            acc.append(-float(a_dn) if dv > 0 else float(a_up))
            t2 = t1 + float(rng.uniform(4.0, 15.0))
            knots.append((t2, v1))
            t3 = t2 + abs(float(dv)) / float(a_up if dv > 0 else a_dn)
            knots.append((t3, v))
            man.append((t2, t3 + 0.5))
            acc.append(float(a_up) if dv > 0 else -float(a_dn))
            t = t3 + float(rng.uniform(10.0, 60.0))
        return v, knots, man, 9.0, acc
    if style == "city":
        v = float(rng.uniform(8.0, 14.0))
        knots.append((0.0, v))
        t = float(rng.uniform(1.0, 4.0))
        while t < duration:
            knots.append((t, v))
            a_brk = brake(float(rng.uniform(1.5, 3.5)))
            t1 = t + v / a_brk
            knots.append((t1, 0.0))
            man.append((t, t1))
            acc.append(-a_brk)
            t2 = t1 + float(rng.uniform(2.0, 6.0))
            knots.append((t2, 0.0))
            v = float(rng.uniform(10.0, 16.0))
            a_up = drive(float(rng.uniform(1.5, 2.8)))
            t3 = t2 + v / a_up
            knots.append((t3, v))
            man.append((t2, t3 + 0.5))
            acc.append(a_up)
            t = t3 + float(rng.uniform(2.0, 12.0))
        return knots[0][1], knots, man, 9.0, acc
    # braking: cruise, hard or emergency stops (ABS), pull away again
    v = float(rng.uniform(20.0, 30.0))
    knots.append((0.0, v))
    t = float(rng.uniform(4.0, 8.0))
    while t < duration:
        knots.append((t, v))
        a_brk = float(rng.choice([4.0, 6.0, 9.0, 12.0]))
        v_to = float(rng.choice([0.0, v * 0.4]))
        t1 = t + (v - v_to) / a_brk
        knots.append((t1, v_to))
        man.append((t, t1 + 0.5))
        acc.append(-min(a_brk, 9.0))
        t2 = t1 + float(rng.uniform(1.0, 3.0))
        knots.append((t2, v_to))
        v = float(rng.uniform(20.0, 30.0))
        a_up = drive(float(rng.uniform(2.0, 3.0)))
        t3 = t2 + (v - v_to) / a_up
        knots.append((t3, v))
        man.append((t2, t3 + 0.5))
        acc.append(a_up)
        t = t3 + float(rng.uniform(5.0, 20.0))
    return knots[0][1], knots, man, 9.0, acc


#: Curves by driving style (``_path``): the tightest radius [m], the largest lateral
#: acceleration the driver takes [m/s^2] (at most 0.6 of the road's grip), the mean gap
#: between curves [s] and their duration range [s].
CURVES: dict[str, tuple[float, float, float, tuple[float, float]]] = {
    "highway": (150.0, 2.0, 45.0, (6.0, 25.0)),
    "city": (25.0, 3.0, 30.0, (3.0, 8.0)),
    "braking": (20.0, 3.0, 30.0, (4.0, 12.0)),
}
JUNCTION_RADIUS_M: Final = (8.0, 12.0)
"""A city junction turn's radius of the rear axle centre [m] (drawn uniformly; wider
when the car is faster than the road's lateral acceleration allows there)."""


def _path(style: str, knots: list[tuple[float, float]], duration: float,
          rng: np.random.Generator, grip_m_s2: float) -> tuple[pr.Turn, ...]:
    """The curves of a trip (module doc, "The matrix"): bends at gaps drawn from an
    exponential distribution, each with the radius at which its peak lateral acceleration
    (``v^2 kappa`` on the target speed, ramps included) is a drawn share of the style's;
    in the city, a junction turn of 8-12 m at each pull-away from a stop: steered in at
    the stop, held until the car reaches the speed of a drawn lateral acceleration there,
    steered out while it accelerates on."""
    r_min, a_max, gap, (d_lo, d_hi) = CURVES[style]
    a_max = min(a_max, 0.6 * grip_m_s2)
    prof = pr.PiecewiseLinear.from_knots(knots)

    def peak(t0: float, d: float, ramp: float) -> float:
        """The largest ``v^2 kappa`` of a turn of radius 1 m at t0 (``* 1 / R``)."""
        t = np.linspace(t0, t0 + d, 129)
        shape = np.clip(np.minimum((t - t0) / ramp, (t0 + d - t) / ramp), 0.0, 1.0)
        return max(float(np.max(np.asarray(prof(t)) ** 2 * shape)), 1.0)

    def side() -> Literal["left", "right"]:
        return "left" if rng.random() < 0.5 else "right"

    cands: list[pr.Turn] = []
    if style == "city":
        t_prev = 0.0
        for (ta, va), (tb, vb) in itertools.pairwise(knots):
            if va == 0.0 and vb > 0.0 and ta > t_prev:  # pulling away from a stop
                radius = float(rng.uniform(*JUNCTION_RADIUS_M))
                a_y = float(rng.uniform(0.5, 1.0)) * a_max
                ramp = min(float(rng.uniform(0.8, 1.5)), ta - t_prev)
                hold = math.sqrt(a_y * radius) / ((vb - va) / (tb - ta))
                t0, d = ta - ramp, 2.0 * ramp + hold
                radius = max(radius, peak(t0, d, ramp) / a_max)
                cands.append(pr.Turn(t0, d, radius, side(), ramp))
            t_prev = ta
    t = float(rng.uniform(2.0, gap))
    while t < duration - 2.0:
        d = float(rng.uniform(d_lo, d_hi))
        ramp = min(float(rng.uniform(0.8, 2.5)), d / 2.0)
        a_y = float(rng.uniform(0.3, 1.0)) * a_max
        radius = max(r_min, peak(t, d, ramp) / a_y)
        cands.append(pr.Turn(t, d, radius, side(), ramp))
        t += d + float(rng.exponential(gap))
    turns: list[pr.Turn] = []
    for c in sorted(cands, key=lambda c: c.at_s):
        if c.at_s < duration and (not turns or c.at_s >= turns[-1].end_s):
            turns.append(c)
    return tuple(turns)


def _clip_knots(knots: list[tuple[float, float]], duration: float) -> list[tuple[float, float]]:
    prof = pr.PiecewiseLinear.from_knots(knots)
    out = [(t, v) for t, v in knots if t < duration]
    out.append((duration, float(prof(duration))))
    return out


def _road(rng: np.random.Generator, duration: float) -> tuple[str, pr.PiecewiseLinear]:
    s0 = str(rng.choice(SURFACES))
    if rng.random() < 0.4:
        s1 = str(rng.choice([s for s in SURFACES if s != s0]))
        t1 = float(rng.uniform(0.1, 0.7) * duration)
        return f"{s0}->{s1}", pr.road_profile([(0.0, s0), (t1, s1)], 0.05)
    return s0, pr.PiecewiseLinear.constant(pr.SURFACE_THETA[s0])


#: road nuisances (:func:`road_nuisances`): the share of drives with a split-friction
#: stretch, its length [s], patches per minute, a patch's length [m], and how much
#: less grip a patch has than the road (theta added, 1-3: ice, wet paint, a manhole
#: cover on asphalt), all within the plant's theta range
SPLIT_SHARE: Final = 0.3
SPLIT_S: Final = (20.0, 120.0)
PATCHES_PER_MIN: Final = 1.0
PATCH_M: Final = (1.0, 20.0)
PATCH_DTHETA: Final = (1.0, 3.0)
#: how fast theta changes at the edge of a patch or a split [1/s] (a step in 0.1 s)
NUISANCE_EDGE_PER_S: Final = 30.0


def _pulse(t0: float, t1: float, dtheta: float, rate: float) -> pr.PiecewiseLinear:
    """0, then ``dtheta`` from ``t0`` to ``t1`` (edges at ``rate`` per second), then 0."""
    ramp = min(abs(dtheta) / rate, 0.45 * (t1 - t0))
    return pr.PiecewiseLinear((0.0, t0, t0 + ramp, t1 - ramp, t1),
                              (0.0, 0.0, dtheta, dtheta, 0.0))


def road_nuisances(rng: np.random.Generator, base: pr.PiecewiseLinear,
                   speed: pr.PiecewiseLinear, duration: float, wheelbase_m: float
                   ) -> tuple[tuple[pr.PiecewiseLinear, ...], str]:
    """theta of each wheel (FL, FR, RL, RR) on a road with nuisances a tire fault is
    not, and a label for the report:

    * **split friction**: in ``SPLIT_SHARE`` of the drives one side (both wheels) runs
      on another surface for a stretch of ``SPLIT_S`` (a shoulder, a lane of snow);
    * **patches**: ``PATCHES_PER_MIN`` on average, each under one side, of
      ``PATCH_M`` metres with ``PATCH_DTHETA`` less grip than the road. The front
      wheel of that side meets it first, the rear one ``wheelbase / v`` later, each
      for ``length / v`` (``v`` the trip's target speed there), and the grip comes
      back behind it. A tire fault persists; a patch has this signature instead.

    Each wheel's theta stays within [``THETA_FLOOR``, 5.8]. The speed is the driver's
    target, which the car follows within a few per cent outside its manoeuvres."""
    adds: list[list[pr.PiecewiseLinear]] = [[], [], [], []]
    parts: list[str] = []
    lo_hi = (max(min(base.values), THETA_FLOOR), max(base.values))
    if rng.random() < SPLIT_SHARE:
        side = int(rng.integers(2))  # 0 left (FL, RL), 1 right (FR, RR)
        length = float(rng.uniform(*SPLIT_S))
        t0 = float(rng.uniform(5.0, max(6.0, duration - length - 5.0)))
        t1 = min(t0 + length, duration - 1.0)
        other = float(rng.choice([v for v in pr.SURFACE_THETA.values()
                                  if abs(v - lo_hi[0]) > 0.5]))
        dth = float(np.clip(other - lo_hi[0], THETA_FLOOR - lo_hi[0], 5.8 - lo_hi[1]))
        for w in (side, side + 2):
            adds[w].append(_pulse(t0, t1, dth, NUISANCE_EDGE_PER_S))
        parts.append(f"split({'LR'[side]} {dth:+.1f} {t0:.0f}-{t1:.0f}s)")
    n = int(rng.poisson(PATCHES_PER_MIN * duration / 60.0))
    placed = 0
    for _ in range(n):
        side = int(rng.integers(2))
        t0 = float(rng.uniform(2.0, duration - 4.0))
        v = float(speed(t0))
        if v < 2.0:
            continue  # the car (almost) stands: no patch it crosses
        length = float(rng.uniform(*PATCH_M))
        dth = float(min(rng.uniform(*PATCH_DTHETA), 5.8 - lo_hi[1]))
        if dth <= 0.0:
            continue
        for w, delay in ((side, 0.0), (side + 2, wheelbase_m / v)):
            a = t0 + delay
            b = min(a + length / v, duration - 0.5)
            if b - a > 0.01:
                adds[w].append(_pulse(a, b, dth, NUISANCE_EDGE_PER_S))
        placed += 1
    if placed:
        parts.append(f"patches({placed})")
    out = tuple(pr.add(base, *a) if a else base for a in adds)
    return out, "+".join(parts)


def _sensor(rng: np.random.Generator) -> tuple[dict[str, float], SensorSpec]:
    d = {
        "noise_rad_s": float(rng.choice([0.0, 0.01, 0.03])),
        "resolution_km_h": float(rng.choice([0.01, 0.01, 0.05])),
        "jitter_s": float(rng.choice([0.0, 0.0003, 0.001])),
        "drop_prob": float(rng.choice([0.0, 0.001, 0.01])),
        "torque_noise_nm": float(rng.choice([0.0, 1.0, 5.0])),
    }
    spec = SensorSpec(
        speed=SpeedSensorSpec(period_s=0.01, jitter_s=d["jitter_s"], drop_prob=d["drop_prob"],
                              noise_rad_s=d["noise_rad_s"],
                              resolution_km_h=d["resolution_km_h"]),
        torque=TorqueSensorSpec(period_s=0.01, jitter_s=d["jitter_s"],
                                drop_prob=d["drop_prob"], noise_nm=d["torque_noise_nm"],
                                resolution_nm=1.0),
    )
    return d, spec


def _loaded_wheel(rng: np.random.Generator, braking: bool, axle: str, f_brake: float
                  ) -> tuple[int, float]:
    """A wheel that carries load in a manoeuvre, and its share of the total force:
    braking, a front wheel three times in four (``f_brake / 2``), else a rear one
    (``(1 - f_brake) / 2``); driving, a wheel of the driven axle (0.5, or 0.25 with
    all-wheel drive)."""
    if braking:
        front = rng.random() < 0.75
        wheel = int(rng.integers(2)) + (0 if front else 2)
        return wheel, f_brake / 2 if front else (1 - f_brake) / 2
    driven = {"front": (0, 1), "rear": (2, 3), "all": (0, 1, 2, 3)}[axle]
    wheel = int(driven[int(rng.integers(len(driven)))])
    return wheel, 0.25 if axle == "all" else 0.5


def _jump_at_limit(
    rng: np.random.Generator, params: ModelParams, base: pr.PiecewiseLinear,
    variation: pr.RoadVariation, man: Sequence[tuple[float, float]], acc: Sequence[float],
    duration: float, axle: str, f_brake: float,
) -> tuple[FaultTruth, list[pr.ThetaSpec]]:
    """A jump placed where it makes its wheel slip: inside a manoeuvre, large enough that
    the new friction limit ``mu_s / theta`` falls below 0.8 x the wheel's demand.

    The demand of wheel ``i`` at target acceleration ``a`` is ``|a| s_i 4 / g`` with
    ``s_i`` its share of the braking (``f/2`` front, ``(1-f)/2`` rear) or of the drive
    torque (0.5 on the driven axle, 0.25 with all-wheel drive). ``dtheta`` is the larger
    of what that needs and ``U(1.5, 3)``, capped at theta 5.8 (then the wheel may not
    slip: the label says so).
    """
    thetas = [pr.ThetaSpec(base, variation) for _ in WHEELS]
    cands = [k for k, (a, _b) in enumerate(man) if 8.0 <= a < duration - 8.0 and abs(acc[k]) > 0.3]
    if cands:
        k = cands[int(rng.integers(len(cands)))]
        a0, b0 = man[k]
        a = acc[k]
        t_on = float(rng.uniform(a0 + 0.5, max(a0 + 0.6, min(b0 - 0.2, a0 + 3.0))))
    else:
        a, t_on = 0.0, float(rng.uniform(8.0, duration - 8.0))
    t_on = min(t_on, duration - 6.0)
    wheel, share = _loaded_wheel(rng, a < 0, axle, f_brake)
    demand = abs(a) * share * 4.0 / GRAVITY_M_S2
    theta_now = float(base(t_on))
    need = params.tire.mu_s / (0.8 * demand) - theta_now if demand > 0 else 99.0
    dtheta = max(need, float(rng.uniform(1.5, 3.0)))
    dtheta = min(dtheta, 5.8 - theta_now)
    thetas[wheel] = pr.ThetaSpec(base, variation, (pr.Jump(t_on, by=dtheta),))
    return FaultTruth("jump", wheel, t_on, dtheta, None), thetas


def _first_slip_trip(
    rng: np.random.Generator, params: ModelParams, theta_old: float, axle: str, f_brake: float,
    duration: float, carry: tuple[float, float] = (0.55, 0.85),
) -> tuple[float, list[tuple[float, float]], list[tuple[float, float]], list[float],
           FaultTruth, bool]:
    """A trip whose jump comes at the wheel's first slip after a stretch of high demand.

    Cruise at ``v0`` until ``t_m`` (8-14 s), then one manoeuvre (braking two times in
    three, else pulling away on the driven axle) whose target acceleration makes the
    most loaded wheel carry ``U(*carry)``, ``U(0.55, 0.85)``, of its grip ``mu_s /
    theta`` (the healthy tires do not slip; the fault-free ``limit`` drives pass more
    than 1 and ignore the jump). ``U(0.6, 2.8)`` s into it the loaded wheel's theta jumps by the
    larger of ``U(1.5, 3)`` and what brings its grip to ``1 / 1.15`` of the demand
    (capped at theta 5.8): it carried 1.15 times its new grip for that long, so its
    next slip reads the loss against what it carried. With probability 1/3 an ABS stop
    (1.2 times the grip of the front wheels) comes first, ending 1-2 s before the
    onset: the wheel's grip was read just before.
    """
    g = GRAVITY_M_S2
    mu_s = params.tire.mu_s
    brake_man = rng.random() < 2 / 3
    after_stop = rng.random() < 1 / 3
    wheel, share = _loaded_wheel(rng, brake_man, axle, f_brake)
    top_share = max(f_brake, 1 - f_brake) / 2 if brake_man else share
    grip_old = mu_s / theta_old
    # the most loaded wheel carries U(0.55, 0.85) of its grip
    a = float(rng.uniform(*carry)) * grip_old * g / (4.0 * top_share)
    a = min(a, 3.0) if not brake_man else a
    demand = a * share * 4.0 / g
    v0 = float(rng.uniform(20.0, 30.0))
    t_m = float(rng.uniform(8.0, 14.0))
    knots: list[tuple[float, float]] = [(0.0, v0), (t_m, v0)]
    man: list[tuple[float, float]] = []
    acc: list[float] = []
    v = v0
    t = t_m
    if after_stop:  # an ABS stop to 40 % of the speed first
        a_stop = 1.2 * grip_old * g / (4.0 * max(f_brake, 1 - f_brake) / 2)
        v1 = 0.4 * v
        t1 = t + (v - v1) / a_stop
        knots.append((t1, v1))
        man.append((t, t1 + 0.5))
        acc.append(-a_stop)
        v, t = v1, t1 + 0.2
        knots.append((t, v))
    lead = float(rng.uniform(1.0, 2.0) if after_stop else rng.uniform(0.6, 2.8))
    t_on = t + lead
    span = lead + float(rng.uniform(1.5, 3.0))  # the manoeuvre goes on after the onset
    if brake_man:
        span = min(span, 0.9 * v / a)
        t_on = min(t_on, t + 0.8 * span)
        v_end = v - a * span
    else:
        v_end = v + a * span
    knots.append((t + span, v_end))
    man.append((t, t + span + 0.5))
    acc.append(-a if brake_man else a)
    knots.append((duration, v_end))
    theta_new = max(theta_old + float(rng.uniform(1.5, 3.0)), 1.15 * mu_s / max(demand, 1e-6))
    theta_new = min(theta_new, 5.8)
    fault = FaultTruth("jump", wheel, t_on, theta_new - theta_old, None)
    return v0, knots, man, acc, fault, after_stop


def _slip_control(rng: np.random.Generator) -> SlipControl:
    """An ABS/TCS modulator drawn per vehicle: release at 8-20 % slip, re-apply below
    20-60 % of that, release at 10-40 kN m/s and re-apply at 1.5-30 kN m/s (log-uniform),
    which spans slow and fast wheel-slip cycles."""
    rel = float(rng.uniform(0.08, 0.2))
    return SlipControl(
        slip_release=rel,
        slip_reapply=rel * float(rng.uniform(0.2, 0.6)),
        release_rate_nm_s=float(rng.uniform(1e4, 4e4)),
        apply_rate_nm_s=float(np.exp(rng.uniform(np.log(1500.0), np.log(30000.0)))),
    )


def draw_drive(spec: MatrixSpec, params: ModelParams, band_low: float, band_high: float,
               kind: Kind, index: int, vehicle: int = 0) -> DriveSpec:
    """Drive ``index`` of ``kind``, vehicle ``vehicle`` of its batch (deterministic).

    The trip (style, speed profile, road surfaces) comes from
    ``default_rng([seed, kind, index])`` and is shared by the vehicles of a fault-free
    batch (a fleet on one route: the plant's shared step size is then efficient); the
    vehicle (driveline, brake balance, sensors, road variation, the fault) from
    ``default_rng([seed, kind, index, vehicle])``.
    """
    trip = np.random.default_rng([spec.seed, _KIND_CODE[kind], index])
    rng = np.random.default_rng([spec.seed, _KIND_CODE[kind], index, vehicle])
    duration = spec.free_drive_s if kind == "none" else spec.fault_drive_s
    style = STYLES[index % len(STYLES)] if kind != "none" else str(trip.choice(STYLES))
    if kind in ("jump-first", "limit"):
        style = "first-slip" if kind == "jump-first" else "limit"
        s0 = str(trip.choice(SURFACES))
        road_name, base = s0, pr.PiecewiseLinear.constant(pr.SURFACE_THETA[s0])
    else:
        road_name, base = _road(trip, duration)
    grip = params.tire.mu_s / max(base.values) * GRAVITY_M_S2  # worst surface of the drive
    # the limits of the most loaded wheel: brakes up to 70 % front, one driven axle
    if kind not in ("jump-first", "limit"):
        v0, knots, man, dmax, acc = _speed_profile(style, duration, trip,
                                                   a_brake_lim=grip / 1.4,
                                                   a_drive_lim=grip / 2.0)
    turns: tuple[pr.Turn, ...] = ()
    if spec.curves and kind not in ("jump-first", "limit"):
        # the route's curves from their own stream (the trip's other draws stay as
        # they were without them), the car's geometry within 3 % of the configured one
        turns = _path(style, knots, duration,
                      np.random.default_rng([spec.seed, _KIND_CODE[kind], index, 0, 7]), grip)
    sensor_d, sensor = _sensor(rng)
    if spec.tire_spread > 0.0:
        # the tires from their own stream (the vehicle's other draws stay as they were)
        tires = np.random.default_rng([spec.seed, _KIND_CODE[kind], index, vehicle, 8])
        rr = tires.uniform(1.0 - spec.tire_spread, 1.0 + spec.tire_spread, 4)
        radii = (float(rr[0]), float(rr[1]), float(rr[2]), float(rr[3]))
        sensor = dataclasses.replace(
            sensor, speed=dataclasses.replace(sensor.speed, radius_ratio=radii))
        sensor_d["radius_spread"] = round(float(rr.max() - rr.min()), 5)
    axle = str(rng.choice(["front", "front", "rear", "all"]))
    f_brake = float(rng.uniform(0.55, 0.7))
    slip_control = _slip_control(rng) if spec.abs_variety else SlipControl()
    variation = pr.RoadVariation(amplitude=0.2, tau_per_s=0.05, correlation_s=20.0)
    thetas = [pr.ThetaSpec(base, variation) for _ in WHEELS]
    fault: FaultTruth | None = None
    if kind == "jump-first":
        v0, knots, man, acc, fault, after_stop = _first_slip_trip(
            rng, params, float(base.values[0]), axle, f_brake, duration)
        dmax = 12.0
        if after_stop:
            style = "first-slip-after-stop"
        thetas[fault.wheel] = pr.ThetaSpec(base, variation,
                                           (pr.Jump(fault.onset_s, by=fault.magnitude),))
    elif kind == "limit":
        # one tire with 1/1.25-1/1.5 of the others' grip from the start (not a fault: it
        # never changes, and stays 0.5 inside the normal band), driven to 1.02-1.15
        # times its grip: it slips alone
        ratio = float(rng.uniform(1.25, 1.5))
        theta_weak = min(float(base.values[0]) * ratio, band_high - 0.5)
        v0, knots, man, acc, trip_fault, after_stop = _first_slip_trip(
            rng, params, theta_weak, axle, f_brake, duration, carry=(1.02, 1.15))
        dmax = 12.0
        if after_stop:
            style = "limit-after-stop"
        others = pr.PiecewiseLinear.constant(theta_weak / ratio)
        thetas = [pr.ThetaSpec(others, variation) for _ in WHEELS]
        thetas[trip_fault.wheel] = pr.ThetaSpec(pr.PiecewiseLinear.constant(theta_weak),
                                                variation)
    elif kind == "jump-limit":
        fault, thetas = _jump_at_limit(rng, params, base, variation, man, acc, duration,
                                          axle, f_brake)
    elif kind not in FREE_KINDS:
        wheel = int(rng.integers(4))
        inside = [(a, b) for a, b in man if a >= 8.0 and a < duration - 8.0]
        if inside and rng.random() < 0.85:
            a, b = inside[int(rng.integers(len(inside)))]
            t_ref = float(rng.uniform(a + 0.3, max(a + 0.4, min(b, a + 3.0))))
        else:
            t_ref = float(rng.uniform(8.0, duration - 8.0))
        t_ref = min(t_ref, duration - 6.0)
        theta_now = float(base(t_ref))
        if kind == "jump":
            up = rng.random() < 0.8
            mag = float(rng.uniform(0.5, 3.0))
            dtheta = mag if up else -mag
            if theta_now + dtheta > 5.8 or theta_now + dtheta < 0.3:
                dtheta = -dtheta
            if theta_now + dtheta > 5.8 or theta_now + dtheta < 0.3:
                dtheta = (5.8 if dtheta > 0 else 0.3) - theta_now
            thetas[wheel] = pr.ThetaSpec(base, variation, (pr.Jump(t_ref, by=dtheta),))
            fault = FaultTruth("jump", wheel, t_ref, dtheta, None)
        else:
            up = rng.random() < 0.8 or theta_now < 0.9
            rate = float(rng.uniform(0.2, 1.0))
            # t_ref is when theta should leave the band: start the drift before it
            if up:
                limit = float(rng.uniform(5.5, 6.0))
                onset = t_ref - (band_high - theta_now) / rate
            else:
                limit = 0.3
                onset = t_ref - (theta_now - band_low) / rate
                rate = -rate
            onset = max(1.0, onset)
            thetas[wheel] = pr.ThetaSpec(base, variation, (pr.Drift(onset, rate, limit),))
            fault = FaultTruth("shift", wheel, onset, rate, None)
    target = pr.PiecewiseLinear.from_knots(_clip_knots(knots, duration))
    if spec.road_nuisances and kind == "none":
        # from a stream of their own: the drive's other draws stay as they were
        bases, label = road_nuisances(
            np.random.default_rng([spec.seed, _KIND_CODE[kind], index, vehicle, 11]),
            base, target, duration, params.vehicle.wheelbase_m)
        thetas = [pr.ThetaSpec(b, variation) for b in bases]
        if label:
            road_name = f"{road_name}+{label}"
    driver = DriverSpec(
        target_speed_m_s=target,
        driven_axle=axle,  # type: ignore[arg-type]
        brake_front_share=f_brake,
        max_accel_m_s2=3.0,
        max_decel_m_s2=dmax,
    )
    path = None
    if turns:
        geo = np.random.default_rng([spec.seed, _KIND_CODE[kind], index, vehicle, 7])
        path = pr.PathSpec(turns, params.vehicle.track_m * float(geo.uniform(0.97, 1.03)),
                           params.vehicle.wheelbase_m * float(geo.uniform(0.97, 1.03)))
    case = PlantCase(
        params=params, duration_s=duration, v0_m_s=v0,
        theta=(thetas[0], thetas[1], thetas[2], thetas[3]),
        driver=driver, slip_control=slip_control, sensor=sensor,
        seed=int(rng.integers(2**31)), path=path,
    )
    if fault is not None:
        prof = compile_thetas([case])[0][fault.wheel]
        if min(prof.values) < THETA_FLOOR:
            # a fault towards more grip on a road that then gets grippier still would take
            # theta below 0 (not physical): flip the fault upwards
            fl = thetas[fault.wheel].faults[0]
            flipped: pr.Fault
            if isinstance(fl, pr.Jump):
                assert fl.by is not None
                flipped = pr.Jump(fl.at_s, by=abs(fl.by))
                fault = dataclasses.replace(fault, magnitude=abs(fault.magnitude))
            else:
                flipped = pr.Drift(fl.onset_s, abs(fl.rate_per_s),
                                   float(rng.uniform(5.5, 6.0)))
                fault = dataclasses.replace(fault, magnitude=abs(fault.magnitude))
            thetas[fault.wheel] = pr.ThetaSpec(base, variation, (flipped,))
            case = dataclasses.replace(case, theta=(thetas[0], thetas[1], thetas[2], thetas[3]))
            prof = compile_thetas([case])[0][fault.wheel]
        if fault.type == "shift":
            exit_t = pr.first_exit(prof, band_low, band_high)
            fault = dataclasses.replace(fault, leaves_band_s=exit_t)
    return DriveSpec(kind, index, style, road_name, sensor_d, case, fault, tuple(man), vehicle)


# ---------------------------------------------------------------------------
# Truth labelling
# ---------------------------------------------------------------------------


def _truth_slipping(drive: Drive, slip_min_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference speed (median wheel, each over its true speed factor in a curve)
    [rad/s] and, (k, 4) bool, each wheel slipping against its reference (the speed
    factor times it) by at least ``slip_min_m_s``, on the truth grid (the engine's
    test, with the curve the plant drove instead of the one the engine reads)."""
    r = drive.params.vehicle.wheel_radius_m
    om = np.asarray(drive.truth.omega_rad_s)
    k = np.asarray(drive.truth.speed_factor)
    ref = np.median(om / k, axis=1)
    return ref, np.abs(r * (ref[:, None] * k - om)) >= slip_min_m_s


def excited_alone(drive: Drive, slip_min_m_s: float, min_speed_m_s: float,
                  common_mode_wheels: int) -> np.ndarray:
    """(k, 4) bool on the truth grid: each wheel excited alone (module doc)."""
    ref, slipping = _truth_slipping(drive, slip_min_m_s)
    moving = drive.params.vehicle.wheel_radius_m * ref >= min_speed_m_s
    common = slipping.sum(axis=1) >= common_mode_wheels
    return slipping & moving[:, None] & ~common[:, None]


def outside_vehicle_events(drive: Drive, alone: np.ndarray, slip_min_m_s: float,
                           common_mode_wheels: int, hold_s: float) -> np.ndarray:
    """``alone`` where, in addition, fewer than ``common_mode_wheels`` wheels slipped
    within the last ``hold_s`` (the engine's vehicle-event hold, on the truth): the
    part of the excitation rule 1 is designed to judge. (k, 4) bool."""
    t = np.asarray(drive.truth.t_s)
    _, slipping = _truth_slipping(drive, slip_min_m_s)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    w = max(round(hold_s / dt), 0)
    cs = np.vstack([np.zeros((1, 4)), np.cumsum(slipping, axis=0)])
    lo = np.maximum(np.arange(1, t.size + 1) - (w + 1), 0)
    recent = (cs[1:] - cs[lo]) > 0  # slipped in the last w + 1 samples
    return alone & (recent.sum(axis=1) < common_mode_wheels)[:, None]


_PLACEMENT: dict[str, str] = {"jump": "random", "shift": "random", "jump-limit": "at-limit",
                              "jump-first": "first-slip"}


def identifiability(drive: Drive, fault: FaultTruth, slip_min_m_s: float, tau_per_s: float
                    ) -> dict[str, Any]:
    """What the faulty wheel proved about its grip before a jump's onset (module doc).

    ``carried_ratio_before``: the largest friction the wheel carried in the
    ``IDENT_PRE_S`` before the onset, ``max |mu_i|``, over the grip it has after the
    onset, ``mu_s / theta_after``. At 1.15 it carried 15 % more than the new tire can
    hold, so its next slip breaks away below what it carried moments before.
    ``last_read_before_s``: how long before the onset the wheel last slipped (any
    slip against the median wheel: every slip reads the grip); within
    ``(|dtheta| - IDENT_READ_MARGIN) / tau`` the road cannot have moved as far as the
    jump did. ``proved``: either holds.
    """
    tt = np.asarray(drive.truth.t_s)
    w = fault.wheel
    i_on = int(np.searchsorted(tt, fault.onset_s))
    th = np.asarray(drive.truth.theta)[:, w]
    theta_after = float(th[min(i_on + 2, th.size - 1)])
    mu = np.abs(np.asarray(drive.truth.mu)[:, w])
    pre = (tt >= fault.onset_s - IDENT_PRE_S) & (tt < fault.onset_s)
    carried = float(mu[pre].max()) if pre.any() else 0.0
    ratio = carried * theta_after / drive.params.tire.mu_s
    _, slipping = _truth_slipping(drive, slip_min_m_s)
    before = np.flatnonzero(slipping[:i_on, w])
    ago = float(fault.onset_s - tt[before[-1]]) if before.size else None
    read = ago is not None and ago <= (abs(fault.magnitude) - IDENT_READ_MARGIN) / tau_per_s
    return {
        "carried_ratio_before": round(ratio, 4),
        "last_read_before_s": None if ago is None else round(ago, 4),
        "proved": bool(ratio >= 1.0 + IDENT_CARRY_MARGIN or read),
    }


def _provable_note(shift: dict[str, Any]) -> str:
    """The target note on the shifts a reading could prove (``shift_provable``)."""
    n = shift.get("provable_unmasked", {}).get("drives", 0)
    if not n:
        return ""
    k = shift["provable_unmasked_detected_within_2s"]
    ci = shift["provable_unmasked_within_2s_ci95"]
    return (f"provable from one reading (excited alone beyond the band by the reading's "
            f"error): {k}/{n} within 2 s [95 % CI {ci[0] * 100:.1f}-{ci[1] * 100:.1f} %]")


def _beyond_error(theta: np.ndarray, cfg: Any, rules: Any, direction: float) -> np.ndarray:
    """(k, 4) bool: theta beyond the band by the grip reading's relative error
    ``rules.slide_error`` (above ``(1 + e) (theta_bar + dtheta_max)``, or below
    ``(theta_bar - dtheta_max) / (1 + e)`` for ``direction`` < 0): where one reading,
    exact to within e, proves the band left."""
    b = cfg.band
    e = max(float(rules.slide_error), 0.0)
    if direction >= 0:
        return np.asarray(theta > (1.0 + e) * (b.theta_bar + b.dtheta_max))
    return np.asarray(theta < (b.theta_bar - b.dtheta_max) / (1.0 + e))


#: bin width of the reading-error histograms, in ln(reading / truth)
READING_BIN = 0.01


def reading_errors(readings: Sequence[tuple[int, float, float]], t: np.ndarray,
                   theta: np.ndarray, reading_max: float) -> dict[str, Any]:
    """The breakaway test's grip readings of one drive against the plant's theta.

    ``readings``: ``(wheel, t, theta_read)`` as the engine read them (readings above
    ``reading_max``, no grip readings, are left out); ``t``, ``theta``: the truth
    (``theta[k, wheel]`` at ``t[k]``, interpolated). Returns sparse histograms
    (``{bin: count}``, bin ``floor(x / READING_BIN)``) of ``x = ln(theta_read /
    theta)``, one reading's error (``err``), and of the difference of the errors of
    consecutive readings of one wheel (``pair``): a step of less grip compares a
    reading with the one before, so two readings of one theta must lie within the
    ``(1 + e) / (1 - e)`` of ``rules.slide_error`` of each other."""
    err: dict[str, int] = {}
    pair: dict[str, int] = {}
    last: dict[int, float] = {}
    tt = np.asarray(t, dtype=float)
    th = np.asarray(theta, dtype=float)
    n = 0
    for w, tr, v in readings:
        if not (math.isfinite(v) and 0.0 < v <= reading_max):
            continue
        truth = float(np.interp(tr, tt, th[:, w]))
        if not truth > 0.0:
            continue
        x = math.log(v / truth)
        n += 1
        k = str(math.floor(x / READING_BIN))
        err[k] = err.get(k, 0) + 1
        if w in last:
            k = str(math.floor((x - last[w]) / READING_BIN))
            pair[k] = pair.get(k, 0) + 1
        last[w] = x
    return {"n": n, "err": err, "pair": pair}


def _hist_quantiles(hist: dict[str, int], qs: Sequence[float]) -> list[float | None]:
    """Quantiles ``qs`` (in %) of a sparse histogram of ln-ratios, as ratios less 1 (the
    upper edge of the bin that holds each)."""
    if not hist:
        return [None] * len(qs)
    keys = sorted(int(k) for k in hist)
    counts = np.array([hist[str(k)] for k in keys], dtype=float)
    cum = np.cumsum(counts) / counts.sum()
    out: list[float | None] = []
    for q in qs:
        j = min(int(np.searchsorted(cum, q / 100.0)), len(keys) - 1)
        out.append(round(math.expm1((keys[j] + 1) * READING_BIN), 4))
    return out


def _reading_stats(free: Sequence[dict[str, Any]], slide_error: float) -> dict[str, Any]:
    """The grip readings of the fault-free drives against the plant's theta: the
    measured error of one reading and of a pair (module doc of :func:`reading_errors`),
    with the ``e`` the pair's 99.9th percentile implies, against ``rules.slide_error``."""
    err: dict[str, int] = {}
    pair: dict[str, int] = {}
    n = 0
    for r in free:
        re = r.get("reading_error")
        if not re:
            continue
        n += re["n"]
        for src, dst in ((re["err"], err), (re["pair"], pair)):
            for k, c in src.items():
                dst[k] = dst.get(k, 0) + c
    qs = (0.1, 1.0, 50.0, 99.0, 99.9)
    pq = _hist_quantiles(pair, qs)
    hi = pq[-1]
    return {
        "readings": n,
        "quantiles_pct": list(qs),
        # theta_read / theta - 1, one reading
        "error": _hist_quantiles(err, qs),
        # (theta_read / theta) / (the wheel's reading before, likewise) - 1
        "pair": pq,
        "pair_max": _hist_quantiles(pair, (100.0,))[0],
        # (1 + e) / (1 - e) = the pair's 99.9th percentile
        "slide_error_implied": None if hi is None else round(hi / (2.0 + hi), 4),
        "slide_error": slide_error,
    }


def _excited_time(t: np.ndarray, alone: np.ndarray, wheel: int, t0: float, t1: float
                  ) -> tuple[float, float | None]:
    """Excited-alone time of ``wheel`` in [t0, t1] and the first excited instant."""
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    sel = (t >= t0) & (t <= t1)
    a = alone[sel, wheel]
    first = float(t[sel][a][0]) if a.any() else None
    return float(a.sum()) * dt, first


# ---------------------------------------------------------------------------
# Running drives (worker side)
# ---------------------------------------------------------------------------


@dataclass
class EvalContext:
    """What a worker needs: the config, the resolved gains, the matrix spec."""

    cfg: Any
    gains: Any
    spec: MatrixSpec


def state_shares(events: Sequence[dict[str, Any]], t_end: float) -> dict[str, dict[str, float]]:
    """Seconds per wheel in each state, from the replay's state changes (INIT at 0)."""
    out: dict[str, dict[str, float]] = {w: {} for w in WHEELS}
    cur: dict[str, tuple[str, float]] = {w: ("INIT", 0.0) for w in WHEELS}
    for ev in events:
        w = ev["wheel"]
        st, t0 = cur[w]
        t = float(ev["t"])
        out[w][st] = out[w].get(st, 0.0) + max(0.0, t - t0)
        cur[w] = (ev["state"], t)
    for w, (st, t0) in cur.items():
        out[w][st] = out[w].get(st, 0.0) + max(0.0, t_end - t0)
    return out


#: the learning cruise (``learning_cruise``): its duration [s] and speed [m/s]
LEARNING_CRUISE_S: Final = 300.0
LEARNING_CRUISE_M_S: Final = 25.0


def learning_cruise(engine: Any, d: DriveSpec, r_m: float) -> None:
    """Feed ``engine`` a straight cruise of drive ``d``'s car at LEARNING_CRUISE_M_S for
    LEARNING_CRUISE_S, as its speed sensors read it (the case's speed sensor model, its
    tires' rolling radii included; no torque), so that it learns the tires' rolling
    radii as on the road. The cruise's random stream is its own."""
    from tfdaemon.core.types import WheelInputs

    spec = dataclasses.replace(d.case.sensor.speed, failures=())  # (the drive's own)
    n = int(LEARNING_CRUISE_S / spec.period_s)
    t = spec.phase_s + spec.period_s * np.arange(n)
    omega = np.full((n, 4), LEARNING_CRUISE_M_S / r_m)
    rng = np.random.default_rng([d.case.seed, 9])
    samples, _ = measure_speed(spec, r_m, t, omega, rng)
    om = samples.omega_rad_s
    for k, tk in enumerate(samples.t_s.tolist()):
        row = om[k]
        engine.on_inputs(WheelInputs(tk, (float(row[0]), float(row[1]), float(row[2]),
                                          float(row[3])), (None, None, None, None)))


def run_drives(ctx: EvalContext, drives: Sequence[DriveSpec]) -> list[dict[str, Any]]:
    """Simulate a batch (same duration), replay each drive, score it against its truth."""
    from tfdaemon.app import build_engine
    from tfdaemon.calibrate import ResidualRecorder, replay_probed
    from tfdaemon.canio.codec import Codec
    from tfdaemon.replay import replay_log
    from tfdaemon.sim.drive import drive_frames

    cfg = ctx.cfg
    rp = cfg.rules
    faulty = drives[0].kind not in FREE_KINDS
    opts = IntegratorOptions(truth_rate_hz=100.0 if faulty else 10.0, rtol=PLANT_RTOL)
    t0 = time.perf_counter()
    sims = simulate_batch([d.case for d in drives], opts)
    sim_wall = time.perf_counter() - t0
    out = []
    for d, drive in zip(drives, sims, strict=True):
        engine, _ = build_engine(cfg, gains=ctx.gains)
        if ctx.spec.radii_learnt:
            learner, _ = build_engine(cfg, gains=ctx.gains)
            learning_cruise(learner, d, cfg.vehicle.wheel_radius_m)
            st = learner.export_state()
            engine.restore_state({"version": 1, "radius_learned_s": st["radius_learned_s"],
                                  "wheels": {w: {"radius_log": v["radius_log"]}
                                             for w, v in st["wheels"].items()}})
        codec = Codec.from_config(cfg)
        t1 = time.perf_counter()
        name = f"<{d.kind}-{d.index}>"
        rec = ResidualRecorder(60.0, cfg.band.theta_bar)
        if d.kind in FREE_KINDS:
            res = replay_probed(name, codec, engine, rec, channel=cfg.bus.channel,
                                frames=drive_frames(drive, cfg))
        else:
            assert d.fault is not None
            learned: list[float] = []
            res = replay_log(name, codec, engine, channel=cfg.bus.channel,
                             frames=_watch_learned(drive_frames(drive, cfg), engine,
                                                   d.fault.onset_s, d.fault.wheel, learned))
        replay_wall = time.perf_counter() - t1
        alarms = [
            {"t": ev["t"], "wheel": ev["wheel"], "rule": ev.get("rule", ev["state"])}
            for ev in res.events if ev["state"] in ("JUMP_FAULT", "SHIFT_FAULT")
        ]
        n_alarms = sum(v["jump"] + v["shift"] for v in res.summary["alarms"].values())
        row: dict[str, Any] = {
            "kind": d.kind,
            "index": d.index if d.kind != "none" else f"{d.index}.{d.vehicle}",
            "style": d.style, "road": d.road,
            "sensor": d.sensor, "duration_s": d.case.duration_s, "alarms": alarms,
            "alarms_raised": n_alarms,
            # of the jump alarms, those raised by the breakaway step, per wheel
            "step_alarms": {w: n for w, n in res.summary["breakaway_step_alarms"].items() if n},
            # of the shift alarms, those raised by the breakaway band, per wheel
            "band_alarms": {w: n for w, n in res.summary["breakaway_band_alarms"].items() if n},
            # of the jump alarms, those raised by the slide test, per wheel
            "slide_alarms": {w: n for w, n in res.summary["slide_alarms"].items() if n},
            "states_s": state_shares(res.events, d.case.duration_s),
            # wheel-speed plausibility on drives whose sensors are all good: SENSOR_FAULTs
            # entered and samples held as implausible (0 and 0: decisions as without it)
            "sensor_faults": sum(res.summary["sensor_faults"].values()),
            "sensor_held_samples": sum(res.summary["sensor_held_samples"].values()),
            "sim_wall_s": sim_wall / len(drives), "replay_wall_s": replay_wall,
        }
        if d.kind in FREE_KINDS:
            row["residual_peaks"] = rec.peaks()
            row["lone_slips_confirmed"] = res.summary["lone_slips"]["confirmed"]
            row["theta_dev_max"] = rec.theta_dev_max
            row["judged_samples"] = rec.judged
            # the slide test's healthy spread: its largest ratio per wheel
            row["slide_ratio_max"] = res.summary["slide_ratio_max"]
            # the grip readings against the plant's theta (the measured reading error)
            row["reading_error"] = reading_errors(
                rec.readings, np.asarray(drive.truth.t_s), np.asarray(drive.truth.theta),
                rp.breakaway_theta_max)
        else:
            f = d.fault
            assert f is not None
            alone = excited_alone(drive, rp.excitation_min_slip_m_s, rp.min_speed_m_s,
                                  rp.common_mode_wheels)
            tt = np.asarray(drive.truth.t_s)
            if f.type == "jump":
                t_ref: float | None = f.onset_s
                win = ctx.spec.jump_window_s
            else:
                t_ref = f.leaves_band_s
                win = ctx.spec.shift_window_s
            if t_ref is None:
                exc_s, first = 0.0, None
            else:
                exc_s, first = _excited_time(tt, alone, f.wheel, t_ref, t_ref + win)
            later_s, later_first = _excited_time(
                tt, alone, f.wheel, t_ref if t_ref is not None else f.onset_s, 1e9)
            held = outside_vehicle_events(drive, alone, rp.excitation_min_slip_m_s,
                                          rp.common_mode_wheels, rp.common_mode_hold_s)
            held_s = 0.0 if t_ref is None else _excited_time(
                tt, held, f.wheel, t_ref, t_ref + win)[0]
            th = np.asarray(drive.truth.theta)
            i_on = int(np.searchsorted(tt, f.onset_s))
            observable = t_ref is not None and exc_s >= ctx.spec.min_excited_s - 1e-9
            ident = identifiability(drive, f, rp.excitation_min_slip_m_s, cfg.band.tau_per_s)
            beyond_s = 0.0
            if f.type == "shift" and t_ref is not None:
                beyond_s = _excited_time(tt, alone & _beyond_error(th, cfg, rp, f.magnitude),
                                         f.wheel, t_ref, t_ref + win)[0]
            row["fault"] = {
                "type": f.type,
                "placement": _PLACEMENT[d.kind],
                "wheel": WHEELS[f.wheel], "onset_s": round(f.onset_s, 4),
                "magnitude": round(f.magnitude, 4),
                "leaves_band_s": None if f.leaves_band_s is None else round(f.leaves_band_s, 4),
                "theta_before": round(float(th[max(0, i_on - 2), f.wheel]), 4),
                "excited_s_in_window": round(exc_s, 4),
                "first_excited_s": None if first is None else round(first, 4),
                "observable": observable,
                # what the wheel proved about its grip before the onset (module doc): a
                # jump is identifiable when it is observable and either holds
                "carried_ratio_before": ident["carried_ratio_before"],
                "last_read_before_s": ident["last_read_before_s"],
                "identifiable": observable and (f.type == "shift" or ident["proved"]),
                # a shift: excited alone while theta was beyond the band by the grip
                # reading's error (the slide band's edge): provable from a reading
                "excited_beyond_error_s": round(beyond_s, 4),
                "shift_provable": f.type == "shift" and observable
                and beyond_s >= ctx.spec.min_excited_s - 1e-9,
                # observable and, for as long, outside vehicle events (no second wheel
                # slipped within rules.common_mode_hold_s): where rule 1 can judge
                "outside_vehicle_events": held_s >= ctx.spec.min_excited_s - 1e-9,
                # the engine's excited learning time of the wheel at the onset: rule 1 is
                # armed from rules.arm_learning_s on (an engine state, not a label)
                "learned_s_at_onset": round(learned[0], 4) if learned else None,
                "armed_at_onset": bool(learned) and learned[0] >= rp.arm_learning_s,
                "excited_later": later_s >= ctx.spec.min_excited_s - 1e-9,
                "first_excited_later_s": None if later_first is None else round(later_first, 4),
            }
            row["score"] = score_fault(row["fault"], alarms)
        out.append(row)
    return out


def _watch_learned(frames: Iterable[LogFrame], engine: Any, t_s: float, wheel: int,
                   out: list[float]) -> Iterator[LogFrame]:
    """Pass ``frames`` on; note the engine's ``learned_s`` of ``wheel`` when time reaches
    ``t_s`` (the replay has fed every earlier frame by then)."""
    for f in frames:
        if not out and f.t_s >= t_s:
            out.append(float(engine.learned_s[wheel]))
        yield f


def _run_job_in(ctx: EvalContext, job: tuple[Kind, int, int]) -> list[dict[str, Any]]:
    """One task of the matrix: a fault drive, or a batch of fault-free vehicles."""
    kind, index, vehicles = job
    params = ModelParams(tire=ctx.cfg.tire, vehicle=ctx.cfg.vehicle, name="config")
    b = ctx.cfg.band
    drives = [draw_drive(ctx.spec, params, b.theta_bar - b.dtheta_max,
                         b.theta_bar + b.dtheta_max, kind, index, v) for v in range(vehicles)]
    return run_drives(ctx, drives)


def score_fault(fault: dict[str, Any], alarms: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Detection, latency, wrong wheel and early alarm of one fault drive."""
    w = fault["wheel"]
    onset = fault["onset_s"]
    ref = onset if fault["type"] == "jump" else fault["leaves_band_s"]
    mine = sorted((a for a in alarms if a["wheel"] == w and a["t"] >= onset),
                  key=lambda a: a["t"])
    early = [a for a in alarms if a["t"] < onset]
    wrong = sorted({a["wheel"] for a in alarms if a["wheel"] != w and a["t"] >= onset})
    det = mine[0] if mine else None
    return {
        "detected": det is not None,
        "rule": det["rule"] if det else None,
        "latency_s": None if det is None or ref is None else round(det["t"] - ref, 4),
        "wrong_wheels": wrong,
        "early_alarm": bool(early),
        "early_alarms": len(early),
        # a latched alarm on the faulty wheel before the onset hides the fault
        "masked": any(a["wheel"] == w for a in early),
    }


# ---------------------------------------------------------------------------
# The whole matrix
# ---------------------------------------------------------------------------


def _jobs(spec: MatrixSpec) -> list[tuple[Kind, int, int]]:
    """(kind, index, vehicles): fault drives one by one, fault-free ones as fleets."""
    jobs: list[tuple[Kind, int, int]] = []
    for i in range(spec.jump_drives):
        jobs.append(("jump", i, 1))
    for i in range(spec.limit_jump_drives):
        jobs.append(("jump-limit", i, 1))
    for i in range(spec.first_slip_jump_drives):
        jobs.append(("jump-first", i, 1))
    for i in range(spec.limit_free_drives):
        jobs.append(("limit", i, 1))
    for i in range(spec.shift_drives):
        jobs.append(("shift", i, 1))
    n = spec.free_drives
    for b, s in enumerate(range(0, n, spec.batch)):
        jobs.append(("none", b, min(spec.batch, n - s)))
    return jobs


def run_matrix(cfg_path: Path, spec: MatrixSpec, *, jobs: int = 1,
               overrides: dict[str, Any] | None = None,
               progress: Callable[[int, int], None] | None = None,
               scheduler: str | None = None) -> dict[str, Any]:
    """Run the matrix in ``jobs`` worker processes, or on the Dask cluster of
    ``scheduler`` (:func:`tfdaemon.cluster.run_tasks`: one task per fault drive or
    batch of fault-free vehicles, the same rows wherever they ran); returns the report
    (JSON-able)."""
    from tfdaemon.app import resolve_gains, user_cache_dir
    from tfdaemon.cluster import run_tasks
    from tfdaemon.config import load_config

    wall0 = time.perf_counter()
    cfg = load_config(cfg_path, overrides=overrides)
    gains = resolve_gains(cfg, user_cache_dir())
    work = _jobs(spec)
    # the long fault-free batches first, so the pool's tail is short
    work.sort(key=lambda j: 0 if j[0] == "none" else 1)
    parts = run_tasks(_run_job_in, EvalContext(cfg, gains, spec), work, jobs=jobs,
                      scheduler=scheduler, name="evaluate", progress=progress)
    rows = [r for part in parts for r in part]
    wall = time.perf_counter() - wall0
    return build_report(rows, spec, cfg, gains, wall=wall, jobs=jobs, scheduler=scheduler)


def _pct(xs: Sequence[float], q: float) -> float | None:
    return round(float(np.percentile(np.asarray(xs), q)), 4) if xs else None


def _rate(n: int, d: int) -> float | None:
    return round(n / d, 4) if d else None


def _ci(k: int, n: int) -> list[float] | None:
    """The exact 95 % interval of k / n (Clopper-Pearson), or None without drives."""
    return [round(x, 4) for x in clopper_pearson(k, n)] if n else None


def _q_ci(xs: Sequence[float], q: float) -> list[float | None] | None:
    """The distribution-free 95 % interval of the q-quantile of xs."""
    if not xs:
        return None
    return [None if x is None else round(x, 4) for x in quantile_ci(xs, q)]


def _fault_stats(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    det = [r for r in rows if r["score"]["detected"]]
    lat = [r["score"]["latency_s"] for r in det if r["score"]["latency_s"] is not None]
    wrong = [r for r in rows if r["score"]["wrong_wheels"]]
    rules: dict[str, int] = {}
    for r in det:
        rules[r["score"]["rule"]] = rules.get(r["score"]["rule"], 0) + 1
    return {
        "drives": len(rows),
        "detected": len(det),
        "detection_rate": _rate(len(det), len(rows)),
        "detection_ci95": _ci(len(det), len(rows)),
        "latency_p50_s": _pct(lat, 50),
        "latency_p95_s": _pct(lat, 95),
        "latency_p95_ci95_s": _q_ci(lat, 0.95),
        "latency_max_s": round(max(lat), 4) if lat else None,
        "detected_within_0.5s": sum(1 for x in lat if x <= TARGET_JUMP_P95_S),
        "detected_within_2s": sum(1 for x in lat if x <= TARGET_SHIFT_LATENCY_S),
        "wrong_wheel_drives": len(wrong),
        "wrong_wheel_rate": _rate(len(wrong), len(rows)),
        "early_alarm_drives": sum(1 for r in rows if r["score"]["early_alarm"]),
        "masked_drives": sum(1 for r in rows if r["score"].get("masked")),
        "first_rule": rules,
    }


def build_report(rows: Sequence[dict[str, Any]], spec: MatrixSpec, cfg: Any, gains: Any, *,
                 wall: float, jobs: int, scheduler: str | None = None) -> dict[str, Any]:
    from tfdaemon.calibrate import CalibrationError, fit_threshold

    faults = [r for r in rows if r["kind"] not in FREE_KINDS]
    free = [r for r in rows if r["kind"] in FREE_KINDS]
    by_type: dict[str, Any] = {}
    for typ in ("jump", "shift"):
        fr = [r for r in faults if r["fault"]["type"] == typ
              and (typ == "jump" or r["fault"]["leaves_band_s"] is not None)]
        obs = [r for r in fr if r["fault"]["observable"]]
        unobs = [r for r in fr if not r["fault"]["observable"]]
        entry: dict[str, Any] = {
            "all": _fault_stats(fr),
            "observable": _fault_stats(obs),
            "unobservable": _fault_stats(unobs),
            "unobservable_excited_later": _fault_stats(
                [r for r in unobs if r["fault"]["excited_later"]]),
        }
        if typ == "jump":
            ident = [r for r in obs if r["fault"].get("identifiable")]
            ident_big = [r for r in ident
                         if abs(r["fault"]["magnitude"]) >= TARGET_JUMP_MIN_DTHETA]
            entry["identifiable"] = _fault_stats(ident)
            entry["identifiable_dtheta_ge_1.5"] = _fault_stats(ident_big)
            entry["identifiable_dtheta_ge_1.5_unmasked"] = _fault_stats(
                [r for r in ident_big if not r["score"]["masked"]])
            entry["excited_not_identifiable"] = _fault_stats(
                [r for r in obs if not r["fault"].get("identifiable")])
            big = [r for r in obs if abs(r["fault"]["magnitude"]) >= TARGET_JUMP_MIN_DTHETA]
            entry["observable_dtheta_ge_1.5"] = _fault_stats(big)
            entry["observable_dtheta_ge_1.5_unmasked"] = _fault_stats(
                [r for r in big if not r["score"]["masked"]])
            entry["observable_dtheta_ge_1.5_unmasked_armed"] = _fault_stats(
                [r for r in big if not r["score"]["masked"]
                 and r["fault"].get("armed_at_onset")])
            entry["observable_dtheta_ge_1.5_outside_events"] = _fault_stats(
                [r for r in big if r["fault"].get("outside_vehicle_events")])
            entry["observable_dtheta_lt_1.5"] = _fault_stats(
                [r for r in obs if abs(r["fault"]["magnitude"]) < TARGET_JUMP_MIN_DTHETA])
            entry["observable_downward"] = _fault_stats(
                [r for r in obs if r["fault"]["magnitude"] < 0])
            for pl in ("random", "at-limit", "first-slip"):
                entry[f"placed_{pl}"] = _fault_stats(
                    [r for r in fr if r["fault"].get("placement", "random") == pl])
                entry[f"placed_{pl}_observable"] = _fault_stats(
                    [r for r in obs if r["fault"].get("placement", "random") == pl])
        else:
            entry["observable_unmasked"] = _fault_stats(
                [r for r in obs if not r["score"]["masked"]])
            entry["never_left_band"] = sum(1 for r in faults if r["fault"]["type"] == "shift"
                                           and r["fault"]["leaves_band_s"] is None)
            within = [r for r in obs if r["score"]["detected"]
                      and (r["score"]["latency_s"] or 0.0) <= TARGET_SHIFT_LATENCY_S]
            entry["observable_detected_within_2s"] = len(within)
            entry["observable_unmasked_detected_within_2s"] = sum(
                1 for r in within if not r["score"]["masked"])
            entry["observable_unmasked_within_2s_ci95"] = _ci(
                entry["observable_unmasked_detected_within_2s"],
                entry["observable_unmasked"]["drives"])
            prov = [r for r in obs if r["fault"].get("shift_provable")
                    and not r["score"]["masked"]]
            entry["provable_unmasked"] = _fault_stats(prov)
            prov_ids = {id(r) for r in prov}
            entry["provable_unmasked_detected_within_2s"] = sum(
                1 for r in within if id(r) in prov_ids)
            entry["provable_unmasked_within_2s_ci95"] = _ci(
                entry["provable_unmasked_detected_within_2s"], len(prov))
        by_type[typ] = entry

    hours = sum(r["duration_s"] for r in free) / 3600.0
    n_fa = sum(r["alarms_raised"] for r in free)
    fa_drives = [r for r in free if r["alarms_raised"]]
    far = round(n_fa / hours * 1000.0, 3) if hours else None
    far_ci = [round(x * 1000.0, 3) for x in poisson_rate(n_fa, hours)] if hours else None
    judged = sum(r.get("judged_samples", 0) for r in free)
    # UNOBSERVABLE share by style (fault-free drives)
    unobs_share: dict[str, Any] = {}
    for style in STYLES:
        rs = [r for r in free if r["style"] == style]
        if not rs:
            continue
        tot = sum(r["duration_s"] for r in rs)
        unobs_share[style] = {
            "hours": round(tot / 3600.0, 3),
            **{w: round(sum(r["states_s"][w].get("UNOBSERVABLE", 0.0) for r in rs) / tot, 4)
               for w in WHEELS},
        }
    # thresholds
    peaks: list[float] = []
    for r in free:
        peaks.extend(r.get("residual_peaks", []))
    thr_cfg = cfg.rules.residual_threshold_rad_s
    calibrated: dict[str, Any]
    try:
        fit = fit_threshold(peaks, hours=hours, target_per_1000h=1.0, block_s=60.0)
        calibrated = fit.as_dict()
    except CalibrationError as err:
        calibrated = {"error": str(err)}
    judged_max = max(peaks) if peaks else None
    thresholds = {
        "theory_rad_s": round(gains.theory_threshold_rad_s, 4),
        "dbar": round(gains.dbar, 6),
        "configured_rad_s": thr_cfg if isinstance(thr_cfg, str) else round(float(thr_cfg), 4),
        "fault_free_judged_residual_max_rad_s": None if judged_max is None
        else round(judged_max, 4),
        "fault_free_judged_samples": sum(r.get("judged_samples", 0) for r in free),
        "calibrated_from_this_run": calibrated,
        "theta_dev_max_judged": round(max((r.get("theta_dev_max") or 0.0) for r in free), 4)
        if free else None,
        "dtheta_max": cfg.band.dtheta_max,
    }
    wrong_total = sum(1 for r in faults if r["score"]["wrong_wheels"])
    early_total = sum(1 for r in faults if r["score"]["early_alarm"])
    targets = _targets(by_type, n_fa, hours, wrong_total, len(faults), early_total)
    sim_wall = sum(r["sim_wall_s"] for r in rows)
    replay_wall = sum(r["replay_wall_s"] for r in rows)
    sim_s = sum(r["duration_s"] for r in rows)
    return {
        "matrix": {**dataclasses.asdict(spec), "free_drives": len(free),
                   "fault_drives": len(faults),
                   "seed_role": "tuning" if spec.seed in TUNING_SEEDS else "fresh"},
        "config": str(cfg.source),
        "run": {"wall_s": round(wall, 1), "jobs": jobs, "scheduler": scheduler,
                "simulated_hours": round(sim_s / 3600.0, 3),
                "cpu_sim_s": round(sim_wall, 1), "cpu_replay_s": round(replay_wall, 1),
                "replay_x_realtime": round(sim_s / replay_wall, 1) if replay_wall else None,
                "cpus": os.cpu_count()},
        "faults": by_type,
        "false_alarms": {
            "fault_free_hours": round(hours, 3), "drives": len(free),
            "alarms": n_fa, "drives_with_alarm": len(fa_drives),
            "per_1000h": far,
            "per_1000h_ci95": far_ci,
            # what rule 1 judged on them (samples of 10 ms): a detector that judges nothing
            # raises nothing
            "rule1_judged_samples": judged,
            "rule1_judged_s": round(judged * 0.01, 2),
            "examples": [{"kind": r["kind"], "index": r["index"], "style": r["style"],
                          "road": r["road"], "alarms": r["alarms"]} for r in fa_drives[:10]],
        },
        "at_limit": _at_limit_stats(free),
        "grip_readings": _reading_stats(free, float(cfg.rules.slide_error)),
        # every simulated sensor is good: a SENSOR_FAULT is a false one, and a held sample
        # is one the rules did not judge because a slip looked like a broken sensor
        "sensor_plausibility": {
            kind: {"sensor_faults": sum(r.get("sensor_faults", 0) for r in rs),
                   "held_samples": sum(r.get("sensor_held_samples", 0) for r in rs),
                   "drives_with_held": sum(1 for r in rs if r.get("sensor_held_samples"))}
            for kind, rs in (("fault_free", free), ("fault", faults))},
        "wrong_wheel": {"fault_drives": len(faults), "drives_with_wrong_wheel": wrong_total},
        "unobservable_share": unobs_share,
        "thresholds": thresholds,
        "targets": targets,
        "drives": list(faults),
        "free_drives": list(free),
    }


def _at_limit_stats(free: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The healthy wheels at their limit (the ``limit`` drives): how many lone slips were
    confirmed, and the slide test's largest ratio (sliding reading over the aged
    rolling bound) per drive, with its quantiles: the reading's measured healthy spread
    that ``rules.slide_error`` must exceed. The other fault-free drives' ratios beside."""
    out: dict[str, Any] = {}
    for name, rows in (("limit", [r for r in free if r["kind"] == "limit"]),
                       ("other_fault_free", [r for r in free if r["kind"] != "limit"])):
        ratios = sorted(max(r.get("slide_ratio_max", {}).values(), default=0.0) for r in rows)
        read = [x for x in ratios if x > 0.0]
        out[name] = {
            "drives": len(rows),
            "alarms": sum(r["alarms_raised"] for r in rows),
            "lone_slips_confirmed": sum(r.get("lone_slips_confirmed", 0) for r in rows),
            "drives_read": len(read),
            "slide_ratio_max": round(read[-1], 4) if read else None,
            "slide_ratio_p50": _pct(read, 50),
            "slide_ratio_p99": _pct(read, 99),
        }
    return out


def rescore(rep: dict[str, Any], cfg: Any, gains: Any) -> dict[str, Any]:
    """The report again from the drive rows of an earlier report (scoring changes)."""
    rows = [dict(r) for r in rep["drives"]] + [dict(r) for r in rep["free_drives"]]
    for r in rows:
        if r["kind"] not in FREE_KINDS:
            r["score"] = score_fault(r["fault"], r["alarms"])
    m = {k: v for k, v in rep["matrix"].items()
         if k not in ("free_drives", "fault_drives", "seed_role")}
    return build_report(rows, MatrixSpec(**m), cfg, gains, wall=rep["run"]["wall_s"],
                        jobs=rep["run"]["jobs"], scheduler=rep["run"].get("scheduler"))


def _targets(by_type: dict[str, Any], n_fa: int, hours: float, wrong: int, n_faults: int,
             early: int) -> list[dict[str, Any]]:
    """The targets of issue 19, each judged with its sample size and interval.

    On faults not hidden by a false alarm latched on their wheel before the onset (the
    false alarms are their own target); the masked ones are in the note.
    """
    j = by_type["jump"]["identifiable_dtheta_ge_1.5_unmasked"]
    j_masked = by_type["jump"]["identifiable_dtheta_ge_1.5"]["masked_drives"]
    j_exc = by_type["jump"]["excited_not_identifiable"]
    s = by_type["shift"]["observable_unmasked"]
    s_masked = by_type["shift"]["observable"]["masked_drives"]
    s_within = by_type["shift"]["observable_unmasked_detected_within_2s"]
    out = []

    def add(name: str, value: Any, goal: str, ok: bool | None, note: str = "") -> None:
        out.append({"target": name, "measured": value, "goal": goal,
                    "result": "n/a" if ok is None else ("PASS" if ok else "FAIL"),
                    "note": note})

    def ci_s(ci: list[float] | None) -> str:
        return "" if ci is None else f" [95 % CI {ci[0] * 100:.1f}-{ci[1] * 100:.1f} %]"

    n = j["drives"]
    ok = None
    if n:
        ok = (j["detected"] / n >= TARGET_DETECTION
              and j["detection_ci95"][0] >= TARGET_DETECTION_LOWER)
    add("jump |dtheta|>=1.5 identifiable: detection",
        f"{j['detected']}/{n}{ci_s(j['detection_ci95'])}",
        ">= 99 %, lower bound >= 98 %", ok,
        ((f"{j_masked} more masked by a false alarm latched before the onset; "
          if j_masked else "")
         + f"excited but not identifiable: {j_exc['detected']} of {j_exc['drives']} detected")
        if n else "no identifiable jump of that size in the matrix")
    p95ci = j["latency_p95_ci95_s"]
    add("jump |dtheta|>=1.5 identifiable: p95 latency", j["latency_p95_s"], "<= 0.5 s",
        None if j["latency_p95_s"] is None else j["latency_p95_s"] <= TARGET_JUMP_P95_S,
        "" if not p95ci else f"95 % CI {_f(p95ci[0])}-{_f(p95ci[1])} s")
    ns = s["drives"]
    s_ci = by_type["shift"].get("observable_unmasked_within_2s_ci95")
    add("shift (observable): detected within 2 s of leaving the band",
        f"{s_within}/{ns}{ci_s(s_ci)}", ">= 95 %",
        None if not ns else s_within / ns >= TARGET_SHIFT_DETECTION,
        (f"{s_masked} more masked by a false alarm latched before the onset; "
         if s_masked else "") + _provable_note(by_type["shift"]))
    fa_ci = poisson_rate(n_fa, hours) if hours else None
    add("false alarms in fault-free hours", f"{n_fa} in {hours:.1f} h", "0 in 200 h",
        n_fa == 0 and hours >= TARGET_FREE_HOURS if n_fa == 0 else False,
        ("" if hours >= TARGET_FREE_HOURS or n_fa else
         f"only {hours:.1f} h simulated: run --hours 200; ")
        + ("" if fa_ci is None else f"95 % upper bound {fa_ci[1] * 1000:.3g} per 1000 h"))
    add("wrong-wheel alarms", f"{wrong}/{n_faults} fault drives", "0",
        None if not n_faults else wrong == 0,
        "" if n_faults else "no fault drive in the matrix")
    add("pre-onset alarms", f"{early}/{n_faults} fault drives", "0",
        None if not n_faults else early == 0,
        "" if n_faults else "no fault drive in the matrix")
    return out


# ---------------------------------------------------------------------------
# The table
# ---------------------------------------------------------------------------


def format_report(rep: dict[str, Any]) -> str:
    lines: list[str] = []
    m, run = rep["matrix"], rep["run"]
    lines.append(
        f"matrix: seed {m['seed']}, {m['jump_drives']} + {m['limit_jump_drives']} (at the "
        f"limit) + {m.get('first_slip_jump_drives', 0)} (first slip) jump + "
        f"{m['shift_drives']} shift drives "
        f"of {m['fault_drive_s']:g} s, {m['free_drives']} fault-free drives of "
        f"{m['free_drive_s']:g} s ({rep['false_alarms']['fault_free_hours']:.2f} h); "
        f"{run['simulated_hours']:.2f} simulated h in {run['wall_s']:.0f} s wall "
        + (f"on the Dask cluster {run['scheduler']}" if run.get("scheduler")
           else f"with -j {run['jobs']}")
        + f" (replay {run['replay_x_realtime']}x real time per process)")
    if m.get("seed_role") == "tuning":
        lines.append(f"seed {m['seed']} is a tuning seed (looked at while the detector was "
                     "changed): quote fresh seeds, not this run")
    lines.append("")
    hdr = (f"{'fault':7} {'subset':34} {'drives':>6} {'detect':>8} {'95 % CI':>13} {'p50 s':>7} "
           f"{'p95 s':>7} {'wrong wheel':>11} {'pre-onset FA':>12} {'masked':>6}  first rule")
    lines.append(hdr)
    lines.append("-" * len(hdr))
    for typ in ("jump", "shift"):
        e = rep["faults"][typ]
        subsets = ["all", "observable"]
        if typ == "jump":
            subsets += ["identifiable", "identifiable_dtheta_ge_1.5",
                        "identifiable_dtheta_ge_1.5_unmasked", "excited_not_identifiable",
                        "observable_dtheta_ge_1.5", "observable_dtheta_ge_1.5_unmasked",
                        "observable_dtheta_ge_1.5_unmasked_armed",
                        "observable_dtheta_ge_1.5_outside_events",
                        "observable_dtheta_lt_1.5", "observable_downward", "placed_random",
                        "placed_random_observable", "placed_at-limit",
                        "placed_at-limit_observable", "placed_first-slip",
                        "placed_first-slip_observable"]
        else:
            subsets += ["observable_unmasked", "provable_unmasked"]
        subsets += ["unobservable", "unobservable_excited_later"]
        for sub in subsets:
            st = e[sub]
            ci = st.get("detection_ci95")
            ci_s = "-" if not ci else f"{ci[0] * 100:.1f}-{ci[1] * 100:.1f}%"
            lines.append(
                f"{typ:7} {sub:34} {st['drives']:6d} {_pc(st['detection_rate']):>8} {ci_s:>13} "
                f"{_f(st['latency_p50_s']):>7} {_f(st['latency_p95_s']):>7} "
                f"{_pc(st['wrong_wheel_rate']):>11} {st['early_alarm_drives']:12d} "
                f"{st['masked_drives']:6d}  "
                + ", ".join(f"{k} {v}" for k, v in sorted(st["first_rule"].items())))
    fa = rep["false_alarms"]
    lines.append("")
    lines.append(f"false alarms: {fa['alarms']} in {fa['fault_free_hours']:.2f} fault-free h "
                 f"({fa['drives_with_alarm']} of {fa['drives']} drives) = "
                 f"{_f(fa['per_1000h'])} per 1000 h"
                 + ("" if not fa.get("per_1000h_ci95") else
                    f" (95 % CI {_f(fa['per_1000h_ci95'][0])}-{_f(fa['per_1000h_ci95'][1])})")
                 + f"; rule 1 judged {fa.get('rule1_judged_s', 0):g} s of them")
    al = rep.get("at_limit", {})
    for name, label in (("limit", "healthy wheels at their limit (limit drives)"),
                        ("other_fault_free", "other fault-free drives")):
        st = al.get(name)
        if st and st["drives"]:
            lines.append(f"slide test, {label}: {st['lone_slips_confirmed']} lone slips "
                         f"confirmed in {st['drives']} drives, {st['alarms']} alarms; "
                         f"largest sliding reading / rolling bound per drive: max "
                         f"{_f(st['slide_ratio_max'])}, p99 {_f(st['slide_ratio_p99'])}, "
                         f"p50 {_f(st['slide_ratio_p50'])} ({st['drives_read']} drives read)")
    gr = rep.get("grip_readings")
    if gr and gr["readings"]:
        def pcs(xs: list[float | None]) -> str:
            return " / ".join("-" if x is None else f"{x * 100:+.1f}" for x in xs)
        q = "/".join(f"{x:g}" for x in gr["quantiles_pct"])
        lines.append(f"grip readings of the fault-free drives against the plant's theta "
                     f"({gr['readings']} readings), at {q} %: one reading "
                     f"{pcs(gr['error'])} %, two of one wheel {pcs(gr['pair'])} % (max "
                     f"{pcs([gr['pair_max']])} %): slide_error {gr['slide_error']:g}, "
                     f"the pair's 99.9 % implies {_f(gr['slide_error_implied'])}")
    sp = rep.get("sensor_plausibility")
    if sp:
        lines.append("wheel-speed plausibility (every simulated sensor is good): "
                     + "; ".join(f"{k.replace('_', '-')} drives {v['sensor_faults']} "
                                 f"SENSOR_FAULT, {v['held_samples']} samples held in "
                                 f"{v['drives_with_held']} drives" for k, v in sp.items()))
    for ex in fa["examples"]:
        lines.append(f"  drive {ex.get('kind', 'none')}-{ex['index']} "
                     f"({ex['style']}, {ex['road']}): "
                     + ", ".join(f"{a['wheel']} {a['rule']} at {a['t']:.2f} s"
                                 for a in ex["alarms"]))
    lines.append("")
    lines.append("UNOBSERVABLE share of time (fault-free drives):")
    lines.append(f"  {'style':8} {'hours':>7} " + " ".join(f"{w:>6}" for w in WHEELS))
    for style, u in rep["unobservable_share"].items():
        lines.append(f"  {style:8} {u['hours']:7.2f} "
                     + " ".join(f"{u[w] * 100:5.1f}%" for w in WHEELS))
    th = rep["thresholds"]
    lines.append("")
    cal = th["calibrated_from_this_run"]
    cal_s = (f"{cal['threshold_rad_s']:.3g} rad/s (POT fit, 1 per 1000 h)"
             if "threshold_rad_s" in cal else f"not fitted: {cal.get('error')}")
    lines.append(
        f"rule-1 threshold: theory (2/r) dbar = {th['theory_rad_s']:.3g} rad/s "
        f"(dbar {th['dbar']:.4g}); configured {th['configured_rad_s']}; "
        f"calibrated on these fault-free drives {cal_s}; largest judged residual "
        f"{_f(th['fault_free_judged_residual_max_rad_s'])} rad/s over "
        f"{th['fault_free_judged_samples']} judged samples")
    lines.append(f"rule 2: largest |theta_hat - theta_bar| judged on fault-free drives "
                 f"{_f(th['theta_dev_max_judged'])} (dtheta_max {th['dtheta_max']})")
    lines.append("")
    lines.append("targets (default config):")
    for t in rep["targets"]:
        lines.append(f"  {t['result']:5} {t['target']:58} {t['measured']!s:>16} "
                     f"(goal {t['goal']})" + (f"  -- {t['note']}" if t["note"] else ""))
    return "\n".join(lines)


def _pc(x: float | None) -> str:
    return "-" if x is None else f"{x * 100:.1f}%"


def _f(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


__all__ = [
    "DriveSpec",
    "EvalContext",
    "FaultTruth",
    "MatrixSpec",
    "draw_drive",
    "excited_alone",
    "format_report",
    "run_drives",
    "run_matrix",
    "score_fault",
    "state_shares",
]
