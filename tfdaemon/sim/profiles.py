"""Time profiles for the plant simulator: torques, target speeds and theta.

Everything compiles to one representation, :class:`PiecewiseLinear`: sorted
``(t, value)`` knots, linear in between, held constant outside the first/last
knot. Two knots at the same time make a step (the first is the left limit, the
second the right limit); evaluation is right-continuous.

Builders:

* :func:`segments` -- named segments ``hold`` / ``ramp`` / ``pulse`` / ``step``
  appended one after the other.
* :func:`road_profile` -- road surfaces (dry 1, wet 2.5, snow 4, or a number)
  with linear transitions at a bounded rate.
* :class:`ThetaSpec` -- a base profile, an optional bounded road variation
  :class:`RoadVariation` (``|theta_dot| <= tau``, ``|variation| <= amplitude``)
  and faults (:class:`Jump`, :class:`Drift`); :meth:`ThetaSpec.compile` gives
  the theta(t) the plant uses.
* :class:`PathSpec` -- the road's curves (:class:`Turn`: curvature ramps, holds and
  ramps back); :meth:`PathSpec.speed_factors` gives each wheel's ground speed over the
  vehicle's, ``k_i(t)``, the plant uses (:func:`wheel_speed_factors`: the kinematics).

Pure numpy; no I/O. Time is in seconds everywhere.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: theta for the road surfaces named in the paper (Section 2), normal tire pressure.
SURFACE_THETA: dict[str, float] = {"dry": 1.0, "wet": 2.5, "snow": 4.0}


class ProfileError(ValueError):
    """A profile is malformed (the message says which part)."""


@dataclass(frozen=True)
class PiecewiseLinear:
    """A piecewise-linear signal given by knots.

    Attributes:
        t_s: knot times [s], non-decreasing; a time may appear at most twice (a step).
        values: knot values (same length as ``t_s``).
    """

    t_s: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.t_s) != len(self.values):
            raise ProfileError(
                f"{len(self.t_s)} knot times but {len(self.values)} values"
            )
        if len(self.t_s) == 0:
            raise ProfileError("a profile needs at least one knot")
        for i, (t, v) in enumerate(zip(self.t_s, self.values, strict=True)):
            if not (math.isfinite(t) and math.isfinite(v)):
                raise ProfileError(f"knot {i} is not finite: ({t!r}, {v!r})")
        for i in range(1, len(self.t_s)):
            if self.t_s[i] < self.t_s[i - 1]:
                raise ProfileError(
                    f"knot times must not decrease: knot {i} at t={self.t_s[i]!r} "
                    f"after t={self.t_s[i - 1]!r}"
                )
            if i >= 2 and self.t_s[i] == self.t_s[i - 1] == self.t_s[i - 2]:
                raise ProfileError(f"more than two knots at t={self.t_s[i]!r}")

    # -- construction ---------------------------------------------------
    @staticmethod
    def constant(value: float) -> PiecewiseLinear:
        return PiecewiseLinear((0.0,), (float(value),))

    @staticmethod
    def from_knots(knots: Iterable[Sequence[float]]) -> PiecewiseLinear:
        ts: list[float] = []
        vs: list[float] = []
        for k in knots:
            if len(k) != 2:
                raise ProfileError(f"a knot is [t, value], got {list(k)!r}")
            ts.append(float(k[0]))
            vs.append(float(k[1]))
        return PiecewiseLinear(tuple(ts), tuple(vs))

    # -- evaluation -----------------------------------------------------
    @property
    def knot_times(self) -> FloatArray:
        return np.asarray(self.t_s, dtype=float)

    def breakpoints(self) -> FloatArray:
        """The distinct knot times (where the slope may change or the value jump)."""
        return np.unique(self.knot_times)

    def __call__(self, t_s: npt.ArrayLike) -> FloatArray:
        """Right-continuous value at ``t_s`` (any shape)."""
        return self._eval(np.asarray(t_s, dtype=float), side="right")

    def left(self, t_s: npt.ArrayLike) -> FloatArray:
        """Left limit at ``t_s`` (differs from the value only at steps)."""
        return self._eval(np.asarray(t_s, dtype=float), side="left")

    def _eval(self, t: FloatArray, side: str) -> FloatArray:
        tk = self.knot_times
        vk = np.asarray(self.values, dtype=float)
        n = tk.size
        if n == 1:
            return np.full(t.shape, vk[0])
        if side == "right":
            i = np.searchsorted(tk, t, side="right") - 1
        else:
            i = np.searchsorted(tk, t, side="left") - 1
        i = np.clip(i, 0, n - 2)
        t0, t1 = tk[i], tk[i + 1]
        v0, v1 = vk[i], vk[i + 1]
        dt = t1 - t0
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = np.where(dt > 0, (t - t0) / np.where(dt > 0, dt, 1.0), 1.0)
        out = v0 + np.clip(frac, 0.0, 1.0) * (v1 - v0)
        # outside the knots the value is held
        out = np.where(t < tk[0], vk[0], out)
        out = np.where(t >= tk[-1], vk[-1], out)
        if side == "left":
            out = np.where(t <= tk[0], vk[0], out)
            last_left = vk[-2] if tk[-1] == tk[-2] else vk[-1]
            out = np.where(t == tk[-1], last_left, out)
        return np.asarray(out, dtype=float)

    def max_abs_slope(self) -> float:
        """The largest |d value / dt| over the linear pieces (steps excluded)."""
        tk = self.knot_times
        vk = np.asarray(self.values, dtype=float)
        dt = np.diff(tk)
        dv = np.diff(vk)
        ok = dt > 0
        if not ok.any():
            return 0.0
        return float(np.max(np.abs(dv[ok] / dt[ok])))

    def steps(self) -> list[tuple[float, float, float]]:
        """The discontinuities as (t, left value, right value)."""
        out = []
        for i in range(1, len(self.t_s)):
            if self.t_s[i] == self.t_s[i - 1] and self.values[i] != self.values[i - 1]:
                out.append((self.t_s[i], self.values[i - 1], self.values[i]))
        return out

    def __add__(self, other: PiecewiseLinear) -> PiecewiseLinear:
        return add(self, other)

    def shifted(self, offset: float) -> PiecewiseLinear:
        return PiecewiseLinear(self.t_s, tuple(v + offset for v in self.values))

    def scaled(self, factor: float) -> PiecewiseLinear:
        return PiecewiseLinear(self.t_s, tuple(v * factor for v in self.values))


def add(*profiles: PiecewiseLinear) -> PiecewiseLinear:
    """The exact sum of piecewise-linear profiles (knots at the union of their knots)."""
    if not profiles:
        raise ProfileError("nothing to add")
    times = np.unique(np.concatenate([p.knot_times for p in profiles]))
    left = np.zeros(times.size)
    right = np.zeros(times.size)
    for p in profiles:
        left += p.left(times)
        right += p(times)
    ts: list[float] = []
    vs: list[float] = []
    for t, lv, rv in zip(times.tolist(), left.tolist(), right.tolist(), strict=True):
        if lv != rv and ts:  # a step (a step at the very first knot is just its value)
            ts.append(t)
            vs.append(lv)
        ts.append(t)
        vs.append(rv)
    return PiecewiseLinear(tuple(ts), tuple(vs))


# ---------------------------------------------------------------------------
# Named segments
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Hold:
    """Hold ``value`` (or the current value) for ``duration_s``."""

    duration_s: float
    value: float | None = None


@dataclass(frozen=True)
class Ramp:
    """Ramp linearly from the current value to ``to`` over ``duration_s``."""

    to: float
    duration_s: float


@dataclass(frozen=True)
class Step:
    """Jump to ``to`` at the current time (a discontinuity)."""

    to: float


@dataclass(frozen=True)
class Pulse:
    """A trapezoidal pulse: rise to ``value`` in ``rise_s``, hold ``width_s``, fall back
    to the level before the pulse in ``fall_s``, then wait ``gap_s``; ``repeat`` times.
    """

    value: float
    width_s: float
    rise_s: float = 0.0
    fall_s: float = 0.0
    gap_s: float = 0.0
    repeat: int = 1


Segment = Hold | Ramp | Step | Pulse


def segments(start_value: float, items: Sequence[Segment], t0_s: float = 0.0) -> PiecewiseLinear:
    """Build a profile from consecutive named segments, starting at ``t0_s``."""
    ts = [float(t0_s)]
    vs = [float(start_value)]

    def put(t: float, v: float) -> None:
        ts.append(t)
        vs.append(v)

    for k, seg in enumerate(items):
        t, cur = ts[-1], vs[-1]
        if isinstance(seg, Hold):
            _nonneg(seg.duration_s, f"segment {k} (hold) duration_s")
            if seg.value is not None and seg.value != cur:
                put(t, float(seg.value))
            put(t + seg.duration_s, vs[-1])
        elif isinstance(seg, Ramp):
            _nonneg(seg.duration_s, f"segment {k} (ramp) duration_s")
            if seg.duration_s == 0:
                put(t, float(seg.to))
            else:
                put(t + seg.duration_s, float(seg.to))
        elif isinstance(seg, Step):
            put(t, float(seg.to))
        elif isinstance(seg, Pulse):
            for name in ("width_s", "rise_s", "fall_s", "gap_s"):
                _nonneg(getattr(seg, name), f"segment {k} (pulse) {name}")
            if seg.repeat < 1:
                raise ProfileError(f"segment {k} (pulse) repeat must be >= 1, got {seg.repeat}")
            base = cur
            for _ in range(seg.repeat):
                t = ts[-1]
                t += seg.rise_s
                put(t, float(seg.value))
                t += seg.width_s
                put(t, float(seg.value))
                t += seg.fall_s
                put(t, base)
                if seg.gap_s > 0:
                    t += seg.gap_s
                    put(t, base)
        else:  # pragma: no cover - typing guards this
            raise ProfileError(f"segment {k}: unknown segment {seg!r}")
    # drop zero-length duplicates that are not steps (same t, same value)
    out_t: list[float] = []
    out_v: list[float] = []
    for t, v in zip(ts, vs, strict=True):
        if out_t and out_t[-1] == t and out_v[-1] == v:
            continue
        if len(out_t) >= 2 and out_t[-1] == t and out_t[-2] == t:
            out_v[-1] = v  # collapse a triple knot: keep the outermost values
            continue
        out_t.append(t)
        out_v.append(v)
    return PiecewiseLinear(tuple(out_t), tuple(out_v))


def _nonneg(v: float, what: str) -> None:
    if not (math.isfinite(v) and v >= 0):
        raise ProfileError(f"{what} must be >= 0, got {v!r}")


# ---------------------------------------------------------------------------
# Road surfaces
# ---------------------------------------------------------------------------


def surface_theta(surface: str | float) -> float:
    """theta of a named surface (dry, wet, snow) or a number."""
    if isinstance(surface, str):
        try:
            return SURFACE_THETA[surface]
        except KeyError:
            raise ProfileError(
                f"unknown surface {surface!r}; known: {', '.join(SURFACE_THETA)} or a number"
            ) from None
    v = float(surface)
    if not (math.isfinite(v) and v > 0):
        raise ProfileError(f"theta must be > 0, got {surface!r}")
    return v


def road_profile(
    pieces: Sequence[tuple[float, str | float]], transition_rate_per_s: float
) -> PiecewiseLinear:
    """theta for a sequence of road surfaces.

    Args:
        pieces: ``(from_s, surface)`` in time order; the first ``from_s`` is the start.
            At each later ``from_s`` theta starts to move linearly to the new surface's
            value at ``transition_rate_per_s`` (so dry -> wet at 0.1/s takes 15 s).
        transition_rate_per_s: |theta_dot| during a transition (> 0).
    """
    if not pieces:
        raise ProfileError("a road needs at least one surface")
    if not (math.isfinite(transition_rate_per_s) and transition_rate_per_s > 0):
        raise ProfileError(f"transition rate must be > 0, got {transition_rate_per_s!r}")
    ts = [float(pieces[0][0])]
    vs = [surface_theta(pieces[0][1])]
    for k, (t_from, surf) in enumerate(pieces[1:], start=1):
        target = surface_theta(surf)
        if t_from < ts[-1]:
            raise ProfileError(
                f"surface {k} starts at t={t_from!r}, before the previous transition ends "
                f"(t={ts[-1]!r})"
            )
        cur = vs[-1]
        ts.append(float(t_from))
        vs.append(cur)
        ts.append(float(t_from) + abs(target - cur) / transition_rate_per_s)
        vs.append(target)
    return segments_cleanup(ts, vs)


def segments_cleanup(ts: list[float], vs: list[float]) -> PiecewiseLinear:
    out_t: list[float] = []
    out_v: list[float] = []
    for t, v in zip(ts, vs, strict=True):
        if out_t and out_t[-1] == t and out_v[-1] == v:
            continue
        out_t.append(t)
        out_v.append(v)
    return PiecewiseLinear(tuple(out_t), tuple(out_v))


# ---------------------------------------------------------------------------
# theta: base + bounded variation + faults
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RoadVariation:
    """Bounded, band-limited random road variation added to theta.

    The variation is piecewise linear with knots every ``knot_spacing_s``. It follows
    a seeded, smooth random target (an AR(1) process with correlation time
    ``correlation_s`` and standard deviation ``amplitude / 2.5``, clipped to
    ``+-amplitude``) with its slope clipped to ``+-tau_per_s``. By construction
    ``|theta_dot| <= tau_per_s`` and ``|variation| <= amplitude``, exactly.

    Attributes:
        amplitude: bound on |variation| [-].
        tau_per_s: bound on |d variation / dt| [1/s] (the paper's tau).
        correlation_s: correlation time of the random target [s].
        knot_spacing_s: knot spacing [s].
    """

    amplitude: float
    tau_per_s: float
    correlation_s: float = 20.0
    knot_spacing_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "tau_per_s", "correlation_s", "knot_spacing_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ProfileError(f"{name} must be > 0, got {v!r}")

    def generate(self, duration_s: float, rng: np.random.Generator) -> PiecewiseLinear:
        n = max(2, math.ceil(duration_s / self.knot_spacing_s) + 1)
        dt = self.knot_spacing_s
        rho = math.exp(-dt / self.correlation_s)
        sd = self.amplitude / 2.5
        noise = rng.standard_normal(n)
        target = np.empty(n)
        target[0] = sd * noise[0]
        c = math.sqrt(1.0 - rho * rho)
        for k in range(1, n):
            target[k] = rho * target[k - 1] + c * sd * noise[k]
        np.clip(target, -self.amplitude, self.amplitude, out=target)
        x = np.empty(n)
        x[0] = 0.0  # start on the base value
        step = self.tau_per_s * dt
        for k in range(1, n):
            x[k] = x[k - 1] + min(step, max(-step, target[k] - x[k - 1]))
        t = np.arange(n) * dt
        return PiecewiseLinear(tuple(t.tolist()), tuple(x.tolist()))


@dataclass(frozen=True)
class Jump:
    """theta jumps at ``at_s``: to the absolute value ``to``, or by ``by``."""

    at_s: float
    to: float | None = None
    by: float | None = None

    def __post_init__(self) -> None:
        if (self.to is None) == (self.by is None):
            raise ProfileError("a jump needs exactly one of 'to' and 'by'")


@dataclass(frozen=True)
class Drift:
    """theta drifts at ``rate_per_s`` from ``onset_s`` until it reaches ``limit``
    (absolute theta; None: drift to the end)."""

    onset_s: float
    rate_per_s: float
    limit: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_per_s) and self.rate_per_s != 0):
            raise ProfileError(f"drift rate_per_s must be non-zero, got {self.rate_per_s!r}")


Fault = Jump | Drift


@dataclass(frozen=True)
class ThetaSpec:
    """How theta of one wheel evolves.

    Attributes:
        base: the nominal theta (constant or road profile).
        variation: optional bounded road variation (seeded at compile time).
        faults: jumps and drifts applied in order, each an offset that starts at its
            onset (``to`` / ``limit`` are absolute, resolved against the theta the
            earlier parts give at the onset).
    """

    base: PiecewiseLinear
    variation: RoadVariation | None = None
    faults: tuple[Fault, ...] = field(default_factory=tuple)

    @staticmethod
    def constant(theta: float) -> ThetaSpec:
        return ThetaSpec(PiecewiseLinear.constant(theta))

    def compile(self, duration_s: float, rng: np.random.Generator | None = None) -> PiecewiseLinear:
        """The theta(t) profile (the variation needs ``rng``)."""
        prof = self.base
        if self.variation is not None:
            if rng is None:
                raise ProfileError("a road variation needs a random generator")
            prof = add(prof, self.variation.generate(duration_s, rng))
        for k, f in enumerate(self.faults):
            if isinstance(f, Jump):
                now = float(prof(f.at_s))
                if f.to is not None:
                    delta = f.to - now
                else:
                    assert f.by is not None
                    delta = f.by
                if f.at_s > 0:
                    off = PiecewiseLinear((0.0, f.at_s, f.at_s), (0.0, 0.0, delta))
                else:
                    off = PiecewiseLinear.constant(delta)
                prof = add(prof, off)
            else:
                now = float(prof(f.onset_s))
                end = duration_s
                if f.limit is not None:
                    if (f.limit - now) * f.rate_per_s <= 0:
                        raise ProfileError(
                            f"fault {k} (drift): limit {f.limit!r} is not in the direction of "
                            f"rate {f.rate_per_s!r} from theta={now:.4g} at onset"
                        )
                    end = f.onset_s + (f.limit - now) / f.rate_per_s
                knots_t = [min(0.0, f.onset_s), f.onset_s, end]
                knots_v = [0.0, 0.0, f.rate_per_s * (end - f.onset_s)]
                prof = add(prof, segments_cleanup(knots_t, knots_v))
        return prof


def first_exit(
    prof: PiecewiseLinear, low: float, high: float, after_s: float = 0.0
) -> float | None:
    """The first time >= ``after_s`` at which ``prof`` goes outside [low, high] (None: never)."""
    v_after = float(prof(after_s))
    if v_after > high or v_after < low:
        return after_s
    pts = [(after_s, v_after)] + [
        (t, v) for t, v in zip(prof.t_s, prof.values, strict=True) if t > after_s
    ]
    for (t0, v0), (t1, v1) in itertools.pairwise(pts):
        for bound, out in ((high, v1 > high), (low, v1 < low)):
            if out:
                if t1 == t0:
                    return float(t0)
                return float(t0 + (bound - v0) / (v1 - v0) * (t1 - t0))
    return None


# ---------------------------------------------------------------------------
# The path: curves and the wheels' speed factors
# ---------------------------------------------------------------------------

#: The tightest turn radius of the rear axle centre's path [m]: a passenger car at full
#: lock puts its rear axle centre on about 4 m, and the inner rear wheel needs
#: ``radius_m > track_m / 2`` to roll forward at all.
MIN_TURN_RADIUS_M = 3.0

#: The largest error of the piecewise-linear speed factors against the exact formula
#: (:meth:`PathSpec.speed_factors`); the ramps are subdivided for half of it.
SPEED_FACTOR_TOL = 1e-5


def wheel_speed_factors(
    kappa_per_m: npt.ArrayLike, track_m: float, wheelbase_m: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The exact speed factors ``(k_FL, k_FR, k_RL, k_RR)`` at curvature ``kappa_per_m``.

    Ackermann kinematics without slip angles: the car turns about a point on its rear
    axle line, ``v`` is the speed of the rear axle centre, and with
    ``u = kappa track / 2`` (> 0 turning left: the left wheels are inner)::

        k_RL = 1 - u,   k_RR = 1 + u,
        k_FL = sqrt((1 - u)^2 + (kappa L)^2),   k_FR = sqrt((1 + u)^2 + (kappa L)^2).

    A free-rolling wheel ``i`` has the ground speed ``k_i v``. Any array shape.
    """
    kap = np.asarray(kappa_per_m, dtype=float)
    u = kap * (0.5 * track_m)
    y2 = (kap * wheelbase_m) ** 2
    lo = 1.0 - u
    hi = 1.0 + u
    return (np.sqrt(lo * lo + y2), np.sqrt(hi * hi + y2), lo, hi)


@dataclass(frozen=True)
class Turn:
    """One curve of the path.

    The curvature of the rear axle centre's path ramps linearly from 0 to
    ``+-1 / radius_m`` over ``ramp_s`` from ``at_s`` (a clothoid entry), holds, and
    ramps back to 0 over ``ramp_s`` ending at ``at_s + duration_s``. Left turns have a
    positive curvature.

    Attributes:
        at_s: when the curvature starts to build [s].
        duration_s: the whole turn, both ramps included [s] (>= 2 ramp_s).
        radius_m: the radius of the rear axle centre's path while the curvature holds
            [m] (>= :data:`MIN_TURN_RADIUS_M`).
        direction: ``left`` or ``right``.
        ramp_s: the time the curvature takes to build up and to go back to 0 [s] (> 0).
    """

    at_s: float
    duration_s: float
    radius_m: float
    direction: Literal["left", "right"]
    ramp_s: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.at_s) and self.at_s >= 0):
            raise ProfileError(f"at_s must be >= 0, got {self.at_s!r}")
        if not (math.isfinite(self.ramp_s) and self.ramp_s > 0):
            raise ProfileError(f"ramp_s must be > 0, got {self.ramp_s!r}")
        if not (math.isfinite(self.duration_s) and self.duration_s >= 2 * self.ramp_s):
            raise ProfileError(
                f"duration_s must be >= 2 ramp_s = {2 * self.ramp_s:g} (a ramp in and a "
                f"ramp out), got {self.duration_s!r}"
            )
        if not (math.isfinite(self.radius_m) and self.radius_m >= MIN_TURN_RADIUS_M):
            raise ProfileError(
                f"radius_m must be >= {MIN_TURN_RADIUS_M:g} m, got {self.radius_m!r}"
            )
        if self.direction not in ("left", "right"):
            raise ProfileError(f"direction must be left or right, got {self.direction!r}")

    @property
    def curvature_per_m(self) -> float:
        """The held curvature [1/m] (> 0 left)."""
        return (1.0 if self.direction == "left" else -1.0) / self.radius_m

    @property
    def end_s(self) -> float:
        return self.at_s + self.duration_s


