r"""The adaptive tire/road observer, eqs. (11)-(13), discretised.

Continuous form (Section 3)
---------------------------
.. math::

    \dot{\hat x} = A\hat x + B\hat\theta\varphi(\hat x) - L(y-\hat y)
                   + kB\,\mathrm{sgn}(y-\hat y) + E u_T \tag{11}

    \dot{\hat\theta} = \gamma_1\,\varphi(\hat x)\,(y-\hat y) \tag{12}

    \hat y = C\hat x \tag{13}

with ``u_T = r T / J`` (T the brake torque [N m]) and ``y = omega`` [rad/s].

Why a plain explicit scheme fails
---------------------------------
Three time scales are far faster than an ABS frame period (10-20 ms):

* the linear part: for a passenger car A has an eigenvalue near -1790 1/s;
* the bristles: ``dx1/dt`` contains ``-sigma0 theta |x3|/g(x3) x1``, a decay rate
  that grows with slip (about 3000 1/s at 10 m/s of slip on snow);
* the adaptation loop (12): with gamma1 = 20000 its rate is about
  ``gamma1 * phi^2 * C B`` (``C B`` = 5800 1/s for the car), 1e8 1/s at
  ``phi = 1``. Explicit Euler at 1 ms diverges within tens of milliseconds.

The scheme used here
--------------------
The augmented state ``xi = [x1, x2, x3, theta_hat]`` is advanced with a
*linearly implicit (Rosenbrock-) Euler* step of size ``h``:

.. math::

    (I - hJ)\,\Delta = h\,\bigl(f(\xi_k) + k\,[B;0]\,s\bigr), \qquad
    \xi_{k+1} = \xi_k + \Delta

where ``J = df/dxi`` is the exact Jacobian of (11)-(12) without the switching
term, evaluated at ``xi_k``. For a linear system this is backward Euler: it is
L-stable, so every fast mode above is damped for any ``h`` instead of blowing up.
It costs one 4x4 solve per sub-step, done by block elimination of theta_hat
(``J_theta,theta = 0``) and Cramer's rule on the 3x3 Schur complement, in
straight-line float arithmetic (no numpy: on 3-vectors its call overhead costs
more than the arithmetic).

The switching term ``k B sgn(y - y_hat)`` is discretised *implicitly*
(Acary & Brogliato, 2010): ``s`` is the value of ``sgn`` at the new output error.
Because ``Delta`` is affine in ``s``, the new error is ``ye' = a - s b`` with
``a = ye - C Delta_0`` and ``b = C Delta_1``, and the set-valued equation
``s in sgn(ye')`` has the closed-form solution ``s = clip(a / b, -1, 1)``:
the sliding mode holds ``ye' = 0`` exactly, without the chattering an explicit
sgn gives at a 10 ms period. With a boundary layer of width ``eps`` (sgn
replaced by ``sat(ye / eps)``) the solution is ``s = clip(a / (b + eps), -1, 1)``;
``eps = 0`` is the exact sgn.

After each sub-step theta_hat is projected onto ``[theta_min, theta_max]``
(parameter projection), and the states onto the physically admissible box
``|x1| <= X1_MAX``, ``|x2|, |x3| <= V_MAX_M_S`` (the true ``|x1| = sigma0 |z|``
never exceeds ``mu_s / theta``). This keeps the estimate bounded and finite for
every input in the physical range and every ``dt`` (see the property tests).

The rolling-grip bound (not in the paper)
-----------------------------------------
Eq. (12) learns theta only from slip (``phi -> 0`` as ``vr -> 0``, and the engine
gates it to excited samples), so between slips theta_hat keeps whatever value it
had: theta_bar at start-up, 2.5 for the car, which is 0.36 of grip on a dry road
that gives 0.9. In a hard stop the model wheel then breaks away where the real one
rolls, and y_hat drifts by hundreds of rad/s. The measurements rule that out:

* **The bristle friction is measured.** mu = x1 + sigma1 zdot - sigma2 vr and
  x1 = sigma0 z (eqs. 1-2) give ``(sigma1 / sigma0) x1' = mu + sigma2 vr - x1``
  exactly, in every regime: x1 is mu through a first-order lag with
  ``tau1 = sigma1 / sigma0`` (0.12 s for the car). mu comes from the wheel
  equation ``J omega_dot = -r mu Fn - T``, i.e. ``mu = -(u_T + r omega_dot) /
  (alpha - g)`` (``alpha - g = r^2 Fn / J``), with ``omega_dot`` the finite
  difference of the last two samples and ``u_T`` the mean over the interval.
  So ``x1_meas`` is ``mu + sigma2 vr`` through the exact discretised lag, with
  the slip the engine measures against its reference speed (``vr = v_ref - r
  omega``; left out without a reference). The viscous term is below 1e-2 at the
  slips of ABS (below 5 m/s), but a wheel spinning up on snow (40-150 m/s of slip at
  a launch below the slip controller's speed) carries 0.07-0.28 of it, as much as
  the bristle's own 0.13: taken for bristle friction it read a theta 25-45 % low,
  the grip reference of two false breakaway-step alarms (docs/history.md, entry
  13). The lag matters: in an ABS re-apply ``|mu|`` reaches 1.1 on a dry road (the
  sigma1 zdot transient) while ``|x1|`` stays below 0.9.
* **A lost torque frame measures nothing.** ``u_T`` is the torque over the
  interval; when the engine holds a torque over lost frames (``torque_fresh``
  False) ``x1_meas`` is held, and the next interval takes the torque at its end.
* **Nor does a wheel at rest.** A locked wheel's brake holds it with whatever torque
  the road's friction needs, up to the pressure's: the torque measured is a bound,
  not the torque. An interval with an end below ``AT_REST_M_S`` under a brake torque
  that can hold the wheel there (``AT_REST_HOLD_MU``) holds ``x1_meas``; one that
  starts at rest with the brake released (an ABS release after a lock) is the road
  spinning the wheel up, and a driven wheel pulling away from rest is the drive
  torque: both are measured.
* **x1 is bounded by the road.** ``|z| <= mu_s / (theta sigma0)`` is invariant for
  eq. (1) (Canudas de Wit et al., 1995), so ``|x1| <= mu_s / theta`` always, and a
  measured ``x1_meas`` proves ``theta <= mu_s / |x1_meas|``.
* **The model needs headroom.** The model's own x1 has the same lag, so a
  theta_hat that is only just allowed lets the model wheel break away at the same
  moment, and a sliding LuGre wheel keeps sliding (its friction falls towards
  mu_c / theta). So once the model could hold less than ``1 + t`` times the
  measured friction (``t = grip_trigger``, 0.03), theta_hat is set with
  ``grip_margin`` (``m``, 0.3) of headroom:

  .. math::

      (1 + t)\,\hat\theta\,|x_{1,\mathrm{meas}}| > \mu_s \;\Rightarrow\;
      \hat\theta \leftarrow \frac{\mu_s}{(1 + m)\,|x_{1,\mathrm{meas}}|}

  and the model again holds ``1 + m`` times the measured friction. A theta_hat with
  more headroom than ``t`` is left alone: a wheel that runs near its limit without
  slipping (before an ABS cycle ``|x1|`` reaches 95 % of ``mu_s / theta``) must not
  pull a correct theta_hat down. (Measured on the shipped scenarios and the
  evaluation matrix: ``t`` 0 lets the model break away, as does ``m`` 0.1; ``t``
  above 0.05 pulls a correct theta_hat down in paper-shift's ABS cycles.)
* **Only while rolling.** The engine applies it only while it measures the wheel
  rolling (slip below the excitation threshold); a slipping wheel is left to
  eq. (12).

Like every projection here the bound never raises theta_hat. It lowers it only
from within ``t`` of what the road proves, to no less than ``(1 + t) / (1 + m)``
of the road's theta (the next slip corrects that); it cannot hide a loss of grip,
which makes the wheel slip. ``grip_bound: false`` is the paper's observer.

Sample intervals come from timestamps: ``dt`` is split into
``n = ceil(dt / max_substep_s)`` equal sub-steps. Between the previous and the
newest sample, ``y`` and ``u`` follow a first-order hold (``y`` taken at the end
of each sub-step, ``u`` at its middle): an ABS modulates brake torque at
1e4 N m/s, and holding the newest torque over a 10 ms frame would put half a
frame of that ramp, about 30 m/s^2 of wheel acceleration, into the model
(``foh=False`` holds the newest sample instead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from .model import StateSpace
from .params import ObserverGains

V_MAX_M_S: Final = 150.0
"""Bound on |v_hat| and |vr_hat| [m/s] (540 km/h): the admissible box of x2, x3."""

AT_REST_M_S: Final = 0.5
"""A wheel turning slower than this [m/s at its rim] may be at rest (wheel-speed sensors
read 0 below 1.5-3 km/h, 0.4-0.8 m/s), and held by its brake if one acts: the brake's
torque then is a reaction up to the pressure's torque, not the torque the wheel
equation needs. So an interval with an end below it under a brake torque of
AT_REST_HOLD_MU or more there measures no friction (the wheel may have stopped within
it, or started within it). A front wheel locked on snow "carried" 0.37 of friction on
its brake pressure where the road gave 0.23; a wheel that locked for a sample on a dry
road "carried" +1.29, the wrong sign. A driven wheel pulling away from rest, or one
released at rest, is held by nothing: measured."""

AT_REST_HOLD_MU: Final = 0.05
"""... the brake torque, as friction (``T / (r Fn)``), that may hold a wheel at rest:
with less (an ABS release) nothing holds it and the road's friction spins it up, which
the wheel equation measures. 0.05 is the least friction a road gives (polished ice)."""

X1_MAX_FACTOR: Final = 2.0
"""|x1_hat| <= X1_MAX_FACTOR * mu_s / theta_min: twice the physical bristle bound."""


@dataclass(frozen=True)
class ObserverModel:
    """Everything one observer step needs, as plain floats (fast scalar code).

    Built by :meth:`from_design`. ``a_ij`` are the entries of A, ``b_i`` of B,
    ``c2, c3`` of C (``c1 = 0``), ``l_i`` of L, all in the units of eqs. (9)-(11).
    """

    a11: float
    a12: float
    a13: float
    a21: float
    a22: float
    a23: float
    a31: float
    a32: float
    a33: float
    b1: float
    b2: float
    b3: float
    c2: float
    c3: float
    l1: float
    l2: float
    l3: float
    u_per_torque: float
    mu_c: float
    dmu: float  # mu_s - mu_c
    inv_vs: float  # 1 / v_s
    gamma1: float
    k_sgn: float
    eps_bl: float
    theta_min: float
    theta_max: float
    x1_max: float
    max_substep_s: float
    r_m: float
    adapt_min_slip_m_s: float = 0.0
    slip_substep_s: float = 0.0
    foh: bool = True
    speed_ref_gain_per_s: float = 0.0
    adapt_kappa: float = 0.0
    sigma1: float = 0.0
    sigma2: float = 0.0
    g_m_s2: float = 9.8
    mu_s: float = 0.0
    inv_alpha_minus_g: float = 0.0  # 1 / (a31 - a21) = J / (r^2 Fn) [s^2/m]
    grip_tau_s: float = 0.0  # the x1 measurement's lag sigma1 / sigma0 [s]; 0 = not measured
    grip_margin: float = 0.0
    grip_trigger: float = 0.0
    grip_bound_on: bool = True  # the rolling-grip bound acts on theta_hat (when measured)

    @classmethod
    def from_design(cls, ss: StateSpace, gains: ObserverGains) -> ObserverModel:
        A, B, C = ss.A, ss.B, ss.C
        if abs(C[0]) > 0:
            raise ValueError("C must have C[0] = 0 (y = (x2 - x3) / r)")
        t = ss.tire
        a = [float(v) for v in A.ravel()]
        return cls(
            a11=a[0], a12=a[1], a13=a[2],
            a21=a[3], a22=a[4], a23=a[5],
            a31=a[6], a32=a[7], a33=a[8],
            b1=float(B[0]), b2=float(B[1]), b3=float(B[2]),
            c2=float(C[1]),
            c3=float(C[2]),
            l1=float(gains.L[0]), l2=float(gains.L[1]), l3=float(gains.L[2]),
            u_per_torque=float(ss.u_per_torque),
            mu_c=t.mu_c,
            dmu=t.mu_s - t.mu_c,
            inv_vs=1.0 / t.vs_m_s,
            gamma1=gains.gamma1,
            k_sgn=gains.k_sgn,
            eps_bl=gains.boundary_layer_rad_s,
            theta_min=gains.theta_min,
            theta_max=gains.theta_max,
            x1_max=X1_MAX_FACTOR * t.mu_s / gains.theta_min,
            max_substep_s=gains.max_substep_s,
            r_m=ss.r_m,
            adapt_min_slip_m_s=gains.adapt_min_slip_m_s,
            slip_substep_s=gains.slip_substep_s,
            speed_ref_gain_per_s=gains.speed_ref_gain_per_s,
            adapt_kappa=(
                gains.gamma1 * ss.CB / gains.adapt_bandwidth_per_s
                if gains.adapt_bandwidth_per_s > 0
                else 0.0
            ),
            sigma1=t.sigma1_s_per_m,
            sigma2=t.sigma2_s_per_m,
            mu_s=t.mu_s,
            inv_alpha_minus_g=1.0 / (float(A[2, 0]) - float(A[1, 0])),
            grip_tau_s=t.sigma1_s_per_m / t.sigma0_per_m,
            grip_margin=gains.grip_margin,
            grip_trigger=gains.grip_trigger,
            grip_bound_on=gains.grip_bound,
        )


def k_from_bound(theta_max: float, phi_max: float) -> float:
    """The paper's switching gain k = max 2 theta_max |phi| for a bound on |phi|."""
    return 2.0 * theta_max * phi_max


