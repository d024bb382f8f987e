r"""The plant simulator: the "truth" the observer is tested against.

This is deliberately separate code from the observer (which works in the
x-coordinates of eq. (9) with its own discretisation): it integrates the
physical states of a four-wheel vehicle directly.

Physics (eqs. 1-5, sign conventions of ``paper-notes.md``)
-----------------------------------------------------------
State: vehicle speed ``v`` [m/s], per wheel ``omega_i`` [rad/s] and bristle
deflection ``z_i`` [m], wheels in the order FL, FR, RL, RR::

    vr_i    = k_i(t) v - r omega_i                  (> 0 braking)
    zdot_i  = -vr_i - theta_i(t) sigma0 |vr_i| / g(vr_i) z_i
    mu_i    = sigma0 z_i + sigma1 zdot_i - sigma2 vr_i,     F_i = mu_i Fn,  Fn = m g / 4
    m vdot  = sum_i k_i(t) F_i - sigma_v m g v
    J omega_i_dot = -r F_i - T_i          (T_i brake torque: > 0 brakes, < 0 drives)

On a straight road every speed factor ``k_i`` is 1 and with four equal wheels this is
eq. (4)-(5): ``m vdot = 4F - sigma_v m g v``.

Curves (:class:`~tfdaemon.sim.profiles.PathSpec`, ``PlantCase.path``): ``v`` is the
speed of the rear axle centre along its path, and in a curve of curvature ``kappa``
(> 0 left) wheel ``i``'s ground speed is ``k_i v`` by Ackermann kinematics without
slip angles (the car turns about a point on its rear axle line; ``u = kappa track/2``)::

    k_RL = 1 - u,   k_RR = 1 + u,   k_FL,FR = sqrt((1 -+ u)^2 + (kappa wheelbase)^2)

so a free-rolling wheel turns at ``omega_i = k_i v / r`` (the initial free rolling
too) and the slip the tire sees is ``vr_i`` above. Wheel ``i``'s force acts along its
heading and does work at its ground speed ``k_i v``; with the body's kinetic energy
taken as ``m v^2 / 2`` (yaw inertia neglected) that gives the ``m vdot`` line. The
``k_i(t)`` are piecewise linear in time (exact for the rear wheels, within 1e-5 of the
formula for the front ones; see :meth:`~tfdaemon.sim.profiles.PathSpec.speed_factors`),
knots of the input like theta's. Not modelled: lateral load transfer (every wheel
still carries ``m g / 4``), lateral tire forces and combined slip (the cornering force
takes no share of the friction), steering dynamics (the curvature is prescribed), and
the body's yaw inertia and side slip. The ABS/TCS slip is ``vr_i / (k_i v)``, the
wheel's slip against its own ground speed. ``Truth.speed_factor`` records the ``k_i``.

Physical limits (documented choices):

* No reverse. A wheel never turns backwards: at ``omega_i = 0`` with a net torque
  that would reverse it, the wheel is *locked* -- the brake acts as a friction
  element and supplies exactly the holding torque ``-r F_i`` (<= the commanded
  ``T_i``), so ``omega_i_dot = 0``. It unlocks as soon as the net torque turns it
  forward. The commanded torque is still what the torque "sensor" reports (as an
  ECU that knows brake pressure would), so while a wheel is locked eq. (5) with the
  reported torque does not hold: avoid locking the wheels you test (use
  :class:`SlipControl`).
* The vehicle stops at ``v = 0``: a force that would push it backwards is held
  (parked). The bristle deflection present at that moment stays (``vr = 0``).
* Not a limit but worth knowing: LuGre with a constant ``sigma1`` is not passive.
  When a wheel breaks away from the stuck state its bristle deflection relaxes at
  ``theta sigma0 |vr| / g`` (hundreds per second) and ``sigma1 zdot`` makes ``|mu|``
  spike to about 3 for a few milliseconds, briefly pushing a braked car forward
  (millimetres per second). That is eqs. (1)-(2) as written, not the integrator.

Integrator
----------
ROS2, the two-stage L-stable Rosenbrock (W-)method of Verwer, Spee, Blom and
Hundsdorfer (SIAM J. Sci. Comput. 20, 1999), second order for any Jacobian
approximation, with the exact analytic Jacobian of the 9 states per vehicle. The
Jacobian has an arrow structure (the wheels only couple through ``v``), so the
linear systems are solved in closed form (2x2 per wheel plus a Schur complement
for ``v``), vectorised over the wheels and a batch of vehicles (leading axis).
L-stability handles the stiff modes (the passenger car's eigenvalue near
-1790 1/s and the bristle decay ``theta sigma0 |vr| / g`` that reaches 1e4 1/s
when a wheel slides) at any step; an embedded first-order solution gives a local
error estimate and the step adapts between ``h_min_s`` and ``h_max_s``. Steps stop
exactly at every input knot (torque/theta/speed-factor kinks and steps) and
controller tick. The speed factors also enter with their time derivative (ROS2 in
its non-autonomous form), so a wheel following its moving ground speed on a
curvature ramp costs no small steps (the notes above :class:`_Kernel`). Dense output
(cubic Hermite from states and derivatives at the step ends) gives the state at the
exact sensor sampling instants and on the truth grid.

An L-stable method also damps *unstable* modes when ``h * rate >> 1`` (it would
keep a wheel stuck whose friction limit has dropped below the demand), so the step
is also kept below ``growth_step`` over the largest local growth rate of a wheel's
(z, omega) block.

Why not a fixed 0.1 ms step: an hour is 36e6 such steps, and numpy's per-call
overhead (~0.3 us per operation, ~100 operations per step) makes that hours of CPU.
The adaptive scheme takes small steps only in transients. Two engines run the same
numerics: ``python`` (plain floats, one vehicle: about 5x faster than numpy there)
and ``numpy`` (vectorised over a batch of vehicles). ``tests/sim/test_plant.py``
checks the result against ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-9) with a
documented tolerance, and the two engines against each other.

Inputs
------
Per-wheel torque profiles (:class:`~tfdaemon.sim.profiles.PiecewiseLinear`), or a
:class:`DriverSpec` (PI speed controller), optionally through :class:`SlipControl`
(a simple ABS/TCS). Controllers run at a fixed period; the applied torque ramps
linearly to each new command over one period (actuator with one period of delay),
so it stays continuous. theta per wheel from :class:`~tfdaemon.sim.profiles.ThetaSpec`;
the road's curves from :class:`~tfdaemon.sim.profiles.PathSpec` (optional).

Sensors (separate from the physics)
-----------------------------------
:class:`SpeedSensorSpec` / :class:`TorqueSensorSpec`: the value is the true
quantity at the sampling instant ``phase + k period``; the reported timestamp is
that instant plus ``latency_s`` plus gaussian jitter (std ``jitter_s``, clipped to
+-period/4 so frames keep their order); frames are dropped with ``drop_prob``;
gaussian noise is added; values are quantised (wheel speed on its circumferential
speed in km/h, as the DBC's 0.01 km/h signal; torque in N m). Wheel speed is
unsigned (clamped at 0). Each tire's effective rolling radius may differ from the
nominal ``r`` (``SpeedSensorSpec.radius_ratio``: tire-to-tire spread, wear, a
space-saver): a wheel rolling on ``r_i`` at the plant wheel's ground speed and slip
turns at ``omega r / r_i``, which is what the sensor reports. (Exact for the
kinematics; the wheel's own dynamics keep ``r``, an error of ``r_i / r`` in its
torque lever and ``(r / r_i)^2`` in its inertia, 1-2 % for a 1 % spread.)
A :class:`SensorFailure` makes a wheel's signal read 0 or
freeze for a while. Everything is seeded (``numpy.random.SeedSequence``
children for road, speed and torque sensors), so a seed reproduces a drive.

Nothing here does I/O.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from tfdaemon.core.params import GRAVITY_M_S2, ModelParams
from tfdaemon.core.types import WHEELS, WheelInputs
from tfdaemon.sim.profiles import PathSpec, PiecewiseLinear, ThetaSpec

FloatArray = npt.NDArray[np.float64]

_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)  # ROS2
_MIN_NUMPY_BATCH = 6  # below this many vehicles "auto" runs them one by one in plain floats
_ONES4 = np.ones(4)
_KMH_PER_M_S = 3.6

Axle = Literal["front", "rear", "all"]


# ---------------------------------------------------------------------------
# Specifications
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DriverSpec:
    """A PI speed controller ("driver") that follows a target speed.

    Every ``period_s`` it computes an acceleration demand
    ``a = kp e + ki integral(e) + a_ff`` (``e = v_target - v``, true speed;
    ``a_ff = dv_target/dt + sigma_v g v_target`` if ``feedforward``), clips it to
    ``[-max_decel, max_accel]`` (with conditional integration against wind-up) and
    turns it into wheel torques: total ``(m r + 4 J / r) a``; driving goes to the
    driven axle (split equally), braking is split front/rear by ``brake_front_share``.
    """

    target_speed_m_s: PiecewiseLinear
    kp_per_s: float = 1.0
    ki_per_s2: float = 0.1
    driven_axle: Axle = "front"
    brake_front_share: float = 0.6
    max_accel_m_s2: float = 3.0
    max_decel_m_s2: float = 9.0
    feedforward: bool = True

    def __post_init__(self) -> None:
        if self.driven_axle not in ("front", "rear", "all"):
            raise ValueError(f"driven_axle must be front, rear or all, got {self.driven_axle!r}")
        if not 0.0 <= self.brake_front_share <= 1.0:
            raise ValueError(f"brake_front_share must be in [0, 1], got {self.brake_front_share!r}")
        for name in ("kp_per_s", "ki_per_s2", "max_accel_m_s2", "max_decel_m_s2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")


@dataclass(frozen=True)
class SlipControl:
    """A simple per-wheel ABS (braking) / TCS (driving) modulator.

    Slip ``lambda = vr / (k v)``, against the wheel's own ground speed ``k v`` in a
    curve (active above ``min_speed_m_s`` of ``v``). In the direction of the
    commanded torque: slip above ``slip_release`` releases torque at
    ``release_rate_nm_s``; after a release the torque is held while slip is above
    ``slip_reapply`` and re-applied at ``apply_rate_nm_s`` below it, until it is back
    at the command. Without slip the command passes unchanged.
    """

    slip_release: float = 0.12
    slip_reapply: float = 0.04
    release_rate_nm_s: float = 20000.0
    apply_rate_nm_s: float = 5000.0
    min_speed_m_s: float = 2.0

    def __post_init__(self) -> None:
        if not 0 < self.slip_reapply < self.slip_release < 1:
            raise ValueError(
                "need 0 < slip_reapply < slip_release < 1, got "
                f"{self.slip_reapply!r}, {self.slip_release!r}"
            )
        for name in ("release_rate_nm_s", "apply_rate_nm_s", "min_speed_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")


@dataclass(frozen=True)
class SensorFailure:
    """A broken wheel-speed signal (for tfdaemon's SENSOR_FAULT): from ``from_s`` until
    ``to_s`` (None: the end), wheel ``wheel`` (0..3, FL FR RL RR) reads 0 (``zero``: a
    broken sensor or harness) or repeats the value it read at ``from_s`` (``frozen``: a
    gateway sending a stale value). The physics is untouched."""

    wheel: int
    from_s: float
    to_s: float | None = None
    mode: Literal["zero", "frozen"] = "zero"

    def __post_init__(self) -> None:
        if self.wheel not in range(4):
            raise ValueError(f"wheel must be 0..3, got {self.wheel!r}")
        if not (math.isfinite(self.from_s) and self.from_s >= 0):
            raise ValueError(f"from_s must be >= 0, got {self.from_s!r}")
        if self.to_s is not None and not (math.isfinite(self.to_s) and self.to_s > self.from_s):
            raise ValueError(f"to_s must be after from_s, got {self.to_s!r}")
        if self.mode not in ("zero", "frozen"):
            raise ValueError(f"mode must be zero or frozen, got {self.mode!r}")


@dataclass(frozen=True)
class SpeedSensorSpec:
    """Wheel-speed sensor/frame model (see the module docstring)."""

    period_s: float = 0.01
    phase_s: float = 0.0
    jitter_s: float = 0.0003
    latency_s: float = 0.0
    drop_prob: float = 0.0
    noise_rad_s: float = 0.0
    resolution_km_h: float = 0.01
    max_km_h: float | None = None
    failures: tuple[SensorFailure, ...] = ()
    radius_ratio: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        _check_sensor(self.period_s, self.phase_s, self.jitter_s, self.latency_s, self.drop_prob)
        if not (math.isfinite(self.noise_rad_s) and self.noise_rad_s >= 0):
            raise ValueError(f"noise_rad_s must be >= 0, got {self.noise_rad_s!r}")
        rr = self.radius_ratio
        if len(rr) != 4 or not all(math.isfinite(x) and 0.9 <= x <= 1.1 for x in rr):
            raise ValueError(f"radius_ratio must be 4 values in [0.9, 1.1], got {rr!r}")
        if not (math.isfinite(self.resolution_km_h) and self.resolution_km_h >= 0):
            raise ValueError(f"resolution_km_h must be >= 0, got {self.resolution_km_h!r}")


@dataclass(frozen=True)
class TorqueSensorSpec:
    """Brake/drive torque signal model (see the module docstring)."""

    period_s: float = 0.01
    phase_s: float = 0.0
    jitter_s: float = 0.0003
    latency_s: float = 0.0
    drop_prob: float = 0.0
    noise_nm: float = 0.0
    resolution_nm: float = 1.0

    def __post_init__(self) -> None:
        _check_sensor(self.period_s, self.phase_s, self.jitter_s, self.latency_s, self.drop_prob)
        if not (math.isfinite(self.noise_nm) and self.noise_nm >= 0):
            raise ValueError(f"noise_nm must be >= 0, got {self.noise_nm!r}")
        if not (math.isfinite(self.resolution_nm) and self.resolution_nm >= 0):
            raise ValueError(f"resolution_nm must be >= 0, got {self.resolution_nm!r}")


def _check_sensor(period: float, phase: float, jitter: float, latency: float, drop: float) -> None:
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period_s must be > 0, got {period!r}")
    if not (math.isfinite(phase) and phase >= 0):
        raise ValueError(f"phase_s must be >= 0, got {phase!r}")
    if not (math.isfinite(jitter) and jitter >= 0):
        raise ValueError(f"jitter_s must be >= 0, got {jitter!r}")
    if not math.isfinite(latency):
        raise ValueError(f"latency_s must be finite, got {latency!r}")
    if not 0.0 <= drop < 1.0:
        raise ValueError(f"drop_prob must be in [0, 1), got {drop!r}")


@dataclass(frozen=True)
class SensorSpec:
    speed: SpeedSensorSpec = field(default_factory=SpeedSensorSpec)
    torque: TorqueSensorSpec = field(default_factory=TorqueSensorSpec)


@dataclass(frozen=True)
class IntegratorOptions:
    """Integrator and output settings.

    Attributes:
        rtol: relative tolerance of the local error test.
        atol_z_m, atol_omega_rad_s, atol_v_m_s: absolute tolerances per state.
        h_max_s, h_min_s, h_init_s: step bounds [s].
        truth_rate_hz: rate of the decimated truth record.
        control_period_s: period of the slip controller (and of the driver while slip
            control is engaged) [s]; ticks lie on multiples of it.
        slow_control_period_s: period of the controllers while no slip-controlled wheel
            slips (rounded to a multiple of ``control_period_s``) [s].
        chunk_steps: steps buffered between dense-output flushes (memory vs overhead).
        engine: ``python`` (plain floats, one vehicle, fastest for one), ``numpy``
            (vectorised over the batch) or ``auto`` (numpy for batches of 6 or more,
            otherwise each vehicle on its own in python).
        growth_step: h * (largest local growth rate) is kept below this, so that
            unstable physics (a wheel starting to slide) is not damped by the
            L-stable method.
    """

    rtol: float = 1e-5
    atol_z_m: float = 1e-7
    atol_omega_rad_s: float = 1e-4
    atol_v_m_s: float = 1e-5
    h_max_s: float = 0.05
    h_min_s: float = 1e-7
    h_init_s: float = 1e-4
    truth_rate_hz: float = 1000.0
    control_period_s: float = 0.01
    slow_control_period_s: float = 0.05
    chunk_steps: int = 8192
    growth_step: float = 0.2
    engine: Literal["auto", "python", "numpy"] = "auto"

    def __post_init__(self) -> None:
        for name in ("rtol", "atol_z_m", "atol_omega_rad_s", "atol_v_m_s", "h_max_s",
                     "h_min_s", "h_init_s", "truth_rate_hz", "control_period_s",
                     "slow_control_period_s", "growth_step"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if self.h_min_s > self.h_max_s:
            raise ValueError("h_min_s must be <= h_max_s")
        if self.chunk_steps < 16:
            raise ValueError("chunk_steps must be >= 16")
        if self.engine not in ("auto", "python", "numpy"):
            raise ValueError(f"engine must be auto, python or numpy, got {self.engine!r}")


FourProfiles = tuple[PiecewiseLinear, PiecewiseLinear, PiecewiseLinear, PiecewiseLinear]
FourThetas = tuple[ThetaSpec, ThetaSpec, ThetaSpec, ThetaSpec]


@dataclass(frozen=True)
class PlantCase:
    """One simulated drive of one vehicle.

    Attributes:
        params: tire and vehicle parameters.
        duration_s: simulated time [s].
        v0_m_s: initial speed [m/s].
        theta: per wheel (FL, FR, RL, RR) how theta evolves.
        torque_nm: per wheel brake torque profile [N m] (> 0 brakes, < 0 drives);
            exactly one of ``torque_nm`` and ``driver`` is given.
        driver: PI speed controller instead of torque profiles.
        slip_control: optional ABS/TCS on top of either.
        sensor: sensor models.
        seed: seeds road variation and sensors.
        omega0_rad_s: initial wheel speeds (default free rolling, ``k_i(0) v0 / r``).
        z0_m: initial bristle deflections (default 0).
        path: the road's curves (None: straight, every speed factor ``k_i`` is 1).
    """

    params: ModelParams
    duration_s: float
    v0_m_s: float
    theta: FourThetas
    torque_nm: FourProfiles | None = None
    driver: DriverSpec | None = None
    slip_control: SlipControl | None = None
    sensor: SensorSpec = field(default_factory=SensorSpec)
    seed: int = 0
    omega0_rad_s: tuple[float, float, float, float] | None = None
    z0_m: tuple[float, float, float, float] | None = None
    path: PathSpec | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration_s must be > 0, got {self.duration_s!r}")
        if not (math.isfinite(self.v0_m_s) and self.v0_m_s >= 0):
            raise ValueError(f"v0_m_s must be >= 0, got {self.v0_m_s!r}")
        if len(self.theta) != 4:
            raise ValueError("theta needs 4 wheels")
        if (self.torque_nm is None) == (self.driver is None):
            raise ValueError("give exactly one of torque_nm and driver")
        if self.torque_nm is not None and len(self.torque_nm) != 4:
            raise ValueError("torque_nm needs 4 wheels")
        if self.seed < 0:
            raise ValueError("seed must be >= 0")
        if self.path is not None and not isinstance(self.path, PathSpec):
            raise ValueError(f"path must be a PathSpec or None, got {self.path!r}")

    @property
    def online_torque(self) -> bool:
        """True when the torque depends on the state (driver or slip control)."""
        return self.driver is not None or self.slip_control is not None


# ---------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------


def _ro(a: FloatArray) -> FloatArray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SpeedSamples:
    """Wheel-speed frames: ``t_s`` (n,), ``omega_rad_s`` (n, 4) (measured)."""

    t_s: FloatArray
    omega_rad_s: FloatArray


@dataclass(frozen=True)
class TorqueSamples:
    """Torque frames: ``t_s`` (m,), ``torque_nm`` (m, 4) (measured)."""

    t_s: FloatArray
    torque_nm: FloatArray


@dataclass(frozen=True)
class Truth:
    """The true state on a regular grid (``t_s`` (k,), per-wheel arrays (k, 4)).

    ``vr_m_s`` is each wheel's slip against its own ground speed,
    ``speed_factor * v - r omega`` (``speed_factor``: the ``k_i``, all 1 on a straight
    road), so a wheel's true free-rolling reference speed is ``speed_factor * v``.
    """

    t_s: FloatArray
    v_m_s: FloatArray
    omega_rad_s: FloatArray
    vr_m_s: FloatArray
    z_m: FloatArray
    theta: FloatArray
    mu: FloatArray
    torque_nm: FloatArray
    speed_factor: FloatArray


@dataclass(frozen=True)
class Drive:
    """The result of a simulated drive.

    Attributes:
        speed: measured wheel-speed frames.
        torque: measured torque frames.
        truth: the true state, decimated to ``IntegratorOptions.truth_rate_hz``.
        case: what was simulated.
        speed_resolution_rad_s: the wheel-speed quantum in rad/s (0: none).
        stats: integrator statistics (steps, rejected, wall_s, ...).
    """

    speed: SpeedSamples
    torque: TorqueSamples
    truth: Truth
    case: PlantCase
    speed_resolution_rad_s: float
    stats: dict[str, float]

    @property
    def params(self) -> ModelParams:
        return self.case.params

    def wheel_inputs(self) -> Iterator[WheelInputs]:
        """The frames in time order, as the engine consumes them."""
        return iter_wheel_inputs(self.speed, self.torque)


def iter_wheel_inputs(speed: SpeedSamples, torque: TorqueSamples) -> Iterator[WheelInputs]:
    """Merge speed and torque frames in time order as :class:`WheelInputs`.

    Speed frames carry ``omega_rad_s`` only (torque all None) and torque frames the
    torque only. At equal timestamps the torque frame comes first, so the engine has
    the newest torque when the speed arrives.
    """
    ts, tt = speed.t_s, torque.t_s
    # stable merge: torque (key 0) before speed (key 1) at equal times
    t_all = np.concatenate([tt, ts])
    kind = np.concatenate([np.zeros(tt.size, dtype=np.int8), np.ones(ts.size, dtype=np.int8)])
    order = np.lexsort((kind, t_all))
    om = speed.omega_rad_s.tolist()
    tq = torque.torque_nm.tolist()
    n_t = tt.size
    none4 = (None, None, None, None)
    t_list = t_all.tolist()
    for k in order.tolist():
        if k < n_t:
            a = tq[k]
            yield WheelInputs(t_list[k], none4, (a[0], a[1], a[2], a[3]))
        else:
            a = om[k - n_t]
            yield WheelInputs(t_list[k], (a[0], a[1], a[2], a[3]), none4)


# ---------------------------------------------------------------------------
# Parameters as arrays over a batch
# ---------------------------------------------------------------------------


class _Par:
    """Physical parameters of a batch, shaped (B, 1) for wheel arrays and (B,) for v."""

    def __init__(self, cases: Sequence[PlantCase]) -> None:
        def col(vals: list[float]) -> FloatArray:
            return np.asarray(vals, dtype=float)[:, None]

        tires = [c.params.tire for c in cases]
        vehs = [c.params.vehicle for c in cases]
        g = GRAVITY_M_S2
        self.m = np.array([v.mass_kg for v in vehs], dtype=float)
        self.r = col([v.wheel_radius_m for v in vehs])
        self.J = col([v.wheel_inertia_kg_m2 for v in vehs])
        self.Fn = col([v.mass_kg * g / 4.0 for v in vehs])
        self.c = self.r * self.Fn / self.J  # omega_dot per unit mu [rad/s^2]
        self.invJ = 1.0 / self.J
        self.q = np.full(len(cases), g / 4.0)  # vdot per unit mu of one wheel = Fn / m
        self.q4 = self.q[:, None]
        self.svg = np.array([v.sigma_v * g for v in vehs], dtype=float)
        self.sigma0 = col([t.sigma0_per_m for t in tires])
        self.sigma1 = col([t.sigma1_s_per_m for t in tires])
        self.sigma2 = col([t.sigma2_s_per_m for t in tires])
        self.mu_c = col([t.mu_c for t in tires])
        self.dmu = col([t.mu_s - t.mu_c for t in tires])
        self.inv_vs = col([1.0 / t.vs_m_s for t in tires])
        self.r1 = self.r[:, 0]
        self.J1 = self.J[:, 0]


def _mu_of(par: _Par, z: FloatArray, vr: FloatArray, theta: FloatArray) -> FloatArray:
    """mu = sigma0 z + sigma1 zdot - sigma2 vr for arrays broadcasting like (B, 4)."""
    avr = np.abs(vr)
    g = par.mu_c + par.dmu * np.exp(-np.sqrt(avr * par.inv_vs))
    zdot = -vr - theta * par.sigma0 * avr / g * z
    return np.asarray(par.sigma0 * z + par.sigma1 * zdot - par.sigma2 * vr, dtype=float)


# ---------------------------------------------------------------------------
# Right-hand side, Jacobian, ROS2 linear algebra
# ---------------------------------------------------------------------------
#
# Jacobian of f = (fz_i, fw_i, fv) with respect to (z_i, omega_i, v), using
# d/d omega_i = -r d/d vr_i and d/d v = k_i d/d vr_i (vr_i = k_i v - r omega_i):
#   a  = theta sigma0 |vr| / g,   a' = d a / d vr,   p = d fz / d vr = -1 - a' z
#   mz = d mu / d z = sigma0 - sigma1 a,   mv = d mu / d vr = sigma1 p - sigma2
#   wheel block [[-a, -r p], [-c mz, c r mv]] (c = r Fn / J), border column
#   d(fz, fw)/dv = k [p, -c mv], border row d fv/d(z_i, omega_i) = q k [mz, -r mv]
#   (q = Fn / m = g / 4; fv = q sum(k mu) - sigma_v g v) and
#   d fv / dv = q sum(k^2 mv) - sigma_v g. The speed factors k_i (``sf``, None on a
#   straight road: all 1, and the arithmetic is the one without them) are inputs.
# (I - gamma h J) is solved by a 2x2 inverse per wheel and a Schur complement in v.
#
# The time derivative the speed factors give f (their slope k' = ``sfd`` on the table
# interval of the step; d vr_i / dt = k'_i v):
#   ft = (p k' v, -c mv k' v, q sum(k' mu + k mv k' v)),
# enters ROS2 as in its non-autonomous form (ROS2 on the autonomous system with t as a
# state, whose Jacobian column for t is ft): (I - gamma h J) k1 = f + gamma h ft and
# (I - gamma h J) k2 = f2 - 2 k1 - gamma h ft. A stiff mode whose equilibrium an input
# moves (a wheel in a curve of growing curvature) is then followed exactly on a linear
# ramp; without ft the error estimate stays O(1) there and the step falls to ~0.3 ms.
# Torque and theta enter without it (their ramps cost steps too, but that is the
# behaviour on a straight road and stays as it was).


class _Kernel:
    """f, Jacobian pieces and the ROS2 linear solves for a batch (closure-bound)."""

    def __init__(self, par: _Par) -> None:
        r, c, invJ = par.r, par.c, par.invJ
        negc = -c
        cr = c * r
        q, q4, svg = par.q, par.q4, par.svg
        s0, s1, s2 = par.sigma0, par.sigma1, par.sigma2
        s12 = s1 + s2
        muc, dmu, ivs = par.mu_c, par.dmu, par.inv_vs
        ones = _ONES4
        exp, sqrt, fabs, where, maximum = np.exp, np.sqrt, np.abs, np.where, np.maximum
        sign, minimum_reduce, maximum_reduce = np.sign, np.minimum.reduce, np.maximum.reduce

        def rhs(
            z: FloatArray, w: FloatArray, v: FloatArray, th: FloatArray, T: FloatArray,
            sf: FloatArray | None,
        ) -> tuple[FloatArray, FloatArray, FloatArray]:
            vr = (v[:, None] if sf is None else v[:, None] * sf) - r * w
            avr = fabs(vr)
            az = (th * s0) * avr / (muc + dmu * exp(-sqrt(avr * ivs))) * z
            fz = -vr - az
            mu = s0 * z - s1 * az - s12 * vr
            fw = negc * mu - invJ * T
            fw = where(w > 0.0, fw, maximum(fw, 0.0))
            fv = q * ((mu if sf is None else mu * sf) @ ones) - svg * v
            fv = where(v > 0.0, fv, maximum(fv, 0.0))
            return fz, fw, fv

        def jac(
            z: FloatArray, w: FloatArray, v: FloatArray, th: FloatArray, T: FloatArray,
            sf: FloatArray | None, sfd: FloatArray | None,
        ) -> tuple[FloatArray, FloatArray, FloatArray, tuple[FloatArray | None, ...], float,
                   tuple[FloatArray, FloatArray, FloatArray] | None]:
            vr = (v[:, None] if sf is None else v[:, None] * sf) - r * w
            avr = fabs(vr)
            s = sqrt(avr * ivs)
            e = dmu * exp(-s)
            ginv = 1.0 / (muc + e)
            k = th * s0
            a = k * avr * ginv
            az = a * z
            fz = -vr - az
            mu = s0 * z - s1 * az - s12 * vr
            fw = negc * mu - invJ * T
            fv = q * ((mu if sf is None else mu * sf) @ ones) - svg * v
            # d a / d vr = k sgn(vr) (g - |vr| g') / g^2, |vr| g' = -(mu_s - mu_c) e^-s s / 2
            ap = k * sign(vr) * (ginv + (0.5 * e * s) * (ginv * ginv))
            p = -1.0 - ap * z
            mz = s0 - s1 * a
            mv = s1 * p - s2
            if minimum_reduce(w, axis=None) <= 0.0 or minimum_reduce(v, axis=None) <= 0.0:
                # a locked wheel / stopped vehicle holds that state
                free_w = where((w > 0.0) | (fw > 0.0), 1.0, 0.0)
                free_v = where((v > 0.0) | (fv > 0.0), 1.0, 0.0)
                fw = fw * free_w
                fv = fv * free_v
            else:
                free_w = None
                free_v = None
            # largest growth rate of a wheel's (z, omega) block (k does not enter it): an
            # L-stable method damps a physically unstable mode (slide onset, Stribeck
            # runaway) when h * rate >> 1, so the step is limited by it
            cm = cr * mv if free_w is None else (cr * free_w) * mv
            crp = cr * p if free_w is None else (cr * free_w) * p
            tr = cm - a
            disc = 0.25 * tr * tr + (a * cm + crp * mz)
            grow = 0.5 * tr + sqrt(maximum(disc, 0.0))
            rate = float(maximum_reduce(grow, axis=None))
            ft = None
            if sf is not None and sfd is not None:
                gv = sfd * v[:, None]  # d vr / dt
                ftw = negc * mv * gv
                ftv = q * ((sfd * mu + sf * mv * gv) @ ones)
                if free_w is not None and free_v is not None:
                    ftw = ftw * free_w
                    ftv = ftv * free_v
                ft = (p * gv, ftw, ftv)
            return fz, fw, fv, (a, p, mz, mv, free_w, free_v, sf), rate, ft

        def factor(pieces: tuple[FloatArray | None, ...], hg: float) -> tuple[FloatArray, ...]:
            a, p, mz, mv, free_w, free_v, sf = pieces
            assert a is not None and p is not None and mz is not None and mv is not None
            M00 = 1.0 + hg * a
            M01 = (hg * r) * p
            cf = hg * c if free_w is None else (hg * c) * free_w
            M10 = cf * mz
            bw = cf * mv
            M11 = 1.0 - r * bw
            qf = hg * q4 if free_v is None else (hg * q4) * free_v[:, None]
            ez = -qf * mz
            ew = (qf * r) * mv
            # border column b = (-hg p, bw), both times k, as the border row (ez, ew)
            bz = -hg * p
            smv = mv
            if sf is not None:
                bz = bz * sf
                bw = bw * sf
                ez = ez * sf
                ew = ew * sf
                smv = mv * (sf * sf)
            dd = (hg * q) * (smv @ ones) - hg * svg
            d = 1.0 - (dd if free_v is None else dd * free_v)
            idet = 1.0 / (M00 * M11 - M01 * M10)
            A1 = M11 * idet
            A2 = M01 * idet
            A3 = M10 * idet
            A4 = M00 * idet
            # W = M^-1 b
            Wz = A1 * bz - A2 * bw
            Ww = A4 * bw - A3 * bz
            iS = 1.0 / (d - (ez * Wz + ew * Ww) @ ones)
            return A1, A2, A3, A4, Wz, Ww, ez, ew, iS

        def solve(
            fac: tuple[FloatArray, ...], rz: FloatArray, rw: FloatArray, rv: FloatArray
        ) -> tuple[FloatArray, FloatArray, FloatArray]:
            A1, A2, A3, A4, Wz, Ww, ez, ew, iS = fac
            uz = A1 * rz - A2 * rw
            uw = A4 * rw - A3 * rz
            xv = (rv - (ez * uz + ew * uw) @ ones) * iS
            xv2 = xv[:, None]
            return uz - Wz * xv2, uw - Ww * xv2, xv

        self.rhs = rhs
        self.jac = jac
        self.factor = factor
        self.solve = solve


# ---------------------------------------------------------------------------
# Input tables
# ---------------------------------------------------------------------------


class _NumpyEngine:
    """ROS2 steps on numpy arrays: z, omega (B, 4), v (B,); any batch size."""

    name = "numpy"

    def __init__(self, par: _Par) -> None:
        self.kern = _Kernel(par)
        self.r = par.r
        self.pieces: tuple[FloatArray | None, ...] = ()
        self.ft: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self.fac: tuple[FloatArray, ...] = ()
        self.hg = -1.0

    # state conversion ----------------------------------------------------
    def state(self, z: FloatArray, w: FloatArray, v: FloatArray) -> tuple[Any, Any, Any]:
        return z.copy(), w.copy(), v.copy()

    def arrays(self, z: Any, w: Any, v: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        return z, w, v

    def native(self, x: FloatArray) -> Any:
        return x

    def affine(self, val: Any, slope: Any, dt: float) -> Any:
        return val + dt * slope

    def stack4(self, items: list[Any]) -> FloatArray:
        return np.asarray(items, dtype=float)

    def stack1(self, items: list[Any]) -> FloatArray:
        return np.asarray(items, dtype=float)

    def array4(self, x: Any) -> FloatArray:
        return np.asarray(x, dtype=float)

    # numerics (sf, sfd: the speed factors k_i and their slope, None on a straight road)
    def point(
        self, z: Any, w: Any, v: Any, th: Any, T: Any, sf: Any, sfd: Any
    ) -> tuple[Any, Any, Any, float]:
        fz, fw, fv, self.pieces, grow, self.ft = self.kern.jac(z, w, v, th, T, sf, sfd)
        self.hg = -1.0
        return fz, fw, fv, grow

    def rhs(self, z: Any, w: Any, v: Any, th: Any, T: Any, sf: Any) -> tuple[Any, Any, Any]:
        return self.kern.rhs(z, w, v, th, T, sf)

    def step(
        self, z: Any, w: Any, v: Any, fz: Any, fw: Any, fv: Any, h: float, th1: Any, T1: Any,
        sf1: Any,
    ) -> tuple[Any, Any, Any, float, float, float]:
        hg = _GAMMA * h
        if hg != self.hg:
            self.fac = self.kern.factor(self.pieces, hg)
            self.hg = hg
        solve = self.kern.solve
        ft = self.ft
        if ft is None:
            k1z, k1w, k1v = solve(self.fac, fz, fw, fv)
        else:
            k1z, k1w, k1v = solve(self.fac, fz + hg * ft[0], fw + hg * ft[1], fv + hg * ft[2])
        f2z, f2w, f2v = self.kern.rhs(z + h * k1z, w + h * k1w, v + h * k1v, th1, T1, sf1)
        if ft is None:
            k2z, k2w, k2v = solve(self.fac, f2z - 2.0 * k1z, f2w - 2.0 * k1w, f2v - 2.0 * k1v)
        else:
            k2z, k2w, k2v = solve(self.fac, f2z - 2.0 * k1z - hg * ft[0],
                                  f2w - 2.0 * k1w - hg * ft[1], f2v - 2.0 * k1v - hg * ft[2])
        hh = 0.5 * h
        dz = k1z + k2z
        dw = k1w + k2w
        dv = k1v + k2v
        mx = np.maximum.reduce
        return (
            z + hh * (dz + 2.0 * k1z),
            w + hh * (dw + 2.0 * k1w),
            v + hh * (dv + 2.0 * k1v),
            float(mx(np.abs(dz), axis=None)),
            float(mx(np.abs(dw), axis=None)),
            float(mx(np.abs(dv), axis=None)),
        )

    def clamp(self, w: Any, v: Any) -> tuple[Any, Any]:
        mn = np.minimum.reduce
        if float(mn(w, axis=None)) < 0.0:
            w = np.maximum(w, 0.0)
        if float(mn(v, axis=None)) < 0.0:
            v = np.maximum(v, 0.0)
        return w, v

    def magnitudes(self, z: Any, w: Any, v: Any) -> tuple[float, float, float]:
        mx = np.maximum.reduce
        return (float(mx(np.abs(z), axis=None)), float(mx(w, axis=None)),
                float(mx(v, axis=None)))

    def slip_exceeds(self, w: Any, v: Any, watch: FloatArray, sf: Any) -> bool:
        vg = v[:, None] if sf is None else v[:, None] * sf  # the wheels' ground speeds
        vr = np.abs(vg - self.r * w)
        return bool(np.any(vr > watch * np.maximum(vg, 1.0)))


class _ScalarEngine:
    """The same ROS2 step in plain Python floats for one vehicle (no numpy per step).

    numpy's per-call overhead dominates for a single vehicle; plain floats are about
    five times faster there. The arithmetic is the same as :class:`_Kernel`'s.
    """

    name = "python"

    def __init__(self, par: _Par) -> None:
        if par.r.shape[0] != 1:
            raise ValueError("the python engine simulates one vehicle at a time")
        f = lambda a: float(np.asarray(a).reshape(-1)[0])  # noqa: E731
        self.r = f(par.r)
        self.c = f(par.c)
        self.invJ = f(par.invJ)
        self.q = f(par.q)
        self.svg = f(par.svg)
        self.s0 = f(par.sigma0)
        self.s1 = f(par.sigma1)
        self.s2 = f(par.sigma2)
        self.muc = f(par.mu_c)
        self.dmu = f(par.dmu)
        self.ivs = f(par.inv_vs)
        self.pieces: list[tuple[float, float, float, float, float, float]] = []
        self.sf: list[float] | None = None
        self.ft: tuple[list[float], list[float], float] | None = None
        self.free_v = 1.0
        self.hg = -1.0
        self.fac: list[tuple[float, float, float, float, float, float, float, float]] = []
        self.iS = 1.0

    # state conversion ----------------------------------------------------
    def state(self, z: FloatArray, w: FloatArray, v: FloatArray) -> tuple[Any, Any, Any]:
        return [float(x) for x in z[0]], [float(x) for x in w[0]], float(v[0])

    def arrays(self, z: Any, w: Any, v: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        return np.array([z], dtype=float), np.array([w], dtype=float), np.array([v], dtype=float)

    def native(self, x: FloatArray) -> Any:
        return [float(a) for a in np.asarray(x).reshape(-1)]

    def affine(self, val: Any, slope: Any, dt: float) -> Any:
        return [val[0] + dt * slope[0], val[1] + dt * slope[1], val[2] + dt * slope[2],
                val[3] + dt * slope[3]]

    def stack4(self, items: list[Any]) -> FloatArray:
        return np.asarray(items, dtype=float).reshape(len(items), 1, 4)

    def stack1(self, items: list[Any]) -> FloatArray:
        return np.asarray(items, dtype=float).reshape(len(items), 1)

    def array4(self, x: Any) -> FloatArray:
        return np.asarray(x, dtype=float).reshape(1, 4)

    # numerics (sf, sfd: the speed factors k_i and their slope, None on a straight road)
    def point(
        self, z: Any, w: Any, v: Any, th: Any, T: Any, sf: Any, sfd: Any
    ) -> tuple[Any, Any, Any, float]:
        r, c, invJ, s0, s1, s2 = self.r, self.c, self.invJ, self.s0, self.s1, self.s2
        s12 = s1 + s2
        muc, dmu, ivs = self.muc, self.dmu, self.ivs
        cr = c * r
        exp, sqrt = math.exp, math.sqrt
        fz = [0.0, 0.0, 0.0, 0.0]
        fw = [0.0, 0.0, 0.0, 0.0]
        pieces = []
        smu = 0.0
        grow = -math.inf
        for i in range(4):
            zi = z[i]
            vr = (v if sf is None else sf[i] * v) - r * w[i]
            avr = vr if vr >= 0.0 else -vr
            s = sqrt(avr * ivs)
            e = dmu * exp(-s)
            ginv = 1.0 / (muc + e)
            k = th[i] * s0
            a = k * avr * ginv
            az = a * zi
            fz[i] = -vr - az
            mu = s0 * zi - s1 * az - s12 * vr
            smu += mu if sf is None else sf[i] * mu
            fwi = -c * mu - invJ * T[i]
            free = 1.0
            if w[i] <= 0.0 and fwi <= 0.0:
                free = 0.0
                fwi = 0.0
            fw[i] = fwi
            sg = 1.0 if vr > 0.0 else (-1.0 if vr < 0.0 else 0.0)
            ap = k * sg * (ginv + (0.5 * e * s) * (ginv * ginv))
            p = -1.0 - ap * zi
            mz = s0 - s1 * a
            mv = s1 * p - s2
            pieces.append((a, p, mz, mv, free, mu))
            cm = cr * free * mv
            tr = cm - a
            disc = 0.25 * tr * tr + (a * cm + cr * free * p * mz)
            g = 0.5 * tr + (sqrt(disc) if disc > 0.0 else 0.0)
            if g > grow:
                grow = g
        fv = self.q * smu - self.svg * v
        self.free_v = 1.0
        if v <= 0.0 and fv <= 0.0:
            fv = 0.0
            self.free_v = 0.0
        self.pieces = pieces
        self.sf = sf
        self.ft = None if sf is None or sfd is None else self._ft(v, sf, sfd)
        self.hg = -1.0
        return fz, fw, fv, grow

    def _ft(self, v: float, sf: Any, sfd: Any) -> tuple[list[float], list[float], float]:
        """The time derivative of f the speed factors give (see the Jacobian notes)."""
        c = self.c
        ftz = [0.0, 0.0, 0.0, 0.0]
        ftw = [0.0, 0.0, 0.0, 0.0]
        acc = 0.0
        for i in range(4):
            _, p, _, mv, free, mu = self.pieces[i]
            gv = sfd[i] * v  # d vr / dt
            ftz[i] = p * gv
            ftw[i] = -c * mv * gv * free
            acc += sfd[i] * mu + sf[i] * mv * gv
        return ftz, ftw, self.q * acc * self.free_v

    def rhs(self, z: Any, w: Any, v: Any, th: Any, T: Any, sf: Any) -> tuple[Any, Any, Any]:
        r, c, invJ, s0, s1 = self.r, self.c, self.invJ, self.s0, self.s1
        s12 = s1 + self.s2
        muc, dmu, ivs = self.muc, self.dmu, self.ivs
        exp, sqrt = math.exp, math.sqrt
        fz = [0.0, 0.0, 0.0, 0.0]
        fw = [0.0, 0.0, 0.0, 0.0]
        smu = 0.0
        for i in range(4):
            zi = z[i]
            vr = (v if sf is None else sf[i] * v) - r * w[i]
            avr = vr if vr >= 0.0 else -vr
            az = th[i] * s0 * avr / (muc + dmu * exp(-sqrt(avr * ivs))) * zi
            fz[i] = -vr - az
            mu = s0 * zi - s1 * az - s12 * vr
            smu += mu if sf is None else sf[i] * mu
            fwi = -c * mu - invJ * T[i]
            if w[i] <= 0.0 and fwi < 0.0:
                fwi = 0.0
            fw[i] = fwi
        fv = self.q * smu - self.svg * v
        if v <= 0.0 and fv < 0.0:
            fv = 0.0
        return fz, fw, fv

    def _factor(self, hg: float) -> None:
        r, c, q, svg = self.r, self.c, self.q, self.svg
        fv_ = self.free_v
        fac = []
        smv = 0.0
        seW = 0.0
        sf = self.sf
        for i in range(4):
            a, p, mz, mv, free, _ = self.pieces[i]
            M00 = 1.0 + hg * a
            M01 = hg * r * p
            cf = hg * c * free
            M10 = cf * mz
            bw = cf * mv
            M11 = 1.0 - r * bw
            qf = hg * q * fv_
            ez = -qf * mz
            ew = qf * r * mv
            idet = 1.0 / (M00 * M11 - M01 * M10)
            A1 = M11 * idet
            A2 = M01 * idet
            A3 = M10 * idet
            A4 = M00 * idet
            bz = -hg * p
            if sf is None:
                smv += mv
            else:  # the border row and column of wheel i scale by k_i (d vr_i / d v = k_i)
                ki = sf[i]
                ez *= ki
                ew *= ki
                bz *= ki
                bw *= ki
                smv += ki * ki * mv
            Wz = A1 * bz - A2 * bw
            Ww = A4 * bw - A3 * bz
            seW += ez * Wz + ew * Ww
            fac.append((A1, A2, A3, A4, Wz, Ww, ez, ew))
        d = 1.0 - hg * fv_ * (q * smv - svg)
        self.iS = 1.0 / (d - seW)
        self.fac = fac
        self.hg = hg

    def _solve(self, rz: Any, rw: Any, rv: float) -> tuple[list[float], list[float], float]:
        uz = [0.0, 0.0, 0.0, 0.0]
        uw = [0.0, 0.0, 0.0, 0.0]
        acc = 0.0
        fac = self.fac
        for i in range(4):
            A1, A2, A3, A4, _, _, ez, ew = fac[i]
            a = A1 * rz[i] - A2 * rw[i]
            b = A4 * rw[i] - A3 * rz[i]
            uz[i] = a
            uw[i] = b
            acc += ez * a + ew * b
        xv = (rv - acc) * self.iS
        for i in range(4):
            Wz, Ww = fac[i][4], fac[i][5]
            uz[i] -= Wz * xv
            uw[i] -= Ww * xv
        return uz, uw, xv

    def step(
        self, z: Any, w: Any, v: Any, fz: Any, fw: Any, fv: Any, h: float, th1: Any, T1: Any,
        sf1: Any,
    ) -> tuple[Any, Any, Any, float, float, float]:
        hg = _GAMMA * h
        if hg != self.hg:
            self._factor(hg)
        ft = self.ft
        if ft is None:
            k1z, k1w, k1v = self._solve(fz, fw, fv)
        else:
            ftz, ftw, ftv = ft
            k1z, k1w, k1v = self._solve([fz[i] + hg * ftz[i] for i in range(4)],
                                        [fw[i] + hg * ftw[i] for i in range(4)], fv + hg * ftv)
        z2 = [z[i] + h * k1z[i] for i in range(4)]
        w2 = [w[i] + h * k1w[i] for i in range(4)]
        f2z, f2w, f2v = self.rhs(z2, w2, v + h * k1v, th1, T1, sf1)
        if ft is None:
            k2z, k2w, k2v = self._solve(
                [f2z[i] - 2.0 * k1z[i] for i in range(4)],
                [f2w[i] - 2.0 * k1w[i] for i in range(4)],
                f2v - 2.0 * k1v,
            )
        else:
            k2z, k2w, k2v = self._solve(
                [f2z[i] - 2.0 * k1z[i] - hg * ftz[i] for i in range(4)],
                [f2w[i] - 2.0 * k1w[i] - hg * ftw[i] for i in range(4)],
                f2v - 2.0 * k1v - hg * ftv,
            )
        hh = 0.5 * h
        zn = [0.0, 0.0, 0.0, 0.0]
        wn = [0.0, 0.0, 0.0, 0.0]
        ez = ew = 0.0
        for i in range(4):
            dz = k1z[i] + k2z[i]
            dw = k1w[i] + k2w[i]
            zn[i] = z[i] + hh * (dz + 2.0 * k1z[i])
            wn[i] = w[i] + hh * (dw + 2.0 * k1w[i])
            dz = dz if dz >= 0.0 else -dz
            dw = dw if dw >= 0.0 else -dw
            if dz > ez:
                ez = dz
            if dw > ew:
                ew = dw
        dv = k1v + k2v
        return zn, wn, v + hh * (dv + 2.0 * k1v), ez, ew, (dv if dv >= 0.0 else -dv)

    def clamp(self, w: Any, v: Any) -> tuple[Any, Any]:
        if w[0] < 0.0 or w[1] < 0.0 or w[2] < 0.0 or w[3] < 0.0:
            w = [x if x > 0.0 else 0.0 for x in w]
        return w, (v if v > 0.0 else 0.0)

    def magnitudes(self, z: Any, w: Any, v: Any) -> tuple[float, float, float]:
        return max(abs(x) for x in z), max(w), v

    def slip_exceeds(self, w: Any, v: Any, watch: FloatArray, sf: Any) -> bool:
        wl = watch.reshape(-1)
        r = self.r
        if sf is None:
            lim = max(v, 1.0)
            return any(abs(v - r * w[i]) > wl[i] * lim for i in range(4))
        return any(abs(sf[i] * v - r * w[i]) > wl[i] * max(sf[i] * v, 1.0) for i in range(4))


class _Table:
    """Per-interval value and slope of B x 4 piecewise-linear signals on common knots.

    ``disc[j]`` tells whether some signal jumps at boundary ``tb[j]``.
    """

    def __init__(self, profiles: list[list[PiecewiseLinear]], t_end: float) -> None:
        knots = [np.asarray([0.0, t_end])]
        for row in profiles:
            for p in row:
                kt = p.breakpoints()
                knots.append(kt[(kt > 0.0) & (kt < t_end)])
        tb = np.unique(np.concatenate(knots))
        self.tb = tb  # K + 1 boundaries
        K = tb.size - 1
        B = len(profiles)
        self.val = np.empty((K, B, 4))
        self.slope = np.empty((K, B, 4))
        self.disc = np.zeros(K + 1, dtype=bool)
        dt = np.diff(tb)
        for b, row in enumerate(profiles):
            for i, p in enumerate(row):
                right = p(tb[:-1])
                left_end = p.left(tb[1:])
                self.val[:, b, i] = right
                self.slope[:, b, i] = (left_end - right) / dt
                self.disc[1:-1] |= p(tb[1:-1]) != left_end[:-1]
        self.tb_list: list[float] = tb.tolist()

    def at(self, t: FloatArray) -> FloatArray:
        """Vectorised evaluation (right-continuous) at times t (n,) -> (n, B, 4)."""
        j = np.clip(np.searchsorted(self.tb, t, side="right") - 1, 0, self.tb.size - 2)
        return np.asarray(self.val[j] + (t - self.tb[j])[:, None, None] * self.slope[j])


# ---------------------------------------------------------------------------
# Controllers
# ---------------------------------------------------------------------------


class _Controllers:
    """Driver (PI) and slip control for a batch, evaluated at controller ticks.

    Ticks lie on the grid ``k * P`` (``P = control_period_s``). While no slip control
    is engaged the controllers tick every ``m_slow`` grid points (the driver period);
    when a slip-controlled wheel slips (or is being modulated) they tick every grid
    point. Profile knots of slip-controlled torque profiles force a tick. A wheel's slip
    is measured against its own ground speed ``k_i v`` (``sf``: the speed factors at
    the tick, None on a straight road).
    """

    def __init__(
        self, cases: Sequence[PlantCase], par: _Par, period: float, m_slow: int, t_end: float
    ) -> None:
        self.cases = cases
        self.par = par
        self.P = period
        self.m_slow = m_slow
        B = len(cases)
        self.B = B
        self.has_driver = np.array([c.driver is not None for c in cases])
        self.any_driver = bool(self.has_driver.any())
        self.integral = np.zeros(B)
        self.limited = np.zeros((B, 4), dtype=bool)
        drv = [c.driver for c in cases]
        sc = [c.slip_control for c in cases]

        def arr(vals: list[float]) -> FloatArray:
            return np.asarray(vals, dtype=float)

        self.kp = arr([d.kp_per_s if d else 0.0 for d in drv])
        self.ki = arr([d.ki_per_s2 if d else 0.0 for d in drv])
        self.amax = arr([d.max_accel_m_s2 if d else 0.0 for d in drv])
        self.dmax = arr([d.max_decel_m_s2 if d else 0.0 for d in drv])
        self.ff = arr([1.0 if (d and d.feedforward) else 0.0 for d in drv])
        self.brake_share = np.zeros((B, 4))
        self.drive_share = np.zeros((B, 4))
        for b, d in enumerate(drv):
            if d is None:
                continue
            f = d.brake_front_share
            self.brake_share[b] = [f / 2, f / 2, (1 - f) / 2, (1 - f) / 2]
            self.drive_share[b] = {
                "front": [0.5, 0.5, 0.0, 0.0],
                "rear": [0.0, 0.0, 0.5, 0.5],
                "all": [0.25, 0.25, 0.25, 0.25],
            }[d.driven_axle]
        self.torque_per_accel = par.m * par.r1 + 4.0 * par.J1 / par.r1  # [N m / (m/s^2)]
        self.has_slip = np.array([s is not None for s in sc])
        self.any_slip = bool(self.has_slip.any())
        self.s_rel = arr([s.slip_release if s else 1.0 for s in sc])[:, None]
        self.s_app = arr([s.slip_reapply if s else 1.0 for s in sc])[:, None]
        self.d_rel = arr([s.release_rate_nm_s * period if s else 0.0 for s in sc])[:, None]
        self.d_app = arr([s.apply_rate_nm_s * period if s else 0.0 for s in sc])[:, None]
        self.vmin = arr([s.min_speed_m_s if s else 0.0 for s in sc])
        # half the re-apply slip: above it the controllers tick fast
        self.watch = np.broadcast_to(
            np.where(self.has_slip[:, None], 0.5 * self.s_app, np.inf), (B, 4)
        ).copy()
        forced: set[int] = set()
        for c in cases:
            if c.slip_control is not None and c.torque_nm is not None:
                for p in c.torque_nm:
                    for t in p.breakpoints().tolist():
                        if 0 < t < t_end:
                            forced.add(math.ceil(t / period - 1e-9))
        self.forced = sorted(forced)
        self._fi = 0
        self._block_start = -(10**12)
        self._block_len = 4096

    def _fill_block(self, k0: int) -> None:
        """Evaluate the target speeds / torque commands on grid points k0 .. k0 + len."""
        n = self._block_len + self.m_slow + 2
        t = (k0 + np.arange(n)) * self.P
        self._ref = np.zeros((n, self.B))
        self._cmd = np.zeros((n, self.B, 4))
        for b, c in enumerate(self.cases):
            if c.driver is not None:
                self._ref[:, b] = c.driver.target_speed_m_s(t)
            else:
                assert c.torque_nm is not None
                for i in range(4):
                    self._cmd[:, b, i] = c.torque_nm[i](t)
        self._block_start = k0

    def slipping(self, v: FloatArray, w: FloatArray, sf: FloatArray | None) -> bool:
        """True when some slip-controlled wheel slips noticeably (tick fast)."""
        if not self.any_slip:
            return False
        if self.limited.any():
            return True
        vg = v[:, None] if sf is None else v[:, None] * sf  # the wheels' ground speeds
        vr = np.abs(vg - self.par.r * w)
        return bool(np.any(vr > self.watch * np.maximum(vg, 1.0)))

    def next_index(self, k: int, fast: bool) -> int:
        nxt = k + (1 if fast else self.m_slow)
        f = self.forced
        while self._fi < len(f) and f[self._fi] <= k:
            self._fi += 1
        if self._fi < len(f) and f[self._fi] < nxt:
            nxt = f[self._fi]
        return nxt

    def command(
        self, k: int, k_next: int, dt_since: float, v: FloatArray, w: FloatArray,
        T_now: FloatArray, sf: FloatArray | None,
    ) -> FloatArray:
        """The applied torque to reach at grid point k_next, from the state at point k."""
        if not (self._block_start <= k and k_next < self._block_start + self._block_len):
            self._fill_block(k)
        j = k - self._block_start
        jn = k_next - self._block_start
        par = self.par
        cmd = self._cmd[jn]
        if self.any_driver:
            ref = self._ref[j]
            slope = (self._ref[jn] - ref) / ((k_next - k) * self.P)
            e = ref - v
            self.integral = self.integral + e * dt_since
            a_ff = self.ff * (slope + par.svg * ref)
            a_raw = self.kp * e + self.ki * self.integral + a_ff
            a = np.clip(a_raw, -self.dmax, self.amax)
            wind = ((a_raw > self.amax) & (e > 0)) | ((a_raw < -self.dmax) & (e < 0))
            self.integral = np.where(wind, self.integral - e * dt_since, self.integral)
            tot = (a * self.torque_per_accel)[:, None]  # drive positive
            drv = np.where(tot >= 0, -tot * self.drive_share, -tot * self.brake_share)
            cmd = np.where(self.has_driver[:, None], drv, cmd)
        if self.any_slip:
            cmd = self._slip(cmd, v, w, T_now, sf)
        return np.asarray(cmd, dtype=float)

    def _slip(
        self, cmd: FloatArray, v: FloatArray, w: FloatArray, T_now: FloatArray,
        sf: FloatArray | None,
    ) -> FloatArray:
        par = self.par
        active = (v > self.vmin)[:, None] & self.has_slip[:, None]
        vg = v[:, None] if sf is None else v[:, None] * sf  # the wheels' ground speeds
        vr = vg - par.r * w
        lam = vr / np.maximum(vg, 1e-9)
        s = np.sign(cmd)
        slip = s * lam
        if not self.limited.any() and not np.any(active & (slip > self.s_rel)):
            return cmd
        mag_cmd = np.abs(cmd)
        mag_cur = np.maximum(s * T_now, 0.0)
        release = active & (slip > self.s_rel) & (s != 0)
        limited = (self.limited | release) & (s != 0) & active
        hold = limited & ~release & (slip > self.s_app)
        reapply = limited & ~release & ~hold
        mag = np.where(release, np.maximum(mag_cur - self.d_rel, 0.0), mag_cmd)
        mag = np.where(hold, np.minimum(mag_cur, mag_cmd), mag)
        mag = np.where(reapply, np.minimum(mag_cur + self.d_app, mag_cmd), mag)
        self.limited = limited & (mag < mag_cmd)
        return np.asarray(s * mag, dtype=float)


def compile_speed_factors(cases: Sequence[PlantCase]) -> list[list[PiecewiseLinear]] | None:
    """k_i(t) per case and wheel, exactly as :func:`simulate_batch` uses them (None when
    no case has a path; a case without one gets constant 1 in a batch with paths)."""
    if all(c.path is None for c in cases):
        return None
    one = PiecewiseLinear.constant(1.0)
    return [[one, one, one, one] if c.path is None else list(c.path.speed_factors(c.duration_s))
            for c in cases]


def compile_thetas(cases: Sequence[PlantCase]) -> list[list[PiecewiseLinear]]:
    """theta(t) per case and wheel, exactly as :func:`simulate_batch` uses them."""
    out = []
    for c in cases:
        road = np.random.SeedSequence(c.seed).spawn(3)[0]
        wheel_seeds = np.random.SeedSequence(
            int(np.random.default_rng(road).integers(2**63))
        ).spawn(4)
        out.append(
            [c.theta[i].compile(c.duration_s, np.random.default_rng(wheel_seeds[i]))
             for i in range(4)]
        )
    return out


# ---------------------------------------------------------------------------
# Sensors
# ---------------------------------------------------------------------------


def _instants(period: float, phase: float, t_end: float) -> FloatArray:
    n = math.floor((t_end - phase) / period + 1e-9) + 1
    t = phase + period * np.arange(max(n, 0))
    return np.asarray(t[t <= t_end + 1e-12], dtype=float)


def _stamp(
    t_sample: FloatArray, period: float, jitter: float, latency: float, drop: float,
    rng: np.random.Generator,
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    j = rng.standard_normal(t_sample.size) * jitter
    np.clip(j, -period / 4, period / 4, out=j)
    keep = rng.random(t_sample.size) >= drop
    return t_sample + latency + j, keep


def measure_speed(
    spec: SpeedSensorSpec, r_m: float, t_sample: FloatArray, omega: FloatArray,
    rng: np.random.Generator,
) -> tuple[SpeedSamples, float]:
    """Apply the wheel-speed sensor model to true samples; returns frames and quantum."""
    t_s, keep = _stamp(t_sample, spec.period_s, spec.jitter_s, spec.latency_s,
                       spec.drop_prob, rng)
    if spec.radius_ratio != (1.0, 1.0, 1.0, 1.0):
        # a tire rolling on r_i = radius_ratio_i r turns at r / r_i times the plant
        # wheel's speed, at the same ground speed and slip (module doc, "Sensors")
        omega = omega / np.asarray(spec.radius_ratio, dtype=float)
    meas = omega + rng.standard_normal(omega.shape) * spec.noise_rad_s
    res = spec.resolution_km_h / _KMH_PER_M_S / r_m if spec.resolution_km_h > 0 else 0.0
    if res > 0:
        meas = np.round(meas / res) * res
    meas = np.maximum(meas, 0.0)
    if spec.max_km_h is not None:
        meas = np.minimum(meas, spec.max_km_h / _KMH_PER_M_S / r_m)
    for f in spec.failures:
        on = t_sample >= f.from_s
        if f.to_s is not None:
            on &= t_sample < f.to_s
        hit = np.flatnonzero(on)
        if hit.size:
            meas[hit, f.wheel] = 0.0 if f.mode == "zero" else meas[hit[0], f.wheel]
    return SpeedSamples(_ro(t_s[keep]), _ro(meas[keep])), res


def measure_torque(
    spec: TorqueSensorSpec, t_sample: FloatArray, torque: FloatArray, rng: np.random.Generator
) -> TorqueSamples:
    """Apply the torque signal model to true samples."""
    t_s, keep = _stamp(t_sample, spec.period_s, spec.jitter_s, spec.latency_s,
                       spec.drop_prob, rng)
    meas = torque + rng.standard_normal(torque.shape) * spec.noise_nm
    if spec.resolution_nm > 0:
        meas = np.round(meas / spec.resolution_nm) * spec.resolution_nm
    return TorqueSamples(_ro(t_s[keep]), _ro(meas[keep]))


# ---------------------------------------------------------------------------
# The simulation
# ---------------------------------------------------------------------------


def simulate(case: PlantCase, options: IntegratorOptions | None = None) -> Drive:
    """Simulate one drive."""
    return simulate_batch([case], options)[0]


def simulate_batch(
    cases: Sequence[PlantCase], options: IntegratorOptions | None = None
) -> list[Drive]:
    """Simulate several vehicles at once (vectorised on a leading batch axis).

    All cases must have the same duration and the same sensor periods/phases (the
    sampling grids are shared; jitter, drops and noise are per vehicle). The step
    size is shared, so batch vehicles whose transients come at the same times (same
    manoeuvre, other seeds or parameters) for the best speed.
    """
    opt = options or IntegratorOptions()
    if not cases:
        return []
    c0 = cases[0]
    for k, c in enumerate(cases[1:], start=1):
        if c.duration_s != c0.duration_s:
            raise ValueError(f"case {k}: batch cases need the same duration_s")
        s0, s1 = c0.sensor, c.sensor
        if (s0.speed.period_s, s0.speed.phase_s, s0.torque.period_s, s0.torque.phase_s) != (
            s1.speed.period_s, s1.speed.phase_s, s1.torque.period_s, s1.torque.phase_s
        ):
            raise ValueError(f"case {k}: batch cases need the same sensor periods and phases")
    if opt.engine == "auto" and 1 < len(cases) < _MIN_NUMPY_BATCH:
        # a few vehicles run faster one by one on plain floats (and get their own steps)
        return [simulate_batch([c], opt)[0] for c in cases]
    wall0 = time.perf_counter()
    B = len(cases)
    t_end = float(c0.duration_s)
    par = _Par(cases)

    th_tab = _Table(compile_thetas(cases), t_end)
    th_end = th_tab.val + th_tab.slope * np.diff(th_tab.tb)[:, None, None]
    for b in range(B):
        if np.any(th_tab.val[:, b] <= 0) or np.any(th_end[:, b] <= 0):
            raise ValueError(f"case {b}: theta must stay > 0")
    # the speed factors k_i: their own table, knots breaks like theta's (None: straight)
    sf_profiles = compile_speed_factors(cases)
    sf_tab = None if sf_profiles is None else _Table(sf_profiles, t_end)

    P = opt.control_period_s
    m_slow = max(1, round(opt.slow_control_period_s / P))
    ctrl: _Controllers | None = None
    tq_tab: _Table | None = None
    if any(c.online_torque for c in cases):
        ctrl = _Controllers(cases, par, P, m_slow, t_end)
    else:
        tq_tab = _Table([list(c.torque_nm) for c in cases if c.torque_nm is not None], t_end)

    # initial state
    v = np.array([c.v0_m_s for c in cases], dtype=float)
    w = np.empty((B, 4))
    z = np.zeros((B, 4))
    sf_init = None if sf_tab is None else sf_tab.val[0]
    for b, c in enumerate(cases):
        if c.omega0_rad_s is not None:
            w[b] = c.omega0_rad_s
        elif sf_init is None:
            w[b] = c.v0_m_s / par.r1[b]
        else:  # free rolling on each wheel's own ground speed
            w[b] = sf_init[b] * c.v0_m_s / par.r1[b]
        if c.z0_m is not None:
            z[b] = c.z0_m

    # sampling grids and outputs
    sp, tqs = c0.sensor.speed, c0.sensor.torque
    t_speed = _instants(sp.period_s, sp.phase_s, t_end)
    t_torque = _instants(tqs.period_s, tqs.phase_s, t_end)
    n_truth = math.floor(t_end * opt.truth_rate_hz + 1e-9) + 1
    t_truth = np.arange(n_truth) / opt.truth_rate_hz
    out_speed = np.empty((t_speed.size, B, 4))
    out_torque = np.empty((t_torque.size, B, 4))
    out_truth_z = np.empty((n_truth, B, 4))
    out_truth_w = np.empty((n_truth, B, 4))
    out_truth_v = np.empty((n_truth, B))
    out_truth_T = np.empty((n_truth, B, 4))
    cursors = {"speed": 0, "torque": 0, "truth": 0}

    # accepted points: time, state, derivative from the right (and from the left
    # where the inputs jump), kept as lists and stacked at each flush
    N = opt.chunk_steps
    rt: list[float] = []
    rz: list[Any] = []
    rw: list[Any] = []
    rv: list[Any] = []
    rfz: list[Any] = []
    rfw: list[Any] = []
    rfv: list[Any] = []
    left_over: dict[int, tuple[Any, Any, Any]] = {}
    # applied torque pieces (online mode): start times, start values, slopes
    tick_t: list[float] = []
    tick_T: list[FloatArray] = []
    tick_s: list[FloatArray] = []

    engine_name = opt.engine if opt.engine != "auto" else ("python" if B == 1 else "numpy")
    eng: _NumpyEngine | _ScalarEngine = (
        _ScalarEngine(par) if engine_name == "python" else _NumpyEngine(par)
    )

    def torque_at(tq: FloatArray) -> FloatArray:
        """Applied torque at times tq (n,) -> (n, B, 4)."""
        if tq_tab is not None:
            return tq_tab.at(tq)
        tt = np.asarray(tick_t)
        j = np.clip(np.searchsorted(tt, tq, side="right") - 1, 0, tt.size - 1)
        T0 = np.asarray(tick_T)[j]
        S0 = np.asarray(tick_s)[j]
        return np.asarray(T0 + (tq - tt[j])[:, None, None] * S0)

    def flush(final: bool) -> None:
        """Dense output (cubic Hermite) on the recorded points."""
        n = len(rt) - 1
        bt = np.asarray(rt)
        bz, bw, bv = eng.stack4(rz), eng.stack4(rw), eng.stack1(rv)
        bfz, bfw, bfv = eng.stack4(rfz), eng.stack4(rfw), eng.stack1(rfv)
        flz, flw, flv = bfz.copy(), bfw.copy(), bfv.copy()
        for idx, (lz_, lw_, lv_) in left_over.items():
            flz[idx] = eng.stack4([lz_])[0]
            flw[idx] = eng.stack4([lw_])[0]
            flv[idx] = eng.stack1([lv_])[0]
        t1 = bt[n]

        def interp(tq: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
            if n == 0:
                k = np.zeros(tq.size, dtype=int)
                return bz[k], bw[k], bv[k]
            i = np.clip(np.searchsorted(bt, tq, side="right") - 1, 0, n - 1)
            h = bt[i + 1] - bt[i]
            s = np.clip((tq - bt[i]) / h, 0.0, 1.0)
            s2 = s * s
            s3 = s2 * s
            h00 = 2 * s3 - 3 * s2 + 1
            h10 = (s3 - 2 * s2 + s) * h
            h01 = -2 * s3 + 3 * s2
            h11 = (s3 - s2) * h
            c4 = [x[:, None, None] for x in (h00, h10, h01, h11)]
            c1 = [x[:, None] for x in (h00, h10, h01, h11)]
            zq = c4[0] * bz[i] + c4[1] * bfz[i] + c4[2] * bz[i + 1] + c4[3] * flz[i + 1]
            wq = c4[0] * bw[i] + c4[1] * bfw[i] + c4[2] * bw[i + 1] + c4[3] * flw[i + 1]
            vq = c1[0] * bv[i] + c1[1] * bfv[i] + c1[2] * bv[i + 1] + c1[3] * flv[i + 1]
            return zq, np.maximum(wq, 0.0), np.maximum(vq, 0.0)

        for key, grid in (("speed", t_speed), ("torque", t_torque), ("truth", t_truth)):
            k0 = cursors[key]
            k1 = grid.size if final else int(np.searchsorted(grid, t1, side="left"))
            if k1 <= k0:
                continue
            tq = grid[k0:k1]
            if key == "speed":
                out_speed[k0:k1] = interp(tq)[1]
            elif key == "torque":
                out_torque[k0:k1] = torque_at(tq)
            else:
                zq, wq, vq = interp(tq)
                out_truth_z[k0:k1] = zq
                out_truth_w[k0:k1] = wq
                out_truth_v[k0:k1] = vq
                out_truth_T[k0:k1] = torque_at(tq)
            cursors[key] = k1
        # keep the last point as the first of the next chunk
        last = left_over.get(n)
        for lst in (rt, rz, rw, rv, rfz, rfw, rfv):
            del lst[:-1]
        left_over.clear()
        if last is not None:
            left_over[0] = last
        if len(tick_t) > 2:
            del tick_t[:-1], tick_T[:-1], tick_s[:-1]

    # -- inputs at the start ----------------------------------------------------
    th_tb = th_tab.tb_list
    n_th = len(th_tb) - 1
    th_rows = [eng.native(th_tab.val[k]) for k in range(n_th)]
    th_slopes = [eng.native(th_tab.slope[k]) for k in range(n_th)]
    jth = 0
    jtq = 0
    jsf = 0
    sf_tb: list[float] = []
    n_sf = 0
    sf_rows: list[Any] = []
    sf_slopes: list[Any] = []
    sf_val: Any = None
    sf_slope: Any = None
    sf_t0 = 0.0
    if sf_tab is not None:
        sf_tb = sf_tab.tb_list
        n_sf = len(sf_tb) - 1
        sf_rows = [eng.native(sf_tab.val[k]) for k in range(n_sf)]
        sf_slopes = [eng.native(sf_tab.slope[k]) for k in range(n_sf)]
        sf_val, sf_slope = sf_rows[0], sf_slopes[0]
    k_tick = 0
    k_next = 0
    fast = False
    next_tick = math.inf
    tq_tb: list[float] = []
    n_tq = 0
    tq_rows: list[Any] = []
    tq_slopes: list[Any] = []
    if ctrl is not None:
        T_arr = np.zeros((B, 4))
        for b, c in enumerate(cases):
            if c.torque_nm is not None:
                T_arr[b] = [float(p(0.0)) for p in c.torque_nm]
        fast = ctrl.slipping(v, w, sf_init)
        k_next = ctrl.next_index(0, fast)
        T_next = ctrl.command(0, k_next, 0.0, v, w, T_arr, sf_init)
        S_arr = (T_next - T_arr) / (k_next * P)
        tick_t.append(0.0)
        tick_T.append(T_arr)
        tick_s.append(S_arr)
        T_val, T_slope, T_t0 = eng.native(T_arr), eng.native(S_arr), 0.0
        next_tick = k_next * P
    else:
        assert tq_tab is not None
        tq_tb = tq_tab.tb_list
        n_tq = len(tq_tb) - 1
        tq_rows = [eng.native(tq_tab.val[k]) for k in range(n_tq)]
        tq_slopes = [eng.native(tq_tab.slope[k]) for k in range(n_tq)]
        T_val, T_slope, T_t0 = tq_rows[0], tq_slopes[0], 0.0

    def next_break() -> float:
        nb = min(th_tb[jth + 1], t_end)
        if sf_tab is not None:
            nb = min(nb, sf_tb[jsf + 1])
        if tq_tab is not None:
            return min(nb, tq_tb[jtq + 1])
        return min(nb, next_tick)

    # -- integration loop ---------------------------------------------------------
    Z, W, V = eng.state(z, w, v)
    t = 0.0
    th_val, th_slope, th_t0 = th_rows[0], th_slopes[0], 0.0
    sf0 = sf1 = sf_val
    fz, fw, fv, grow = eng.point(Z, W, V, th_val, T_val, sf0, sf_slope)
    rt.append(t)
    rz.append(Z)
    rw.append(W)
    rv.append(V)
    rfz.append(fz)
    rfw.append(fw)
    rfv.append(fv)
    h = opt.h_init_s
    tb_next = next_break()
    rtol = opt.rtol
    atz, atw, atv = opt.atol_z_m, opt.atol_omega_rad_s, opt.atol_v_m_s
    hmin, hmax = opt.h_min_s, opt.h_max_s
    gstep = opt.growth_step
    watch_slip = ctrl is not None and ctrl.any_slip
    watch = ctrl.watch if ctrl is not None else np.zeros((B, 4))
    step_fn, affine = eng.step, eng.affine
    steps = rejected = forced = growth_limited = 0
    scz = scw = scv = 1.0
    while t < t_end:
        if steps % 16 == 0:
            # error scales per state type, from the largest magnitude in the batch
            mz_, mw_, mv_ = eng.magnitudes(Z, W, V)
            scz = atz + rtol * mz_
            scw = atw + rtol * mw_
            scv = atv + rtol * mv_
        h_try = h if h < hmax else hmax
        if grow > 0.0 and gstep < h_try * grow:
            h_try = max(hmin, gstep / grow)
            growth_limited += 1
        to_break = tb_next - t
        hits = h_try >= to_break * (1 - 1e-9) or to_break - h_try < hmin
        if hits:
            h_try = to_break
        t1 = tb_next if hits else t + h_try
        th1 = affine(th_val, th_slope, t1 - th_t0)
        T1 = affine(T_val, T_slope, t1 - T_t0)
        if sf_tab is not None:
            sf1 = affine(sf_val, sf_slope, t1 - sf_t0)
        zn, wn, vn, ez, ew, ev = step_fn(Z, W, V, fz, fw, fv, h_try, th1, T1, sf1)
        # ROS2 is y + h (3 k1 + k2) / 2; the embedded first-order y + h k1 differs by
        # h (k1 + k2) / 2: the local error estimate
        err = 0.5 * h_try * max(ez / scz, ew / scw, ev / scv)
        if not math.isfinite(err):
            err = 1e6
        fac_h = min(5.0, max(0.2, 0.9 / math.sqrt(err))) if err > 0 else 5.0
        if err > 1.0 and h_try > hmin:
            rejected += 1
            h = max(hmin, h_try * min(fac_h, 0.9))
            continue
        if err > 1.0:
            forced += 1
        steps += 1
        # accept
        t = t1
        Z = zn
        W, V = eng.clamp(wn, vn)
        if not hits or fac_h < 1.0:
            h = h_try * fac_h
        else:
            h = max(h, h_try * fac_h)
        if hits:
            jump = False
            while jth + 1 < n_th and th_tb[jth + 1] <= t:
                jth += 1
                jump = jump or bool(th_tab.disc[jth])
            if tq_tab is not None:
                while jtq + 1 < n_tq and tq_tb[jtq + 1] <= t:
                    jtq += 1
                    jump = jump or bool(tq_tab.disc[jtq])
            if sf_tab is not None:
                while jsf + 1 < n_sf and sf_tb[jsf + 1] <= t:
                    jsf += 1
                    jump = jump or bool(sf_tab.disc[jsf])
            if jump:
                # the inputs jump here: keep the derivative from the left for dense output
                left_over[len(rt)] = eng.rhs(Z, W, V, th1, T1, sf1)
            th_val, th_slope, th_t0 = th_rows[jth], th_slopes[jth], th_tb[jth]
            th0 = affine(th_val, th_slope, t - th_t0)
            if sf_tab is not None:
                sf_val, sf_slope, sf_t0 = sf_rows[jsf], sf_slopes[jsf], sf_tb[jsf]
                sf0 = affine(sf_val, sf_slope, t - sf_t0)
            if tq_tab is not None:
                T_val, T_slope, T_t0 = tq_rows[jtq], tq_slopes[jtq], tq_tb[jtq]
                T0 = affine(T_val, T_slope, t - T_t0)
            elif ctrl is not None and t >= next_tick - 1e-12:
                dt_since = (k_next - k_tick) * P
                k_tick = k_next
                _, wa, va = eng.arrays(Z, W, V)
                sfa = None if sf_tab is None else eng.array4(sf0)
                T_here = tick_T[-1] + (t - tick_t[-1]) * tick_s[-1]
                T_here = np.where(np.abs(T_here) < 1e-9, 0.0, T_here)
                fast = ctrl.slipping(va, wa, sfa)
                k_next = ctrl.next_index(k_tick, fast)
                T_next = ctrl.command(k_tick, k_next, dt_since, va, wa, T_here, sfa)
                S_arr = (T_next - T_here) / ((k_next - k_tick) * P)
                tick_t.append(t)
                tick_T.append(T_here)
                tick_s.append(S_arr)
                T_val, T_slope, T_t0 = eng.native(T_here), eng.native(S_arr), t
                T0 = T_val
                next_tick = k_next * P
            else:
                T0 = T1
            tb_next = next_break()
        else:
            th0, T0, sf0 = th1, T1, sf1
            if watch_slip and not fast and eng.slip_exceeds(W, V, watch, sf0):
                # a wheel starts to slip between slow ticks: tick at the next grid point
                k_soon = math.floor(t / P + 1e-9) + 1
                if k_soon < k_next:
                    k_next = k_soon
                    next_tick = k_next * P
                    fast = True
                    tb_next = next_break()
        fz, fw, fv, grow = eng.point(Z, W, V, th0, T0, sf0, sf_slope)
        rt.append(t)
        rz.append(Z)
        rw.append(W)
        rv.append(V)
        rfz.append(fz)
        rfw.append(fw)
        rfv.append(fv)
        if len(rt) > N or t >= t_end:
            flush(final=t >= t_end)
    wall = time.perf_counter() - wall0

    # -- assemble per-vehicle drives ----------------------------------------------
    th_truth = th_tab.at(t_truth)
    sf_truth = None if sf_tab is None else sf_tab.at(t_truth)
    drives = []
    for b, c in enumerate(cases):
        r_b = float(par.r1[b])
        _, spd_seed, trq_seed = np.random.SeedSequence(c.seed).spawn(3)
        speed, res = measure_speed(c.sensor.speed, r_b, t_speed, out_speed[:, b],
                                   np.random.default_rng(spd_seed))
        torque = measure_torque(c.sensor.torque, t_torque, out_torque[:, b],
                                np.random.default_rng(trq_seed))
        zt, wt, vt, tht = out_truth_z[:, b], out_truth_w[:, b], out_truth_v[:, b], th_truth[:, b]
        sft = np.ones_like(wt) if sf_truth is None else sf_truth[:, b]
        vr_t = (vt[:, None] if sf_truth is None else sft * vt[:, None]) - r_b * wt
        mu = _mu_of(_Par([c]), zt, vr_t, tht)
        truth = Truth(
            t_s=_ro(t_truth.copy()), v_m_s=_ro(vt.copy()), omega_rad_s=_ro(wt.copy()),
            vr_m_s=_ro(vr_t), z_m=_ro(zt.copy()), theta=_ro(tht.copy()), mu=_ro(mu),
            torque_nm=_ro(out_truth_T[:, b].copy()), speed_factor=_ro(sft.copy()),
        )
        stats = {"steps": float(steps), "rejected": float(rejected), "forced": float(forced),
                 "growth_limited": float(growth_limited), "wall_s": wall, "batch": float(B),
                 "engine_python": 1.0 if engine_name == "python" else 0.0}
        drives.append(Drive(speed, torque, truth, c, res, stats))
    return drives


def wheel_index(name: str) -> int:
    """Index of a wheel name (FL, FR, RL, RR)."""
    try:
        return WHEELS.index(name)
    except ValueError:
        raise ValueError(f"unknown wheel {name!r}; wheels are {', '.join(WHEELS)}") from None