def turn_problem(turn: Turn, previous: Turn | None, track_m: float) -> str | None:
    """What is wrong with ``turn`` after ``previous`` (None: the first) on a car of track
    ``track_m`` in a :class:`PathSpec`; None if nothing."""
    if turn.radius_m <= 0.5 * track_m:
        return (f"radius_m {turn.radius_m:g} m is not larger than half the track "
                f"(track_m / 2 = {0.5 * track_m:g} m): the inner rear wheel would not roll "
                "forward")
    if previous is not None and turn.at_s < previous.end_s:
        return (f"starts at {turn.at_s:g} s, before the previous turn ends (at_s + duration_s "
                f"= {previous.end_s:g} s); turns must be in time order and must not overlap")
    return None


@dataclass(frozen=True)
class PathSpec:
    """The path of a drive: straight road with :class:`Turn` curves.

    The plant uses it through the wheels' speed factors ``k_i(t)``
    (:func:`wheel_speed_factors`): wheel ``i`` rolls free at ``r omega_i = k_i v``.

    Attributes:
        turns: the curves, in time order, not overlapping (one may start where the
            previous one ends).
        track_m: the distance between the wheels of an axle [m].
        wheelbase_m: the distance between the axles [m].
    """

    turns: tuple[Turn, ...] = ()
    track_m: float = 1.55
    wheelbase_m: float = 2.7

    def __post_init__(self) -> None:
        if not isinstance(self.turns, (tuple, list)):
            raise ProfileError(f"turns must be a tuple of Turn, got {self.turns!r}")
        object.__setattr__(self, "turns", tuple(self.turns))
        for name in ("track_m", "wheelbase_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ProfileError(f"{name} must be > 0, got {v!r}")
        for i, tr in enumerate(self.turns):
            if not isinstance(tr, Turn):
                raise ProfileError(f"turns[{i}] must be a Turn, got {tr!r}")
            problem = turn_problem(tr, self.turns[i - 1] if i else None, self.track_m)
            if problem is not None:
                raise ProfileError(f"turns[{i}]: {problem}")

    def _knots(self, duration_s: float) -> list[tuple[float, float, bool]]:
        """Curvature knots ``(t, kappa, a ramp follows)`` of the turns that start before
        ``duration_s`` (a turn running past it is kept whole)."""
        out: list[tuple[float, float, bool]] = [(0.0, 0.0, False)]
        for tr in self.turns:
            if tr.at_s >= duration_s:
                break
            kap = tr.curvature_per_m
            t_in = tr.at_s + tr.ramp_s
            t_out = max(t_in, tr.end_s - tr.ramp_s)  # no inversion by rounding at 2 ramp_s
            for t, k, ramp in ((tr.at_s, 0.0, True), (t_in, kap, False), (t_out, kap, True),
                               (tr.end_s, 0.0, False)):
                if out[-1][0] == t and out[-1][1] == k:
                    out[-1] = (t, k, ramp or out[-1][2])  # one knot (a hold of 0 s)
                else:
                    out.append((t, k, ramp))
        return out

    def curvature(self, duration_s: float) -> PiecewiseLinear:
        """The curvature of the rear axle centre's path [1/m] (> 0 left), exact on
        ``[0, duration_s]``."""
        kn = self._knots(duration_s)
        return PiecewiseLinear(tuple(t for t, _, _ in kn), tuple(k for _, k, _ in kn))

    def speed_factors(
        self, duration_s: float
    ) -> tuple[PiecewiseLinear, PiecewiseLinear, PiecewiseLinear, PiecewiseLinear]:
        """``k_i(t)`` for FL, FR, RL, RR on ``[0, duration_s]`` (:func:`wheel_speed_factors`).

        The rear factors are linear in the curvature, so exact with the curvature's
        knots. The front ones are not (``sqrt``): on each ramp they are sampled at ``n``
        equal time steps, ``n`` from the interpolation error bound
        ``max |k''| dkappa^2 / (8 n^2) <= SPEED_FACTOR_TOL / 2`` (``dkappa`` the ramp's
        curvature change, ``k'' = L^2 / Q^(3/2)`` with ``Q`` the radicand, at its
        smallest on the ramp), so each piecewise-linear front factor differs from the
        exact formula by less than ``SPEED_FACTOR_TOL`` (1e-5) everywhere.
        """
        kn = self._knots(duration_s)
        b, L = self.track_m, self.wheelbase_m
        tol = 0.5 * SPEED_FACTOR_TOL
        t_rear = tuple(t for t, _, _ in kn)
        _, _, k_rl, k_rr = wheel_speed_factors([k for _, k, _ in kn], b, L)
        front: list[PiecewiseLinear] = []
        for wheel, a in ((0, 0.5 * b), (1, -0.5 * b)):  # FL (inner turning left), FR
            ts: list[float] = []
            kaps: list[float] = []
            for j, (t, k, ramp) in enumerate(kn):
                ts.append(t)
                kaps.append(k)
                if not ramp or j + 1 == len(kn):
                    continue
                t1, k1 = kn[j + 1][0], kn[j + 1][1]
                lo, hi = min(k, k1), max(k, k1)
                # the radicand Q = (1 - a kappa)^2 + (L kappa)^2 is smallest at a / (a^2 + L^2)
                kq = min(hi, max(lo, a / (a * a + L * L)))
                d2 = L * L / ((1.0 - a * kq) ** 2 + (L * kq) ** 2) ** 1.5
                n = max(1, math.ceil(math.sqrt(d2 / (8.0 * tol)) * (hi - lo)))
                for m in range(1, n):
                    s = m / n
                    ts.append(t + s * (t1 - t))
                    kaps.append(k + s * (k1 - k))
            kf = wheel_speed_factors(kaps, b, L)[wheel]
            front.append(PiecewiseLinear(tuple(ts), tuple(kf.tolist())))
        return (front[0], front[1], PiecewiseLinear(t_rear, tuple(k_rl.tolist())),
                PiecewiseLinear(t_rear, tuple(k_rr.tolist())))