# -- the kernel ---------------------------------------------------------------
#
# ``_substep`` is written once, on Python floats, with every annotation a plain
# ``float``: interpreted it costs a few microseconds; built with mypyc (see
# setup.py and :mod:`tfdaemon._pure`) the same source becomes C on unboxed
# doubles, about 15x faster, with no JIT (the unit sets MemoryDenyWriteExecute).


def _clip_scalar(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


def _sign_scalar(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def _where_scalar(c: bool, a: float, b: float) -> float:
    return a if c else b


_TINY: Final = 1e-300


def _substep(
    m: ObserverModel,
    x1: float,
    x2: float,
    x3: float,
    th: float,
    y: float,
    u: float,
    h: float,
    gate: float = 1.0,
    vref: float = 0.0,
    kv: float = 0.0,
) -> tuple[float, float, float, float, float]:
    """One linearly implicit Euler sub-step of (11)-(12); returns (x1, x2, x3, th, ye).

    ``u`` is u_T = r T / J [m/s^2], ``y`` the measured omega [rad/s], ``h`` [s].
    ``gate`` (0 or 1) switches the adaptation law (12) off or on from outside: the
    engine opens it only while the wheel is measurably excited (slips against the
    others), see :mod:`tfdaemon.core.engine`.
    ``ye`` is the output error y - C x_hat at the end of the sub-step [rad/s].
    """
    ax3 = abs(x3)
    q = math.sqrt(ax3 * m.inv_vs)
    e = math.exp(-q)
    g = m.mu_c + m.dmu * e  # g(x3), eq. (1)
    inv_g = 1.0 / g
    fv = ax3 * inv_g  # f(x3) = |x3| / g(x3)
    # f'(x3) = sgn(x3) [1/g + (mu_s - mu_c) e^{-q} q / (2 g^2)],  q = sqrt(|x3|/vs)
    dfv = _sign_scalar(x3) * (inv_g + m.dmu * e * q * 0.5 * inv_g * inv_g)
    ph = fv * x1  # phi(x_hat)
    dph1 = fv  # dphi/dx1
    dph3 = x1 * dfv  # dphi/dx3
    ye = y - (m.c2 * x2 + m.c3 * x3)  # y - y_hat, eq. (13)

    # f(xi) without the switching term:  A x + B th phi - L ye + E u ;  gamma1 phi ye
    tph = th * ph
    f1 = m.a11 * x1 + m.a12 * x2 + m.a13 * x3 + m.b1 * tph - m.l1 * ye
    f2 = m.a21 * x1 + m.a22 * x2 + m.a23 * x3 + m.b2 * tph - m.l2 * ye + kv * (vref - x2)
    f3 = m.a31 * x1 + m.a32 * x2 + m.a33 * x3 + m.b3 * tph - m.l3 * ye + u
    # Excitation dead-zone on the adaptation: theta is only learnt while the wheel slips.
    # Normalised adaptation (Ioannou & Sun, Robust Adaptive Control, 4.3): gamma1 /
    # (1 + kappa phi^2) caps the loop rate gamma1 phi^2 CB of (12) at gamma1 CB / kappa.
    excited = 1.0 if ax3 >= m.adapt_min_slip_m_s else 0.0
    gam = (m.gamma1 * gate) * excited / (1.0 + m.adapt_kappa * ph * ph)
    f4 = gam * ph * ye

    # Jacobian blocks.  J_xx = A + L C + th B (grad phi)^T ;  J_xth = B phi ;
    # J_thx = gamma1 (ye grad phi - phi C)  (C = [0, c2, c3]) ;  J_thth = 0.
    tb1, tb2, tb3 = th * m.b1, th * m.b2, th * m.b3
    j11 = m.a11 + tb1 * dph1
    j12 = m.a12 + m.l1 * m.c2
    j13 = m.a13 + m.l1 * m.c3 + tb1 * dph3
    j21 = m.a21 + tb2 * dph1
    j22 = m.a22 + m.l2 * m.c2 - kv
    j23 = m.a23 + m.l2 * m.c3 + tb2 * dph3
    j31 = m.a31 + tb3 * dph1
    j32 = m.a32 + m.l3 * m.c2
    j33 = m.a33 + m.l3 * m.c3 + tb3 * dph3
    w1 = gam * (ye * dph1)
    w2 = gam * (-ph * m.c2)
    w3 = gam * (ye * dph3 - ph * m.c3)

    # Eliminate theta: M = [[I - h Jxx, -h B phi], [-h w^T, 1]].
    # Schur complement G = I - h Jxx - h^2 phi B w^T  (3x3).
    h2p = h * h * ph
    g11 = 1.0 - h * j11 - h2p * m.b1 * w1
    g12 = -h * j12 - h2p * m.b1 * w2
    g13 = -h * j13 - h2p * m.b1 * w3
    g21 = -h * j21 - h2p * m.b2 * w1
    g22 = 1.0 - h * j22 - h2p * m.b2 * w2
    g23 = -h * j23 - h2p * m.b2 * w3
    g31 = -h * j31 - h2p * m.b3 * w1
    g32 = -h * j32 - h2p * m.b3 * w2
    g33 = 1.0 - h * j33 - h2p * m.b3 * w3
    # Cofactors (adjugate) and determinant, Cramer's rule.
    k11 = g22 * g33 - g23 * g32
    k12 = g13 * g32 - g12 * g33
    k13 = g12 * g23 - g13 * g22
    k21 = g23 * g31 - g21 * g33
    k22 = g11 * g33 - g13 * g31
    k23 = g13 * g21 - g11 * g23
    k31 = g21 * g32 - g22 * g31
    k32 = g12 * g31 - g11 * g32
    k33 = g11 * g22 - g12 * g21
    det = g11 * k11 + g12 * k21 + g13 * k31
    # Guard a (practically impossible) singular Schur complement.
    inv_det = 1.0 / _where_scalar(abs(det) > 1e-12, det, 1e-12)

    # Right-hand side without switching: h f_x + h B phi * h f4 ;  G dx0 = r0.
    hf4 = h * f4
    hp = h * ph
    r1 = h * f1 + hp * m.b1 * hf4
    r2 = h * f2 + hp * m.b2 * hf4
    r3 = h * f3 + hp * m.b3 * hf4
    d1 = (k11 * r1 + k12 * r2 + k13 * r3) * inv_det
    d2 = (k21 * r1 + k22 * r2 + k23 * r3) * inv_det
    d3 = (k31 * r1 + k32 * r2 + k33 * r3) * inv_det
    dth = hf4 - h * (w1 * d1 + w2 * d2 + w3 * d3)
    # Response to the switching term with s = 1:  G dx1 = h k B.
    hk = h * m.k_sgn
    s1 = (k11 * m.b1 + k12 * m.b2 + k13 * m.b3) * (hk * inv_det)
    s2 = (k21 * m.b1 + k22 * m.b2 + k23 * m.b3) * (hk * inv_det)
    s3 = (k31 * m.b1 + k32 * m.b2 + k33 * m.b3) * (hk * inv_det)
    sth = -h * (w1 * s1 + w2 * s2 + w3 * s3)
    # Implicit sgn: ye' = a - s b, s = sat(ye'/eps) in [-1, 1]  =>  s = clip(a / (b + eps)).
    a = ye - (m.c2 * d2 + m.c3 * d3)
    b = m.c2 * s2 + m.c3 * s3
    s = _clip_scalar(a / max(b + m.eps_bl, _TINY), -1.0, 1.0)

    x1n = _clip_scalar(x1 + d1 + s * s1, -m.x1_max, m.x1_max)
    x2n = _clip_scalar(x2 + d2 + s * s2, -V_MAX_M_S, V_MAX_M_S)
    x3n = _clip_scalar(x3 + d3 + s * s3, -V_MAX_M_S, V_MAX_M_S)
    thn = _clip_scalar(th + dth + s * sth, m.theta_min, m.theta_max)  # projection
    yen = y - (m.c2 * x2n + m.c3 * x3n)
    return x1n, x2n, x3n, thn, yen


class WheelObserver:
    """The observer of one wheel on Python floats (the daemon's path).

    Attributes:
        x1, x2_m_s, x3_m_s: x_hat = [sigma0 z_hat, v_hat, vr_hat].
        theta_hat: the estimate of theta.
        residual_rad_s: y - y_hat after the last step.
        x1_meas: the bristle friction sigma0 z measured through the wheel equation
            (for the rolling-grip bound and the engine's breakaway test; measured
            whether or not the bound is on, 0 when ``grip_tau_s`` is 0).
        grip_bounds: how many times the rolling-grip bound lowered theta_hat.
    """

    __slots__ = (
        "_torque_held", "_u_prev", "_vr_prev", "_y_prev", "grip_bounds", "m", "mu_meas",
        "residual_rad_s", "theta_hat", "x1", "x1_meas", "x2_m_s", "x3_m_s",
    )

    def __init__(self, model: ObserverModel, theta0: float, omega0_rad_s: float = 0.0) -> None:
        self.m = model
        self.theta_hat = _clip_scalar(theta0, model.theta_min, model.theta_max)
        self.x1 = 0.0
        self.x2_m_s = model.r_m * omega0_rad_s
        self.x3_m_s = 0.0
        self.residual_rad_s = 0.0
        self.x1_meas = 0.0
        self.mu_meas = 0.0
        self.grip_bounds = 0
        self._y_prev: float | None = None
        self._u_prev: float | None = None
        self._vr_prev: float | None = None
        self._torque_held = False

    def resync(self, omega_rad_s: float) -> None:
        """Restart x_hat from a measurement (after a gap); theta_hat is kept."""
        self.x1 = 0.0
        self.x2_m_s = self.m.r_m * omega_rad_s
        self.x3_m_s = 0.0
        self.residual_rad_s = 0.0
        self.x1_meas = 0.0
        self.mu_meas = 0.0
        self._y_prev = self._u_prev = self._vr_prev = None

    def step(
        self,
        dt_s: float,
        omega_rad_s: float,
        torque_nm: float,
        adapt: bool = True,
        vref_m_s: float | None = None,
        slipping: bool = False,
        rolling: bool = False,
        torque_fresh: bool = True,
    ) -> float:
        """Advance by ``dt_s`` to a sample (omega, T); returns the residual y - y_hat [rad/s].

        ``dt_s <= 0`` (a repeated timestamp) only refreshes the residual. ``adapt``
        False freezes theta_hat for this interval (no excitation). ``vref_m_s`` is
        the vehicle reference speed from the other wheels (None: no injection).
        ``slipping`` (the engine measures slip) selects the finer ``slip_substep_s``
        when it is set. ``rolling`` (the engine measures no slip) applies the
        rolling-grip bound to theta_hat before the interval is integrated.
        ``torque_fresh`` False: the torque is a held value (a torque frame was lost),
        so the interval measures no friction (``x1_meas`` is held, and the next
        interval takes its torque from its own end only).
        """
        m = self.m
        x1, x2, x3, th = self.x1, self.x2_m_s, self.x3_m_s, self.theta_hat
        u = m.u_per_torque * torque_nm
        if not dt_s > 0.0:
            self.residual_rad_s = omega_rad_s - (m.c2 * x2 + m.c3 * x3)
            return self.residual_rad_s
        hmax = m.slip_substep_s if slipping and m.slip_substep_s > 0.0 else m.max_substep_s
        n = max(1, math.ceil(dt_s / hmax - 1e-9))
        h = dt_s / n
        ye = 0.0
        gate = 1.0 if adapt else 0.0
        kv = m.speed_ref_gain_per_s if vref_m_s is not None else 0.0
        vref = vref_m_s if vref_m_s is not None else 0.0
        y0, u0 = self._y_prev, self._u_prev
        if y0 is None or u0 is None or not m.foh:
            y0, u0 = omega_rad_s, u
        dy, du = omega_rad_s - y0, u - u0
        if m.grip_tau_s > 0.0:
            vr_meas = None if vref_m_s is None else vref_m_s - m.r_m * omega_rad_s
            th = self._grip_bound(th, rolling, dt_s, omega_rad_s, u, vr_meas, torque_fresh)
        for j in range(n):
            # First-order hold between the previous and this sample: y at the end of
            # the sub-step, u at its middle (exact for a torque ramp).
            yj = y0 + dy * ((j + 1) / n)
            uj = u0 + du * ((j + 0.5) / n)
            x1, x2, x3, th, ye = _substep(
                m, x1, x2, x3, th, yj, uj, h, gate, vref, kv
            )
        self.x1, self.x2_m_s, self.x3_m_s, self.theta_hat = x1, x2, x3, th
        self.residual_rad_s = ye
        self._y_prev, self._u_prev = omega_rad_s, u
        return ye

    def _grip_bound(
        self, th: float, rolling: bool, dt_s: float, omega_rad_s: float, u: float,
        vr_m_s: float | None = None, fresh: bool = True,
    ) -> float:
        """Measure x1 (always) and apply the grip bound on theta_hat when it is on (see
        the module doc); returns the new th. ``vr_m_s``: the measured slip ``v_ref - r
        omega`` at this sample (None: no reference speed, the viscous term is left out).
        ``fresh`` False: the torque is held over a lost frame; nothing is measured."""
        m = self.m
        y0, u0 = self._y_prev, self._u_prev
        vr0 = self._vr_prev
        self._vr_prev = vr_m_s
        held = self._torque_held
        self._torque_held = not fresh
        if y0 is None or u0 is None or not fresh:
            return th
        rest = AT_REST_M_S / m.r_m
        hold = AT_REST_HOLD_MU / m.inv_alpha_minus_g  # that friction as u (T / (r Fn))
        if (abs(y0) < rest and u0 >= hold) or (abs(omega_rad_s) < rest and u >= hold):
            return th  # (the wheel may be held by its brake; module doc)
        if held:
            u0 = u  # the interval began on a held torque: take the one at its end
        # mu from the wheel equation over the interval: -(u + r omega_dot) / (alpha - g)
        mu = -(0.5 * (u0 + u) + m.r_m * (omega_rad_s - y0) / dt_s) * m.inv_alpha_minus_g
        # x1 = sigma0 z obeys tau1 x1' = mu + sigma2 vr - x1 exactly (tau1 = sigma1 /
        # sigma0; eqs. 1-2: mu = x1 + sigma1 zdot - sigma2 vr), vr over the interval
        drive = mu
        if vr_m_s is not None:
            drive += m.sigma2 * (vr_m_s if vr0 is None else 0.5 * (vr0 + vr_m_s))
        a = 1.0 - math.exp(-dt_s / m.grip_tau_s)
        x1 = self.x1_meas + a * (drive - self.x1_meas)
        self.x1_meas = x1
        self.mu_meas = mu
        lim = abs(x1)
        if rolling and m.grip_bound_on and th * lim * (1.0 + m.grip_trigger) > m.mu_s:
            th = max(m.mu_s / (lim * (1.0 + m.grip_margin)), m.theta_min)  # with headroom
            self.grip_bounds += 1
        return th

    @property
    def mu_hat(self) -> float:
        """mu_hat = x1 + sigma1 zdot - sigma2 x3 with sigma1 zdot = -sigma1 (x3 + theta phi)."""
        m = self.m
        x3 = self.x3_m_s
        return self.x1 - m.sigma1 * (x3 + self.theta_hat * self.phi) - m.sigma2 * x3

    @property
    def phi(self) -> float:
        """phi(x_hat), the regressor of theta: zero when the wheel does not slip."""
        m = self.m
        ax3 = abs(self.x3_m_s)
        g = m.mu_c + m.dmu * math.exp(-math.sqrt(ax3 * m.inv_vs))
        return ax3 / g * self.x1
