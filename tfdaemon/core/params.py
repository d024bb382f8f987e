"""Physical and observer parameters as frozen dataclasses, in SI units.

Every quantity carries its unit in its name or in its docstring. Nothing here
does I/O; :mod:`tfdaemon.config` builds these from YAML.

References are to Li, Wang, Shan, Zhou, "Design of Tire Fault Observer Based on
Estimation of Tire/Road Friction Conditions" (``../shared/reference``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

GRAVITY_M_S2 = 9.8
"""The paper's gravity constant (Section 4 uses 9.8, not 9.80665)."""


@dataclass(frozen=True)
class TireParams:
    """Lumped LuGre tire/road friction parameters, eqs. (1)-(2) and Table 1.

    Attributes:
        sigma0_per_m: rubber longitudinal stiffness sigma_0 [1/m].
        sigma1_s_per_m: rubber longitudinal damping sigma_1 [s/m].
        sigma2_s_per_m: viscous relative damping sigma_2 [s/m].
        mu_c: normalised Coulomb friction [-].
        mu_s: normalised static friction [-].
        vs_m_s: Stribeck relative velocity v_s [m/s].
    """

    sigma0_per_m: float
    sigma1_s_per_m: float
    sigma2_s_per_m: float
    mu_c: float
    mu_s: float
    vs_m_s: float

    def __post_init__(self) -> None:
        problems = []
        for name in ("sigma0_per_m", "sigma1_s_per_m", "vs_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                problems.append(f"{name} must be > 0, got {v!r}")
        if not (math.isfinite(self.sigma2_s_per_m) and self.sigma2_s_per_m >= 0):
            problems.append(f"sigma2_s_per_m must be >= 0, got {self.sigma2_s_per_m!r}")
        # Remark 1 (i): 1 >= mu_s >= g(vr) >= mu_c >= 0, and g > 0 is needed for phi.
        if not (0 < self.mu_c <= self.mu_s <= 1):
            problems.append(
                f"need 0 < mu_c <= mu_s <= 1 (Remark 1), got mu_c={self.mu_c!r}, mu_s={self.mu_s!r}"
            )
        if problems:
            raise ValueError("; ".join(problems))


@dataclass(frozen=True)
class VehicleParams:
    """Quarter-car / wheel parameters used by eqs. (4)-(8).

    Attributes:
        mass_kg: vehicle mass m [kg]; each wheel carries Fn = m*g/4.
        wheel_radius_m: rolling radius r [m].
        wheel_inertia_kg_m2: wheel (plus driveline share) inertia J [kg m^2].
        sigma_v: rolling-resistance coefficient sigma_v [s/m], as in eq. (4)
            (``m vdot = 4F - sigma_v m g v``).
        track_m, wheelbase_m: the distance between the wheels of an axle and between
            the axles [m]. Not in the paper's quarter car: they fix how much faster the
            outer wheels turn in a curve (:mod:`tfdaemon.core.kinematics`).
    """

    mass_kg: float
    wheel_radius_m: float
    wheel_inertia_kg_m2: float
    sigma_v: float = 0.0
    track_m: float = 1.55
    wheelbase_m: float = 2.7

    def __post_init__(self) -> None:
        problems = []
        for name in ("mass_kg", "wheel_radius_m", "wheel_inertia_kg_m2", "track_m",
                     "wheelbase_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                problems.append(f"{name} must be > 0, got {v!r}")
        if not (math.isfinite(self.sigma_v) and self.sigma_v >= 0):
            problems.append(f"sigma_v must be >= 0, got {self.sigma_v!r}")
        if problems:
            raise ValueError("; ".join(problems))

    @property
    def normal_force_n(self) -> float:
        """Fn = m g / 4 [N], the load on one wheel."""
        return self.mass_kg * GRAVITY_M_S2 / 4.0

    @property
    def alpha_m_s2(self) -> float:
        """alpha = g (1 + m r^2 / (4 J)) [m/s^2], eq. (8)."""
        r = self.wheel_radius_m
        return GRAVITY_M_S2 * (1.0 + self.mass_kg * r * r / (4.0 * self.wheel_inertia_kg_m2))


@dataclass(frozen=True)
class ThetaBand:
    """The normal band of theta and its disturbance model, eq. (3) and rule 2.

    Attributes:
        theta_bar: expected theta (theta-bar) [-].
        dtheta_max: half-width of the normal band, |theta - theta_bar| <= dtheta_max [-].
        tau_per_s: bound on the disturbance |eps| = |theta_dot| <= tau [1/s].
        theta_e_max: bound on the estimation error |theta_e|max used by Theorem 1 [-].
    """

    theta_bar: float
    dtheta_max: float
    tau_per_s: float
    theta_e_max: float

    def __post_init__(self) -> None:
        for name in ("theta_bar", "dtheta_max", "tau_per_s", "theta_e_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")

    @property
    def low(self) -> float:
        return self.theta_bar - self.dtheta_max

    @property
    def high(self) -> float:
        return self.theta_bar + self.dtheta_max


@dataclass(frozen=True)
class ObserverGains:
    """Gains of the adaptive observer (11)-(13).

    Attributes:
        L: observer feedback, 3 entries (eq. 11 uses ``-L (y - y_hat)``) [per eq. 11 units].
        gamma1: adaptation gain of eq. (12) [-].
        k_sgn: gain k of the switching term ``k B sgn(y - y_hat)`` [-]. The paper sets
            k = max 2 theta_max |phi|; see :func:`tfdaemon.core.observer.k_from_bound`.
        boundary_layer_rad_s: width of the boundary layer that replaces sgn(ye) by
            sat(ye / width); 0 keeps the exact (set-valued, implicitly discretised) sgn.
        theta_min, theta_max: projection bounds for theta_hat.
        max_substep_s: the largest integration sub-step; a sample interval is split
            into ceil(dt / max_substep_s) equal sub-steps.
        slip_substep_s: the largest sub-step while the wheel slips (the engine says
            when); 0 uses max_substep_s throughout. At the friction limit the bristle
            and adaptation dynamics are fast enough that 10 ms steps, though stable,
            let theta_hat run to its projection bound and the residual to hundreds of
            rad/s (false alarms); 1 ms steps track them. Outside slip nothing changes.
        adapt_min_slip_m_s: excitation dead-zone of the adaptation law (12): theta_hat
            only moves while |vr_hat| >= this [m/s]. Near zero slip phi is tiny and the
            observer's small steady-state bias would otherwise integrate into theta_hat
            (the dead-zone modification of robust adaptive control). 0 disables it.
        speed_ref_gain_per_s: gain of the vehicle-speed injection
            ``kv (v_ref - v_hat)`` into eq. (11)'s x2 row, with ``v_ref`` r times the
            median wheel speed of the car [1/s]. The paper's observer sees one wheel:
            its v_hat has a mode at about -0.2 1/s for a car (the zero at -g sigma_v)
            and drifts whenever the quarter-car model's deceleration g mu_i is not the
            car's; the other wheels measure that speed. 0 is the paper's observer.
        adapt_bandwidth_per_s: normalised adaptation: eq. (12) becomes
            ``gamma1 phi ye / (1 + kappa phi^2)`` with ``kappa = gamma1 C B / bandwidth``,
            which caps the rate of the adaptation loop (about ``gamma1 phi^2 C B``, 1e7
            1/s for a sliding car wheel) at this bandwidth [1/s]. Without it theta_hat
            jumps to a projection bound in one sample whenever a wheel starts to slide.
            0 is the paper's law.
        grip_bound: the rolling-grip bound (see :mod:`tfdaemon.core.observer`): while
            the engine says the wheel rolls, a theta_hat above
            ``mu_s / ((1 + grip_trigger) |x1_meas|)``
            (``x1_meas`` the bristle friction measured through the wheel equation) is
            set to ``mu_s / ((1 + grip_margin) |x1_meas|)``. False is the paper's
            observer.
        grip_margin: the headroom the bound restores [-]: the model then holds
            ``1 + grip_margin`` times the measured friction.
        grip_trigger: the bound acts once the model could hold less than
            ``1 + grip_trigger`` times the measured friction [-] (0: at the physical
            bound itself; at most grip_margin).
    """

    L: tuple[float, float, float]
    gamma1: float
    k_sgn: float
    theta_min: float
    theta_max: float
    boundary_layer_rad_s: float = 0.0
    max_substep_s: float = 0.005
    slip_substep_s: float = 0.0
    adapt_min_slip_m_s: float = 0.0
    speed_ref_gain_per_s: float = 0.0
    adapt_bandwidth_per_s: float = 0.0
    grip_bound: bool = False
    grip_margin: float = 0.3
    grip_trigger: float = 0.03

    def __post_init__(self) -> None:
        if not (math.isfinite(self.adapt_bandwidth_per_s) and self.adapt_bandwidth_per_s >= 0):
            raise ValueError(
                f"adapt_bandwidth_per_s must be >= 0, got {self.adapt_bandwidth_per_s!r}"
            )
        if not (math.isfinite(self.speed_ref_gain_per_s) and self.speed_ref_gain_per_s >= 0):
            raise ValueError(
                f"speed_ref_gain_per_s must be >= 0, got {self.speed_ref_gain_per_s!r}"
            )
        if not (math.isfinite(self.adapt_min_slip_m_s) and self.adapt_min_slip_m_s >= 0):
            raise ValueError(f"adapt_min_slip_m_s must be >= 0, got {self.adapt_min_slip_m_s!r}")
        if not (math.isfinite(self.grip_margin) and self.grip_margin >= 0):
            raise ValueError(f"grip_margin must be >= 0, got {self.grip_margin!r}")
        if not (math.isfinite(self.grip_trigger) and 0 <= self.grip_trigger <= self.grip_margin):
            raise ValueError(
                f"grip_trigger must be in [0, grip_margin], got {self.grip_trigger!r}"
            )
        if len(self.L) != 3 or not all(math.isfinite(v) for v in self.L):
            raise ValueError(f"L must be 3 finite numbers, got {self.L!r}")
        if not (math.isfinite(self.gamma1) and self.gamma1 > 0):
            raise ValueError(f"gamma1 must be > 0, got {self.gamma1!r}")
        if not (math.isfinite(self.k_sgn) and self.k_sgn >= 0):
            raise ValueError(f"k_sgn must be >= 0, got {self.k_sgn!r}")
        if not (0 < self.theta_min < self.theta_max and math.isfinite(self.theta_max)):
            raise ValueError(
                f"need 0 < theta_min < theta_max, got {self.theta_min!r}, {self.theta_max!r}"
            )
        if not (math.isfinite(self.boundary_layer_rad_s) and self.boundary_layer_rad_s >= 0):
            raise ValueError(
                f"boundary_layer_rad_s must be >= 0, got {self.boundary_layer_rad_s!r}"
            )
        if not (math.isfinite(self.max_substep_s) and 0 < self.max_substep_s <= 0.1):
            raise ValueError(f"max_substep_s must be in (0, 0.1], got {self.max_substep_s!r}")
        if not (
            math.isfinite(self.slip_substep_s)
            and 0 <= self.slip_substep_s <= self.max_substep_s
        ):
            raise ValueError(
                f"slip_substep_s must be in [0, max_substep_s], got {self.slip_substep_s!r}"
            )


@dataclass(frozen=True)
class ModelParams:
    """Everything that fixes the state-space model (9)-(10) of one wheel."""

    tire: TireParams
    vehicle: VehicleParams
    name: str = field(default="custom", compare=False)


# --------------------------------------------------------------------------
# Named parameter sets
# --------------------------------------------------------------------------

#: Table 1 as printed (Triangle Tire Corp. identification).
TABLE1_TIRE = TireParams(
    sigma0_per_m=25.0, sigma1_s_per_m=5.0, sigma2_s_per_m=0.1, mu_c=0.5, mu_s=0.9, vs_m_s=12.5
)

#: The LuGre set that reproduces the matrices printed in Section 4 (paper-notes.md):
#: sigma0 = 20, sigma1 = 5, sigma1 + sigma2 = 5.2, g sigma_v = 4.9, r = 0.25 m.
PAPER_SECTION4 = ModelParams(
    tire=TireParams(
        sigma0_per_m=20.0, sigma1_s_per_m=5.0, sigma2_s_per_m=0.2, mu_c=0.5, mu_s=0.9, vs_m_s=12.5
    ),
    vehicle=VehicleParams(mass_kg=5.0, wheel_radius_m=0.25, wheel_inertia_kg_m2=0.25, sigma_v=0.5),
    name="paper-section4",
)

#: Canudas-de-Wit LuGre tire set (paper-notes.md) for a passenger car.
CANUDAS_DE_WIT_TIRE = TireParams(
    sigma0_per_m=40.0,
    sigma1_s_per_m=4.9487,
    sigma2_s_per_m=0.0018,
    mu_c=0.5,
    mu_s=0.9,
    vs_m_s=12.5,
)

#: A realistic passenger car: 1600 kg, r = 0.3 m, J = 1 kg m^2. sigma_v = 0.0005 s/m is
#: rolling resistance of about 0.012 g at 25 m/s; it also moves the model's second zero
#: from 0 to -g sigma_v = -0.0049, which Theorem 1's LMI needs (a zero on the axis is infeasible).
PASSENGER_CAR = ModelParams(
    tire=CANUDAS_DE_WIT_TIRE,
    vehicle=VehicleParams(
        mass_kg=1600.0, wheel_radius_m=0.3, wheel_inertia_kg_m2=1.0, sigma_v=0.0005
    ),
    name="passenger-car",
)

#: The paper's theta band and disturbance bounds (Section 4).
PAPER_BAND = ThetaBand(theta_bar=2.5, dtheta_max=2.0, tau_per_s=0.1, theta_e_max=0.2)


@dataclass(frozen=True)
class RuleParams:
    """Fault rules 1 and 2 with debounce, latching, excitation gating and staleness.

    Attributes:
        residual_threshold_rad_s: rule 1 fires while |y - y_hat| exceeds this [rad/s]
            (Theorem 1 gives (2/r) dbar; a calibrated value is usually smaller).
        jump_trigger_samples: N consecutive rule-1 violations raise JUMP_FAULT.
        shift_trigger_samples: N consecutive rule-2 violations raise SHIFT_FAULT.
        clear_samples: M consecutive clean samples clear a (non-latched) fault.
        latch: a raised fault stays raised until reset (persisted across restarts).
        excitation_min_slip_m_s: the wheel counts as excited while it slips against the
            other wheels by at least this, |r (omega_median - omega)| [m/s].
        excitation_hold_s: rule 2 keeps judging theta_hat for this long after the
            last excited sample; after that the wheel is UNOBSERVABLE [s].
        stale_timeout_s: no wheel-speed sample for this long makes the wheel STALE [s].
        min_speed_m_s: below this vehicle speed (r times the median wheel speed) neither
            rule is judged and the wheels are UNOBSERVABLE: near standstill slip is
            undefined and the model's g(vr) / |vr| terms carry no information [m/s].
        common_mode_wheels: when this many wheels slipped within the last
            ``common_mode_hold_s`` (ABS or traction control on the whole car, pulling
            away), the per-wheel quarter-car model of eq. (4) does not hold and no
            wheel is judged (they still adapt); a tire fault shows as one wheel
            slipping against the others.
        common_mode_hold_s: the window in which slips of different wheels count
            together [s], at once or in turn: ABS and traction control cycle the
            wheels out of phase, so during a stop one wheel at a time slips alone,
            which alone is what a fault looks like. 0: only slips at the same instant.
        lone_slip_min_s: a wheel slipping alone is confirmed this long after the slip
            began unless another wheel slipped in between (the slip is then a vehicle
            event: one drive wheel a few tens of ms before the other when pulling
            away, the first wheel of an ABS stop) [s]. Rule 1 holds the samples until
            the confirmation and judges them then, in order: the wait delays an alarm
            by this much and loses no sample. 0: judged at once.
        differential_residual: rule 1 compares ``|(y - y_hat)_i - (y - y_hat)_mate|``
            against the threshold, the mate being the other wheel of the same axle, so
            that a bias both wheels of an axle share (drive torque on one axle, the
            vehicle deceleration the quarter-car model gets wrong) cancels.
        arm_learning_s: rule 1 is armed once the wheel has adapted theta_hat for this
            long in all (excited time, summed): before that the residual mostly says
            that theta_hat has not learnt the road yet, not that the tire changed [s].
            0: armed at once (the breakaway test then decides those first slips; it
            finds jumps on wheels that never slipped before within 0.2 s, but in 200
            fault-free hours it gave 40 false alarms against at most 16 with 0.3, with
            the fourth change's engine; not measured since).
        breakaway_dtheta_min: the breakaway test (not in the paper; see
            :mod:`tfdaemon.core.engine`): at its confirmation a lone slip reads the
            theta it broke away at, ``mu_s / max |x1_meas|`` over the last
            ``breakaway_window_s``; when that is less than this above the theta_hat the
            slip began with, the wheel only reached its own limit and rule 1 does not
            judge the slip [-]. A jump fault is a step of theta; the default 0.75 is
            half the smallest one the targets ask for (1.5). 0: every slip is judged.
        breakaway_window_s: how far back the breakaway friction is read [s] (the
            largest ``|x1_meas|`` of the last half to whole window).
        breakaway_drift_per_s: the theta drift allowed between two readings of a wheel
            [1/s]: every slip is read (in vehicle events too), and a lone slip is judged
            only if it also reads ``breakaway_dtheta_min + breakaway_drift_per_s * dt``
            above the wheel's last reading that was no such step, ``dt`` seconds
            before (a step does not move that reference). The default is the paper's
            disturbance bound ``band.tau_per_s`` (0.1): a wheel unseen for a minute
            may meet a road that changed meanwhile. 0: ``breakaway_dtheta_min`` above
            that reading, however old.
        breakaway_step_readings: the breakaway step (not in the paper): this many
            readings of a wheel in a row, lone slips or slips in a vehicle event (ABS),
            that are steps against its reference as above raise JUMP_FAULT; 0: off.
        breakaway_step_at_once_dtheta: a step at least this far above the reference
            (beyond the drift allowance) and above the axle mate's recent reading, if
            there is one, raises the breakaway step's JUMP_FAULT at once, without
            waiting for ``breakaway_step_readings`` [-]; 0: never. The default is the
            smallest jump the targets name (1.5); single steps of healthy wheels
            reached 1.1-1.4 at the end of ABS stops (measured in 113 fault-free
            hours). It is also the size of a gain (``breakaway_gain_readings``).
            A step raised at once (by this, the ratio or the lone step) must have
            been read in a slip that went the way the wheel's torque pushes it (a
            braked wheel slower than the reference speed): one against the torque is
            the reference speed's error while other wheels slip, no breakaway.
        breakaway_step_at_once_ratio: a step at least this fraction of the reference
            above it (beyond the drift allowance), and this fraction of the axle
            mate's recent reading above that, if there is one, raises at once too
            [-]; 0: never. A reading is ``mu_s / max |x1_meas|``: an error of the
            measured friction is a relative error of the reading, so a healthy wheel's
            readings scatter in proportion to its theta. The single steps of healthy
            wheels at the end of ABS stops were 23-29 % of their reference and 15-34 %
            of the mate's reading (113 fault-free hours); the first steps of jumps
            that waited for a second reading in ABS stops were 60-62 %. The default
            is 0.5, between. Before slips against the torque were excluded (above),
            0.5 gave one false alarm in the 200 fault-free hours of the evaluation:
            a healthy rear wheel rolling at the vehicle's speed while both front
            wheels slipped read 4.06, 53 % above its reference of 2.61; with the
            exclusion it gave none.
        breakaway_step_at_once_lone: a step read in a confirmed lone slip (the wheel
            slipping alone, no vehicle event) raises at once. A tire fault shows
            exactly as one wheel slipping alone, and no healthy wheel read a step in
            a lone slip in 113 recorded fault-free hours, nor raised one in the 200
            of the evaluation; the steps that need a second reading are those of ABS
            stops, where every wheel slips.
        breakaway_theta_max: the largest reading that is a grip reading [-]: above it
            (a peak friction below ``mu_s / breakaway_theta_max``, 0.075 for the
            default 12) the wheel slipped carrying next to no friction (an ABS
            release, no torque signal) and the reading changes no reference and
            counts no step. It is not the observer's projection bound
            ``theta_max`` (6): a tire that loses grip on snow reads 5.5-6.5.
        breakaway_band_readings: the breakaway band (not in the paper; rule 2 on the
            readings instead of theta_hat): this many readings of a wheel in a row at
            least ``breakaway_dtheta_min`` above the band (``theta_bar + dtheta_max``)
            raise SHIFT_FAULT, with the axle conditions of the step (the mate's
            latest reading inside that limit and ``breakaway_dtheta_min`` below this
            one); 0: off. A shift drifts faster than ``tau`` but by less than a step
            between two readings, so each reading becomes the reference and the step
            never counts; and in ABS stops rule 2 judges nothing.
        breakaway_gain_readings: the breakaway step the other way (not in the paper):
            this many readings of a wheel in a row that show more grip than its
            reference by ``g + breakaway_drift_per_s * dt`` raise JUMP_FAULT, if the
            axle mate has a reading within ``common_mode_hold_s``, taken after the
            wheel's reference, that was no gain of its own and shows ``g`` less grip
            (a jump down in theta); ``g`` is ``breakaway_step_at_once_dtheta``, at
            least ``breakaway_dtheta_min``; 0: off.
        slide_error: the slide test (not in the paper; see :mod:`tfdaemon.core.engine`,
            "The first slip"): the relative error of the sliding reading
            ``g(|s|) / |x1_meas|`` against the wheel's rolling bound ``mu_s /
            |x1_meas|`` aged by ``tau`` [-]. ``jump_trigger_samples`` readings in a row
            above ``1 + slide_error`` times the bound in a confirmed lone slip raise
            JUMP_FAULT; 0: off.
        sensor_fault_s: a wheel whose speed signal is implausible for this long,
            every sample of it, is in SENSOR_FAULT, and it leaves the state after as
            long with every sample plausible [s]; 0: off. Implausible (see
            :mod:`tfdaemon.core.engine`, "Wheel-speed sensors"): while the others
            move at ``min_speed_m_s`` or more, the wheel reads more than
            ``SENSOR_RATIO_MAX`` (50 %) off the others' median, or the same value
            while their median moved by ``excitation_min_slip_m_s``, and its torque
            of the last ``common_mode_hold_s`` does not push it that way (a braked
            wheel that locks, a driven one that spins, is a slip, and such a sample
            says nothing of the sensor). From the
            first implausible sample on, the wheel is neither adapted nor judged. The
            default, 2 s, is several ABS cycles: a healthy wheel of an ABS car is never
            locked that long.
    """

    residual_threshold_rad_s: float
    jump_trigger_samples: int = 3
    shift_trigger_samples: int = 10
    clear_samples: int = 100
    latch: bool = True
    excitation_min_slip_m_s: float = 0.5
    excitation_hold_s: float = 0.5
    stale_timeout_s: float = 0.1
    min_speed_m_s: float = 3.0
    common_mode_wheels: int = 2
    common_mode_hold_s: float = 1.0
    lone_slip_min_s: float = 0.15
    differential_residual: bool = True
    arm_learning_s: float = 0.3
    breakaway_dtheta_min: float = 0.75
    breakaway_window_s: float = 0.3
    breakaway_drift_per_s: float = 0.1
    breakaway_step_readings: int = 2
    breakaway_step_at_once_dtheta: float = 1.5
    breakaway_step_at_once_ratio: float = 0.5
    breakaway_step_at_once_lone: bool = True
    breakaway_theta_max: float = 12.0
    breakaway_band_readings: int = 2
    breakaway_gain_readings: int = 1
    slide_error: float = 0.1
    sensor_fault_s: float = 2.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.residual_threshold_rad_s) and self.residual_threshold_rad_s > 0):
            raise ValueError(
                f"residual_threshold_rad_s must be > 0, got {self.residual_threshold_rad_s!r}"
            )
        for name in (
            "jump_trigger_samples",
            "shift_trigger_samples",
            "clear_samples",
            "common_mode_wheels",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        for name in ("breakaway_step_readings", "breakaway_band_readings",
                     "breakaway_gain_readings"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
        for name in (
            "excitation_min_slip_m_s",
            "excitation_hold_s",
            "stale_timeout_s",
            "min_speed_m_s",
            "arm_learning_s",
            "common_mode_hold_s",
            "lone_slip_min_s",
            "breakaway_dtheta_min",
            "breakaway_drift_per_s",
            "breakaway_step_at_once_dtheta",
            "breakaway_step_at_once_ratio",
            "slide_error",
            "sensor_fault_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        for name in ("breakaway_window_s", "breakaway_theta_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
