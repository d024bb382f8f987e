r"""The lumped LuGre tire/road model and its state-space form, eqs. (1)-(10).

Coordinates (Section 3): :math:`x_1 = \sigma_0 z`, :math:`x_2 = v`,
:math:`x_3 = v_r = v - r\omega` (``vr > 0`` is braking).

.. math::

    \dot x = A x + B\,\theta\,\varphi(x) + E u_T, \qquad y = C x = \omega \tag{9, 10}

    \varphi(x) = \frac{|x_3|}{g(x_3)}\,x_1, \qquad
    g(v_r) = \mu_c + (\mu_s - \mu_c)\,e^{-\sqrt{|v_r / v_s|}}

with ``u_T = r T / J`` and ``T`` the brake torque on the wheel [N m] (positive
brakes, negative drives); see ``paper-notes.md`` for the derivation of the sign.

.. math::

    A = \begin{bmatrix} 0 & 0 & -\sigma_0 \\
                        g & -g\sigma_v & -g(\sigma_1+\sigma_2) \\
                        \alpha & -g\sigma_v & -\alpha(\sigma_1+\sigma_2) \end{bmatrix},\;
    B = \begin{bmatrix} -\sigma_0 \\ -g\sigma_1 \\ -\alpha\sigma_1 \end{bmatrix},\;
    C = \begin{bmatrix} 0 & 1/r & -1/r \end{bmatrix},\;
    E = \begin{bmatrix} 0 \\ 0 \\ 1 \end{bmatrix}

``A[1, 0] = +g`` is what eq. (7) gives; the paper's printed A has ``-9.8`` there.
The printed matrices are kept verbatim (:data:`PAPER_P_PRINTED`, :func:`paper_printed`) for
the reproduction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .params import GRAVITY_M_S2, ModelParams, TireParams

FloatArray = npt.NDArray[np.float64]


def stribeck_g(tire: TireParams, vr_m_s: float) -> float:
    """g(vr) = mu_c + (mu_s - mu_c) exp(-sqrt(|vr / vs|)) [-], eq. (1)."""
    return tire.mu_c + (tire.mu_s - tire.mu_c) * math.exp(-math.sqrt(abs(vr_m_s) / tire.vs_m_s))


def phi(tire: TireParams, x1: float, x3_m_s: float) -> float:
    """phi(x) = |x3| / g(x3) * x1 [m/s], the regressor of theta in eq. (9)."""
    return abs(x3_m_s) / stribeck_g(tire, x3_m_s) * x1


def friction_coefficient(tire: TireParams, theta: float, z_m: float, vr_m_s: float) -> float:
    """mu = F / Fn = sigma0 z + sigma1 zdot - sigma2 vr [-], eqs. (1)-(2)."""
    zdot = -vr_m_s - theta * tire.sigma0_per_m * abs(vr_m_s) / stribeck_g(tire, vr_m_s) * z_m
    return tire.sigma0_per_m * z_m + tire.sigma1_s_per_m * zdot - tire.sigma2_s_per_m * vr_m_s


def steady_state_mu(tire: TireParams, theta: float, vr_m_s: float) -> float:
    """Steady-state friction mu_ss(vr) = -sgn(vr) g(vr)/theta - sigma2 vr [-].

    With zdot = 0 in eq. (1), z = -sgn(vr) g(vr) / (theta sigma0). The peak
    |mu| is about mu_s / theta: that is the friction limit the demanded force
    must exceed before the wheel slips (and theta becomes observable).
    """
    s = 1.0 if vr_m_s > 0 else (-1.0 if vr_m_s < 0 else 0.0)
    return -s * stribeck_g(tire, vr_m_s) / theta - tire.sigma2_s_per_m * vr_m_s


@dataclass(frozen=True)
class StateSpace:
    """The matrices of eqs. (9)-(10) for one wheel.

    Attributes:
        A: (3, 3) system matrix.
        B: (3,) direction of theta * phi(x).
        C: (3,) output row, y = omega [rad/s].
        E: (3,) input direction of u_T = r T / J [m/s^2].
        r_m: rolling radius [m] (the rule-1 threshold is (2/r) dbar).
        tire: the LuGre parameters for g(vr); None for the printed paper matrices,
            which come with the Table 1 Stribeck curve.
        u_per_torque: r / J [1/(kg m)], so u_T = u_per_torque * T.
        name: where the matrices come from.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    E: FloatArray
    r_m: float
    tire: TireParams
    u_per_torque: float
    name: str

    @property
    def CB(self) -> float:
        """C B, which must be > 0 for (18) to have a solution with gamma2 > 0."""
        return float(self.C @ self.B)


def state_space(params: ModelParams) -> StateSpace:
    """Build A, B, C, E of eqs. (9)-(10) from physical parameters (``A[1,0] = +g``)."""
    t, veh = params.tire, params.vehicle
    g = GRAVITY_M_S2
    a = veh.alpha_m_s2
    s01 = t.sigma1_s_per_m + t.sigma2_s_per_m
    gsv = g * veh.sigma_v
    r = veh.wheel_radius_m
    A = np.array(
        [
            [0.0, 0.0, -t.sigma0_per_m],  # eq. (6)
            [g, -gsv, -g * s01],  # eq. (7): +g x1
            [a, -gsv, -a * s01],  # eq. (8)
        ]
    )
    B = np.array([-t.sigma0_per_m, -g * t.sigma1_s_per_m, -a * t.sigma1_s_per_m])
    C = np.array([0.0, 1.0 / r, -1.0 / r])
    E = np.array([0.0, 0.0, 1.0])
    return StateSpace(
        A=A,
        B=B,
        C=C,
        E=E,
        r_m=r,
        tire=t,
        u_per_torque=r / veh.wheel_inertia_kg_m2,
        name=params.name,
    )


# --------------------------------------------------------------------------
# The paper's printed Section 4 numbers, verbatim.
# --------------------------------------------------------------------------

PAPER_A = np.array([[0.0, 0.0, -20.0], [-9.8, -4.9, -50.96], [12.86, -4.9, -66.88]])
PAPER_B = np.array([-20.0, -49.0, -64.21])
PAPER_C = np.array([0.0, 4.0, -4.0])
#: The paper's P as printed (its digits say how far each entry may be rounded).
PAPER_P_PRINTED: tuple[tuple[str, ...], ...] = (
    ("1.0", "0.1", "-0.3872"),
    ("0.1", "1.0", "-0.8552"),
    ("-0.3872", "-0.8552", "0.8342"),
)
PAPER_P = np.array([[float(x) for x in row] for row in PAPER_P_PRINTED])
PAPER_L = np.array([5.0, 0.0, 5.0])
#: The printed "Q" is in fact (A+LC)^T P + P (A+LC) = -Q (negative diagonal).
PAPER_MINUS_Q = np.array(
    [[-11.92, -7.14, 7.65], [-7.14, -31.63, 28.39], [7.65, 28.39, -26.82]]
)


def paper_printed() -> StateSpace:
    """The Section 4 matrices exactly as printed (with ``A[1,0] = -9.8``).

    The Stribeck curve is Table 1's (mu_c 0.5, mu_s 0.9, vs 12.5); r = 0.25 m
    follows from the printed C = [0, 4, -4]; the input scale is r / J = 1.
    """
    from .params import PAPER_SECTION4

    return StateSpace(
        A=PAPER_A.copy(),
        B=PAPER_B.copy(),
        C=PAPER_C.copy(),
        E=np.array([0.0, 0.0, 1.0]),
        r_m=0.25,
        tire=PAPER_SECTION4.tire,
        u_per_torque=PAPER_SECTION4.vehicle.wheel_radius_m
        / PAPER_SECTION4.vehicle.wheel_inertia_kg_m2,
        name="paper-printed",
    )
