r"""Observer gains for Theorem 1: verification, the bound dbar, and an LMI design.

Theorem 1 of the paper asks for ``L``, ``P = P^T > 0``, ``Q = Q^T > 0`` and
``gamma2 > 0`` with

.. math::

    -Q = (A + LC)^T P + P (A + LC) \tag{17}

    P B = \gamma_2 C^T \tag{18}

and then bounds the observer error by ``dbar`` (rule 1 threshold ``(2/r) dbar``).
``C`` and ``L`` are stored as 1-D arrays of 3 entries; ``LC`` means the 3x3
outer product ``np.outer(L, C)``.

What is here:

* :func:`verify_gains` checks (17)-(18) for given ``L``, ``P`` (no optimisation).
* :func:`theorem1_bound` evaluates dbar as printed in Theorem 1, and the value
  the proof's own ``r1, r2, r3`` give through Lemma 1 (they differ; see there).
* :func:`invariant_zeros`, :func:`precheck`: the structural conditions without
  which (17)-(18) have no solution for any ``L``; :func:`dbar_floor`, the dbar no
  gains can beat (set by the zero nearest the imaginary axis).
* :func:`design_gains` solves the LMI with cvxpy (optional extra
  ``tfdaemon[design]``; imported lazily) and searches for a small dbar.
* :func:`evaluate_gains` wraps given gains in the same :class:`Design` record.
* :func:`design_report` turns a :class:`Design` into plain JSON-able data.

Nothing here prints, reads files or imports anything but numpy at module level.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from tfdaemon.errors import DesignError

from .model import FloatArray, StateSpace
from .params import ThetaBand

ComplexArray = npt.NDArray[np.complex128]

#: Objectives understood by :func:`design_gains`.
OBJECTIVES: tuple[str, ...] = ("printed", "lemma")

_INSTALL_HINT = "install tfdaemon[design] (pip install 'tfdaemon[design]': cvxpy and clarabel)"


# --------------------------------------------------------------------------
# Verification of given gains, (17)-(18)
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GainCheck:
    """The outcome of :func:`verify_gains`.

    Attributes:
        L: (3,) observer feedback.
        P: (3, 3) Lyapunov matrix (its symmetric part, as used for every figure).
        gamma2: the gamma2 used: as given, or the least-squares fit of ``P B = gamma2 C^T``.
        gamma2_fitted: True when gamma2 was fitted rather than given.
        Q: ``-((A+LC)^T P + P (A+LC))``.
        eig_P, eig_Q: eigenvalues of P and Q, ascending.
        eig_A_LC: eigenvalues of A + LC (complex), sorted by real part.
        pb_residual: ``||P B - gamma2 C^T|| / ||P B||``.
        p_pos_def, q_pos_def: lambda_min > 0 of P, Q.
        pb_ok: ``pb_residual <= tol``.
        gamma2_pos: gamma2 > 0.
        tol: the tolerance pb_ok was judged with.
        reasons: why the check fails, in words (empty when :attr:`ok`).
    """

    L: FloatArray
    P: FloatArray
    gamma2: float
    gamma2_fitted: bool
    Q: FloatArray
    eig_P: FloatArray
    eig_Q: FloatArray
    eig_A_LC: ComplexArray
    pb_residual: float
    p_pos_def: bool
    q_pos_def: bool
    pb_ok: bool
    gamma2_pos: bool
    tol: float
    reasons: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """(17)-(18) hold: P > 0, Q > 0, gamma2 > 0 and P B = gamma2 C^T within tol."""
        return not self.reasons


def _vec3(x: object, name: str) -> FloatArray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise DesignError(f"{name} must be 3 finite numbers, got {x!r}")
    return a


def _mat3(x: object, name: str) -> FloatArray:
    a = np.asarray(x, dtype=float)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise DesignError(f"{name} must be a finite 3x3 matrix, got shape {a.shape}")
    return a


def closed_loop(ss: StateSpace, L: npt.ArrayLike) -> FloatArray:
    """A + L C, the observer error dynamics of eq. (14) (L C is the outer product)."""
    return np.asarray(ss.A, dtype=float) + np.outer(_vec3(L, "L"), _vec3(ss.C, "C"))


def verify_gains(
    ss: StateSpace,
    L: npt.ArrayLike,
    P: npt.ArrayLike,
    gamma2: float | None = None,
    tol: float = 1e-6,
) -> GainCheck:
    """Check Theorem 1's conditions (17)-(18) for given gains; never raises on failure.

    Args:
        ss: the model (A, B, C).
        L: (3,) observer feedback; the error dynamics are A + L C.
        P: (3, 3) candidate Lyapunov matrix.
        gamma2: the gamma2 of (18); None fits it by least squares,
            ``gamma2 = (P B) . C / (C . C)``.
        tol: bound on the relative residual ``||P B - gamma2 C^T|| / ||P B||``.

    Returns:
        A :class:`GainCheck`; ``check.ok`` is False with ``check.reasons`` saying why
        when a condition fails. Positivity is strict (lambda_min > 0), with no margin.
    """
    Lv = _vec3(L, "L")
    Pm = _mat3(P, "P")
    B = _vec3(ss.B, "B")
    C = _vec3(ss.C, "C")
    reasons: list[str] = []
    asym = float(np.linalg.norm(Pm - Pm.T))
    if asym > 1e-9 * max(float(np.linalg.norm(Pm)), 1e-300):
        reasons.append(
            f"P is not symmetric (||P - P^T|| = {asym:.3g}); its symmetric part was used"
        )
    Ps = 0.5 * (Pm + Pm.T)
    Acl = closed_loop(ss, Lv)
    Q = -(Acl.T @ Ps + Ps @ Acl)
    Q = 0.5 * (Q + Q.T)
    eig_P = np.asarray(np.linalg.eigvalsh(Ps), dtype=np.float64)
    eig_Q = np.asarray(np.linalg.eigvalsh(Q), dtype=np.float64)
    ev = np.linalg.eigvals(Acl).astype(np.complex128)
    eig_A_LC = ev[np.lexsort((ev.imag, ev.real))]
    PB = Ps @ B
    fitted = gamma2 is None
    g2 = float(PB @ C / (C @ C)) if gamma2 is None else float(gamma2)
    nPB = float(np.linalg.norm(PB))
    res = float(np.linalg.norm(PB - g2 * C)) / nPB if nPB > 0 else math.inf
    p_pd = bool(eig_P[0] > 0)
    q_pd = bool(eig_Q[0] > 0)
    pb_ok = bool(res <= tol)
    g2_pos = bool(math.isfinite(g2) and g2 > 0)
    if not p_pd:
        reasons.append(f"P is not positive definite (lambda_min(P) = {eig_P[0]:.4g})")
    if not q_pd:
        stab = "" if np.all(eig_A_LC.real < 0) else "; A + LC is not even Hurwitz"
        reasons.append(
            f"Q = -((A+LC)^T P + P(A+LC)) is not positive definite "
            f"(lambda_min(Q) = {eig_Q[0]:.4g}){stab}: (17) fails"
        )
    if not pb_ok:
        reasons.append(
            f"P B != gamma2 C^T: relative residual {res:.3g} > tol {tol:.3g} with "
            f"gamma2 = {g2:.6g}{' (least-squares fit)' if fitted else ''}: (18) fails"
        )
    if not g2_pos:
        reasons.append(f"gamma2 must be > 0, got {g2:.6g}")
    return GainCheck(
        L=Lv,
        P=Ps,
        gamma2=g2,
        gamma2_fitted=fitted,
        Q=Q,
        eig_P=eig_P,
        eig_Q=eig_Q,
        eig_A_LC=eig_A_LC,
        pb_residual=res,
        p_pos_def=p_pd,
        q_pos_def=q_pd,
        pb_ok=pb_ok,
        gamma2_pos=g2_pos,
        tol=float(tol),
        reasons=tuple(reasons),
    )


def printed_half_units(printed: Sequence[Sequence[str]]) -> FloatArray:
    """Half a unit of the last digit of each printed number: how far the printed
    value may be from the one it was rounded from ("-0.3872" 0.00005, "1.0" 0.05,
    "5" 0.5; an exponent counts: "1e-3" 0.0005)."""

    def half(text: str) -> float:
        t = text.strip().lower()
        mant, _, exp = t.partition("e")
        decimals = len(mant.partition(".")[2])
        return 0.5 * 10.0 ** (-decimals + (int(exp) if exp else 0))

    return np.array([[half(x) for x in row] for row in printed], dtype=float)


@dataclass(frozen=True, eq=False)
class RoundingCheck:
    """(18) judged against the precision a P is printed with (:func:`pb_to_printed_precision`).

    Attributes:
        B: the B used.
        residual: ``P B - gamma2 C^T`` (3,).
        allowed: per component, the most that rounding P's entries (by ``half_units``)
            can move ``P B``: ``sum_j half_units[k, j] |B_j|``.
        holds: every ``|residual_k| <= allowed_k``.
        worst: ``max_k |residual_k| / allowed_k``.
    """

    B: FloatArray
    residual: FloatArray
    allowed: FloatArray
    holds: bool
    worst: float


def pb_to_printed_precision(
    ss: StateSpace, P: npt.ArrayLike, gamma2: float, half_units: npt.ArrayLike
) -> RoundingCheck:
    """Whether ``P B = gamma2 C^T`` (18) holds as far as the printed digits of P can
    tell: a P printed to a few digits meets (18) only to their rounding. If the exact
    P met it, the printed one is off it by ``-(dP B)`` with ``|dP_kj| <= half_units[k,
    j]``, so component k by at most ``sum_j half_units[k, j] |B_j|`` (B and C taken
    as given). A residual beyond that is no rounding."""
    Pm = _mat3(P, "P")
    B = _vec3(ss.B, "B")
    C = _vec3(ss.C, "C")
    h = _mat3(half_units, "half_units")
    residual = 0.5 * (Pm + Pm.T) @ B - float(gamma2) * C
    allowed = np.abs(h) @ np.abs(B)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(allowed > 0, np.abs(residual) / allowed,
                         np.where(residual == 0, 0.0, np.inf))
    worst = float(np.max(ratio))
    return RoundingCheck(B=B, residual=residual, allowed=allowed, holds=bool(worst <= 1.0),
                         worst=worst)


# --------------------------------------------------------------------------
# Theorem 1's bound
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Bound:
    """dbar of Theorem 1 and the rule-1 threshold.

    Attributes:
        dbar: Theorem 1 as printed (primary).
        dbar_lemma: what the proof's r1, r2, r3 give through Lemma 1.
        residual_threshold: ``(2 / r) dbar`` [rad/s], rule 1.
        residual_threshold_lemma: ``(2 / r) dbar_lemma`` [rad/s].
        valid: False when lambda_min(P) or lambda_min(Q) is not > 0 (then both are inf).
    """

    dbar: float
    dbar_lemma: float
    residual_threshold: float
    residual_threshold_lemma: float
    valid: bool


def theorem1_bound(
    eig_P: npt.ArrayLike,
    eig_Q: npt.ArrayLike,
    gamma1: float,
    gamma2: float,
    band: ThetaBand,
    r_m: float,
) -> Bound:
    r"""dbar of Theorem 1 and the rule-1 threshold ``(2/r) dbar``.

    With ``a = 4 |theta_e|max tau``, ``b = 4 |theta_e|max^2``, ``lP``/``LP`` the
    smallest/largest eigenvalue of P and ``lQ`` the smallest of Q:

    * printed (Theorem 1, primary):
      ``dbar^2 = (LP a + b) / (lP lQ) * gamma2 / gamma1``.
    * from the proof through Lemma 1 (``dbar_lemma``): the proof takes
      ``r1(s) = lP s^2``, ``r2(s) = LP s^2 + (gamma2/gamma1) b`` and
      ``r3(s) = lQ s^2 - (gamma2/gamma1) a``. ``r3`` vanishes at
      ``c^2 = (gamma2/gamma1) a / lQ``, and Lemma 1's ``d0 = r1^{-1}(r2(c))`` gives
      ``dbar_lemma^2 = (gamma2/gamma1) (LP a / lQ + b) / lP``.

    The two differ only in the ``b`` term: the printed formula divides it by
    ``lQ`` as well, which Lemma 1 does not. So the printed value is the smaller
    one when ``lQ > 1`` (it then claims more than the proof shows) and the larger
    one when ``lQ < 1`` (the paper's case, 0.062 against 0.057). The lemma value is
    invariant under the scaling ``(P, L P, gamma2) -> s (P, L P, gamma2)`` that maps
    solutions of (17)-(18) to solutions; the printed one is not (it falls towards
    its ``a`` term as ``s`` grows), which is why :func:`design_gains` has to fix a
    normalisation. When lambda_min of P or Q is not positive the bound does not
    exist: both values are ``inf`` and ``valid`` is False.
    """
    eP = np.sort(np.asarray(eig_P, dtype=float).reshape(-1))
    eQ = np.sort(np.asarray(eig_Q, dtype=float).reshape(-1))
    if eP.size == 0 or eQ.size == 0:
        raise DesignError("theorem1_bound needs the eigenvalues of P and Q")
    if not (gamma1 > 0 and math.isfinite(gamma1)):
        raise DesignError(f"gamma1 must be > 0, got {gamma1!r}")
    if not (r_m > 0 and math.isfinite(r_m)):
        raise DesignError(f"wheel radius must be > 0, got {r_m!r}")
    lP, LP, lQ = float(eP[0]), float(eP[-1]), float(eQ[0])
    if not (lP > 0 and lQ > 0 and gamma2 > 0 and math.isfinite(gamma2)):
        return Bound(math.inf, math.inf, math.inf, math.inf, valid=False)
    te, tau = band.theta_e_max, band.tau_per_s
    a = 4.0 * te * tau
    b = 4.0 * te * te
    k = gamma2 / gamma1
    dbar = math.sqrt((LP * a + b) / (lP * lQ) * k)
    dbar_lemma = math.sqrt(k * (LP * a / lQ + b) / lP)
    return Bound(
        dbar=dbar,
        dbar_lemma=dbar_lemma,
        residual_threshold=2.0 / r_m * dbar,
        residual_threshold_lemma=2.0 / r_m * dbar_lemma,
        valid=True,
    )


# --------------------------------------------------------------------------
# Structural pre-checks
# --------------------------------------------------------------------------


def invariant_zeros(ss: StateSpace) -> ComplexArray:
    """Transmission (invariant) zeros of (A, B, C), sorted by real part.

    They are the finite generalized eigenvalues of the pencil
    ``[[A, B], [C, 0]] - s [[I, 0], [0, 0]]``. scipy (a dependency of cvxpy) is used
    when present; otherwise, for ``C B != 0``, the equivalent zero dynamics
    ``N^T (A - B C A / (C B)) N`` with ``N`` an orthonormal basis of ker C.
    """
    A = np.asarray(ss.A, dtype=float)
    B = _vec3(ss.B, "B")
    C = _vec3(ss.C, "C")
    n = A.shape[0]
    try:
        import scipy.linalg as sla
    except ImportError:  # pragma: no cover - scipy comes with cvxpy
        sla = None
    if sla is not None:
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A
        M[:n, n] = B
        M[n, :n] = C
        N = np.zeros((n + 1, n + 1))
        N[:n, :n] = np.eye(n)
        w = np.asarray(sla.eigvals(M, N), dtype=np.complex128)
        scale = 1.0 + float(np.linalg.norm(A)) + float(np.linalg.norm(B)) * float(np.linalg.norm(C))
        w = w[np.isfinite(w)]
        w = w[np.abs(w) < 1e8 * scale]
    else:  # pragma: no cover
        cb = float(C @ B)
        if cb == 0:
            raise DesignError("C B = 0: relative degree > 1; (18) has no solution with gamma2 > 0")
        _, _, vt = np.linalg.svd(C.reshape(1, -1))
        Nk = vt[1:].T
        w = np.linalg.eigvals(Nk.T @ (A - np.outer(B, C @ A) / cb) @ Nk).astype(np.complex128)
    return w[np.lexsort((w.imag, w.real))]


def dbar_floor(
    ss: StateSpace, band: ThetaBand, gamma1: float, zeros: npt.ArrayLike | None = None
) -> float:
    r"""A lower bound on dbar (printed and Lemma 1 alike) that no L, P, gamma2 can beat.

    (18) fixes the Rayleigh quotient of P along B: ``B^T P B / |B|^2 = gamma2 C B /
    |B|^2 =: p*``, so ``lambda_min(P) <= p*``. With ``beta = lambda_min(Q) / (2
    lambda_max(P))``, ``Q >= 2 beta P`` and (17)-(18) still hold (non-strictly) for
    ``A + LC + beta I``, whose zeros are those of (A, B, C) shifted by ``beta``; a
    positive real system has no zeros in the open right half plane, so
    ``beta <= zeta = min |Re z|`` over the invariant zeros. Hence
    ``lambda_min(Q) <= 2 zeta lambda_max(P)`` and both forms of Theorem 1 give

    .. math::

        \bar d^2 \ge \frac{4 |\theta_e|_{max} \tau \, |B|^2}{2 \zeta \gamma_1 \, C B}

    (gamma2 cancels). A zero close to the imaginary axis (the LuGre model's
    ``-g sigma_v``) therefore sets a floor on the rule-1 threshold ``(2/r) dbar``
    that only a larger gamma1, a smaller tau or |theta_e|max, or a different model
    can lower. Returns ``inf`` if a zero has ``Re >= 0`` or ``C B <= 0``.
    """
    B = _vec3(ss.B, "B")
    cb = float(_vec3(ss.C, "C") @ B)
    z = invariant_zeros(ss) if zeros is None else np.asarray(zeros, dtype=np.complex128)
    if not cb > 0:
        return math.inf
    zeta = float(np.min(-z.real)) if z.size else math.inf
    if not zeta > 0:
        return math.inf
    a = 4.0 * band.theta_e_max * band.tau_per_s
    return math.sqrt(a * float(B @ B) / (2.0 * zeta * gamma1 * cb))


def precheck(ss: StateSpace) -> ComplexArray:
    """Raise :class:`DesignError` if (17)-(18) cannot hold for any L; return the zeros.

    (17)-(18) say that ``(A + LC, B, C)`` is strictly positive real with the
    storage function ``x^T P x / gamma2``. That needs ``C B = B^T P B / gamma2 > 0``
    and every invariant zero in the open left half plane; output injection ``L C``
    does not move the zeros, so no L can repair either.
    """
    cb = float(_vec3(ss.C, "C") @ _vec3(ss.B, "B"))
    if not cb > 0:
        raise DesignError(
            f"C B = {cb:.6g} <= 0 for model {ss.name!r}: (18) P B = gamma2 C^T with P > 0 gives "
            "C B = B^T P B / gamma2 > 0, so no P, gamma2 > 0 exist (check the sign of C, B or "
            "of the wheel radius)"
        )
    z = invariant_zeros(ss)
    scale = 1.0 + float(np.linalg.norm(ss.A))
    bad = z[z.real >= -1e-12 * scale]
    if bad.size:
        zs = ", ".join(f"{v.real:.6g}{v.imag:+.6g}j" for v in bad)
        raise DesignError(
            f"model {ss.name!r} has invariant zero(s) {zs} with real part >= 0: (17)-(18) make "
            "(A+LC, B, C) strictly positive real, which needs every zero of (A, B, C) in the "
            "open left half plane, and L cannot move zeros. For the LuGre model one zero is "
            "-g*sigma_v: give the vehicle a rolling resistance sigma_v > 0"
        )
    return z


# --------------------------------------------------------------------------
# The design record
# --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Design:
    """Gains with everything Theorem 1 says about them.

    Produced by :func:`design_gains` (``designed=True``, always ``check.ok``) or by
    :func:`evaluate_gains` (``designed=False``, given gains, possibly failing).

    Attributes:
        ss: the model the gains are for.
        band: theta band and disturbance bounds used for dbar.
        gamma1: adaptation gain of eq. (12).
        L, P, gamma2, Q, eig_P, eig_Q, eig_A_LC: as in :class:`GainCheck`.
        dbar, dbar_lemma, residual_threshold: as in :class:`Bound`.
        check: the full :func:`verify_gains` result.
        bound: the full :func:`theorem1_bound` result.
        zeros: invariant zeros of (A, B, C).
        dbar_floor: :func:`dbar_floor`, the best dbar any gains could reach.
        designed: True for an LMI design, False for given gains.
        objective: the design objective ("printed", "lemma"), or "given".
        solver: the solver of the accepted solution ("CLARABEL", "SCS"), or "given".
        solve_time_s: wall time of the whole design (not counting importing cvxpy).
        n_solves: LMI solves made.
        lambda_max_bound: the bound m on lambda_max(P) of the chosen search step.
        pole_radius: the radius the eigenvalues of A + LC were held inside [1/s].
        notes: remarks on the result (e.g. "the optimum is at the search's upper end").
    """

    ss: StateSpace
    band: ThetaBand
    gamma1: float
    L: FloatArray
    P: FloatArray
    gamma2: float
    Q: FloatArray
    eig_P: FloatArray
    eig_Q: FloatArray
    eig_A_LC: ComplexArray
    dbar: float
    dbar_lemma: float
    residual_threshold: float
    check: GainCheck
    bound: Bound
    zeros: ComplexArray
    dbar_floor: float
    designed: bool
    objective: str
    solver: str
    solve_time_s: float
    n_solves: int
    lambda_max_bound: float
    pole_radius: float
    notes: tuple[str, ...] = ()


def _make_design(
    ss: StateSpace,
    band: ThetaBand,
    gamma1: float,
    check: GainCheck,
    zeros: ComplexArray,
    **meta: Any,
) -> Design:
    bound = theorem1_bound(check.eig_P, check.eig_Q, gamma1, check.gamma2, band, ss.r_m)
    return Design(
        ss=ss,
        band=band,
        gamma1=float(gamma1),
        L=check.L,
        P=check.P,
        gamma2=check.gamma2,
        Q=check.Q,
        eig_P=check.eig_P,
        eig_Q=check.eig_Q,
        eig_A_LC=check.eig_A_LC,
        dbar=bound.dbar,
        dbar_lemma=bound.dbar_lemma,
        residual_threshold=bound.residual_threshold,
        check=check,
        bound=bound,
        zeros=zeros,
        dbar_floor=dbar_floor(ss, band, gamma1, zeros),
        **meta,
    )


def evaluate_gains(
    ss: StateSpace,
    band: ThetaBand,
    gamma1: float,
    L: npt.ArrayLike,
    P: npt.ArrayLike,
    gamma2: float | None = None,
    tol: float = 1e-6,
) -> Design:
    """Wrap given gains (e.g. the paper's L and P) in a :class:`Design` without redesigning.

    Unlike :func:`design_gains` this does not raise when (17)-(18) fail: look at
    ``design.check.ok`` / ``design.check.reasons``; dbar is ``inf`` when P or Q
    is not positive definite.
    """
    check = verify_gains(ss, L, P, gamma2, tol)
    try:
        zeros = invariant_zeros(ss)
    except DesignError:  # pragma: no cover - only without scipy and with C B = 0
        zeros = np.zeros(0, dtype=np.complex128)
    return _make_design(
        ss,
        band,
        gamma1,
        check,
        zeros,
        designed=False,
        objective="given",
        solver="given",
        solve_time_s=0.0,
        n_solves=0,
        lambda_max_bound=float(check.eig_P[-1]),
        pole_radius=float(np.max(np.abs(check.eig_A_LC))),
    )


# --------------------------------------------------------------------------
# LMI design
# --------------------------------------------------------------------------


def _import_cvxpy() -> Any:
    try:
        import cvxpy as cp
    except ImportError as err:
        raise DesignError(f"gain design needs cvxpy: {_INSTALL_HINT} ({err})") from err
    return cp


def _affine_p_basis(B: FloatArray, C: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``X0`` and ``U`` with ``{P = P^T : P B = g C^T} = {g X0 + U S U^T : S = S^T}``.

    ``X0 = (C B^T + B C^T)/|B|^2 - (B.C) B B^T/|B|^4`` is the minimum-norm symmetric
    solution of ``X B = C^T``; ``U`` (3x2) is an orthonormal basis of B's orthogonal
    complement, so ``U S U^T B = 0``. With this parametrisation (18) holds exactly
    (to rounding) whatever the solver returns.
    """
    bb = float(B @ B)
    X0 = (np.outer(C, B) + np.outer(B, C)) / bb - float(B @ C) * np.outer(B, B) / bb**2
    _, _, vt = np.linalg.svd(B.reshape(1, -1))
    return X0, vt[1:].T.copy()


def _solvers(solver: str | None) -> list[str]:
    """The solvers to try, in order: the one asked for, else Clarabel then SCS."""
    return [solver.upper()] if solver else ["CLARABEL", "SCS"]


def _solve(problem: Any, solvers: Sequence[str], failures: list[str]) -> tuple[str, int]:
    """Solve ``problem`` with the first of ``solvers`` that reaches an optimum.

    Returns (the solver's name, or "" when none did; the number of attempts). A
    solver's error or odd status is appended to ``failures`` and the next one is tried;
    a certificate of infeasibility ends the search quietly (another solver will not
    find a solution either; the caller reports it).
    """
    tries = 0
    for s in solvers:
        tries += 1
        try:
            with warnings.catch_warnings():
                # cvxpy warns "Solution may be inaccurate"; verify_gains judges instead.
                warnings.simplefilter("ignore")
                problem.solve(solver=s)
        except Exception as err:  # cvxpy.SolverError and solver-specific errors
            failures.append(f"{s}: {type(err).__name__}: {err}")
            continue
        if problem.status in ("optimal", "optimal_inaccurate"):
            return s, tries
        if problem.status in ("infeasible", "infeasible_inaccurate"):
            return "", tries
        failures.append(f"{s}: status {problem.status}")
    return "", tries


def design_gains(
    ss: StateSpace,
    band: ThetaBand,
    gamma1: float,
    *,
    gamma2: float | None = None,
    objective: str = "printed",
    pole_radius: float | None = None,
    pole_radius_factor: float = 2.0,
    search_decades: float = 4.0,
    grid_per_decade: int = 3,
    refine_steps: int = 10,
    gain_slack: float = 0.005,
    p_min: float | None = None,
    solver: str | None = None,
    tol: float = 1e-6,
) -> Design:
    r"""Design L, P, gamma2 for Theorem 1 by LMI, aiming at a small dbar.

    **The LMI.** With ``Y = P L``, (17) is ``A^T P + P A + C^T Y^T + Y C = -Q``,
    linear in ``(P, Y)``. Each step solves, for a fixed bound ``m``::

        maximise   objective(p, q)
        subject to A^T P + P A + C^T Y^T + Y C <= -q I,   q > 0
                   p I <= P <= m I,                       p >= p_min
                   P B = gamma2 C^T                       (exact, see below)
                   [[-rho P, P A + Y C], [(P A + Y C)^T, -rho P]] <= 0

    and recovers ``L = P^{-1} Y``. The last constraint (a disk region LMI, Chilali &
    Gahinet) keeps every eigenvalue of ``A + LC`` inside ``|s| <= rho``; without it
    the search below runs off to an infinitely fast observer (lambda_min(Q) grows
    with ||L||). rho is ``pole_radius`` or ``pole_radius_factor`` times the spectral
    radius of A; ``math.inf`` drops the constraint.

    **Normalisation.** ``(P, Y, gamma2) -> s (P, Y, gamma2)`` maps solutions to
    solutions. The printed dbar is not invariant under it: it falls monotonically
    with ``s`` towards its ``4 |theta_e|max tau`` term, so "minimise the printed
    dbar" has no minimiser unless the scale is fixed. We fix gamma2 (default 1, the
    paper's choice; ``gamma2=`` overrides). Then (18) is affine in P alone and is
    imposed exactly through ``P = gamma2 X0 + U S U^T`` (``S`` 2x2 symmetric), so the
    reported P satisfies (18) to rounding and no polishing of the equality is needed.

    **The search.** For fixed ``m`` the printed ``dbar^2 = (gamma2/gamma1)
    (LP a + b) / (lP lQ)`` is at most ``(gamma2/gamma1)(m a + b)/(p q)``, so each
    step maximises the geometric mean ``sqrt(p q)`` (concave). With
    ``objective="lemma"`` each step minimises ``(m a / (p q) + b / p)`` instead
    (convex, the Lemma 1 value). The bound m is searched on a log grid from
    ``p* = gamma2 C B / |B|^2`` (the Rayleigh quotient of P along B, fixed by (18);
    lambda_min(P) <= p* <= lambda_max(P), so m < p* is infeasible) up to
    ``p* 10^search_decades``, ``grid_per_decade`` points a decade, then refined by
    ``refine_steps`` golden-section steps (in log m) around the best grid point; the
    true dbar of every step's (L, P) is evaluated and the best kept. One LMI solve
    per step; cvxpy compiles the problem once (m is a parameter).

    **Gain clean-up.** The maximiser of each step is not unique in Y (many L give
    the same p, q), so a last solve at the chosen m minimises ``L^T P L`` (via the
    Schur complement of ``[[P, Y], [Y^T, t]]``) while keeping p and q within a
    fraction ``gain_slack`` of their optimum; its result is kept only if its dbar
    is within ``gain_slack`` (relative) of the best.

    **Acceptance.** The result goes through :func:`verify_gains` (P > 0, Q > 0,
    relative (18) residual <= tol); a design that fails it is never returned.

    Args:
        ss: the model; :func:`precheck` runs first (C B > 0, zeros in the open LHP).
        band: |theta_e|max and tau enter dbar.
        gamma1: adaptation gain of eq. (12); enters dbar only.
        gamma2: the normalisation of (18); None means 1.0.
        objective: "printed" (Theorem 1 as printed) or "lemma".
        pole_radius: bound on |eig(A + LC)| [1/s]; None uses ``pole_radius_factor``.
        pole_radius_factor: rho as a multiple of max |eig(A)| when pole_radius is None.
        search_decades, grid_per_decade, refine_steps: the search over m.
        gain_slack: relative slack the gain clean-up may spend; 0 skips it.
        p_min: lower bound on lambda_min(P); None means ``1e-9 p*``.
        solver: "CLARABEL" or "SCS"; None tries Clarabel, then SCS.
        tol: (18) residual tolerance for the acceptance check.

    Raises:
        DesignError: cvxpy missing; C B <= 0; a zero with Re >= 0; no step feasible;
            every solver failed; or the best solution failed verification.
    """
    if objective not in OBJECTIVES:
        raise DesignError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    if not (gamma1 > 0 and math.isfinite(gamma1)):
        raise DesignError(f"gamma1 must be > 0, got {gamma1!r}")
    g2 = 1.0 if gamma2 is None else float(gamma2)
    if not (g2 > 0 and math.isfinite(g2)):
        raise DesignError(f"gamma2 must be > 0, got {gamma2!r}")
    if not (search_decades > 0 and grid_per_decade >= 1 and refine_steps >= 0):
        raise DesignError("search_decades must be > 0, grid_per_decade >= 1, refine_steps >= 0")
    zeros = precheck(ss)
    cp = _import_cvxpy()
    t0 = time.perf_counter()

    A = np.asarray(ss.A, dtype=float)
    B = _vec3(ss.B, "B")
    C = _vec3(ss.C, "C")
    n = 3
    I3 = np.eye(n)
    p_star = g2 * float(C @ B) / float(B @ B)
    pmin = 1e-9 * p_star if p_min is None else float(p_min)
    spectral = float(np.max(np.abs(np.linalg.eigvals(A))))
    rho = float(pole_radius) if pole_radius is not None else pole_radius_factor * max(spectral, 1.0)
    if not rho > 0:
        raise DesignError(f"pole radius must be > 0, got {rho!r}")
    te, tau = band.theta_e_max, band.tau_per_s
    a_t, b_t = 4.0 * te * tau, 4.0 * te * te

    X0, U = _affine_p_basis(B, C)
    S = cp.Variable((2, 2), symmetric=True)
    Yv = cp.Variable((n, 1))
    p = cp.Variable(nonneg=True)
    q = cp.Variable(nonneg=True)
    m = cp.Parameter(nonneg=True)
    Pe = g2 * X0 + U @ S @ U.T
    Pe = 0.5 * (Pe + Pe.T)
    PAcl = Pe @ A + Yv @ C.reshape(1, n)
    lyap = PAcl + PAcl.T
    cons = [
        0.5 * (lyap + lyap.T) << -q * I3,
        Pe >> p * I3,
        Pe << m * I3,
        p >= pmin,
    ]
    if math.isfinite(rho):
        D = cp.bmat([[-rho * Pe, PAcl], [PAcl.T, -rho * Pe]])
        cons.append(0.5 * (D + D.T) << 0)
    if objective == "printed":
        obj = cp.Maximize(cp.geo_mean(cp.hstack([p, q])))
    else:
        gm = cp.geo_mean(cp.hstack([p, q]))
        obj = cp.Minimize(a_t * m * cp.power(gm, -2) + b_t * cp.inv_pos(p))
    prob = cp.Problem(obj, cons)

    solvers = _solvers(solver)
    failures: list[str] = []
    n_solves = 0
    used_solver = {"name": ""}

    def run(problem: Any) -> bool:
        nonlocal n_solves
        name, tries = _solve(problem, solvers, failures)
        n_solves += tries
        used_solver["name"] = name or used_solver["name"]
        return bool(name)

    Candidate = tuple[float, float, FloatArray, FloatArray, float, float, str]
    best: list[Candidate] = []

    def score(Pv: FloatArray, Lv: FloatArray) -> float:
        chk = verify_gains(ss, Lv, Pv, g2, tol)
        if not chk.ok:
            return math.inf
        bd = theorem1_bound(chk.eig_P, chk.eig_Q, gamma1, g2, band, ss.r_m)
        return bd.dbar if objective == "printed" else bd.dbar_lemma

    def step(mv: float) -> float:
        m.value = mv
        if not run(prob):
            return math.inf
        Pv = np.asarray(Pe.value, dtype=float)
        Pv = 0.5 * (Pv + Pv.T)
        try:
            Lv = np.linalg.solve(Pv, np.asarray(Yv.value, dtype=float).reshape(-1))
        except np.linalg.LinAlgError:
            return math.inf
        f = score(Pv, Lv)
        if math.isfinite(f):
            best.append((f, mv, Pv, Lv, float(p.value), float(q.value), used_solver["name"]))
        return f

    # Coarse log grid over m.
    n_grid = max(2, round(search_decades * grid_per_decade) + 1)
    logs = np.linspace(0.0, search_decades, n_grid) + math.log10(p_star)
    vals = [step(10.0**lg) for lg in logs]
    if not best:
        what = "; ".join(failures[-3:]) if failures else "every step infeasible"
        raise DesignError(
            f"LMI (17)-(18) has no solution for model {ss.name!r} with lambda_max(P) <= "
            f"{10 ** logs[-1]:.3g} and |eig(A+LC)| <= {rho:.4g} 1/s ({what}). Try a larger "
            "pole_radius (or pole_radius_factor), more search_decades, or the other solver "
            "(solver='SCS'); zeros of (A, B, C) close to the imaginary axis "
            f"({', '.join(f'{z.real:.3g}' for z in zeros)}) make the LMI hard"
        )
    i = int(np.argmin(vals))
    # Golden-section refinement in log10(m) on the bracket around the best grid point.
    lo = logs[max(i - 1, 0)]
    hi = logs[min(i + 1, n_grid - 1)]
    gr = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
    f1, f2 = (step(10.0**x1), step(10.0**x2)) if refine_steps >= 2 else (math.inf, math.inf)
    for _ in range(max(refine_steps - 2, 0)):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - gr * (hi - lo)
            f1 = step(10.0**x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + gr * (hi - lo)
            f2 = step(10.0**x2)

    f_best, m_best, P_best, L_best, p_opt, q_opt, s_best = min(best, key=lambda c: c[0])
    notes: list[str] = []
    if m_best >= 10 ** logs[-1] * 0.999:
        notes.append(
            "the best dbar is at the upper end of the lambda_max(P) search "
            f"({m_best:.3g}); dbar still falls slowly there at the cost of an "
            "ill-conditioned P and a slow observer pole"
        )

    # Gain clean-up: the smallest L^T P L that keeps p, q (so dbar) nearly optimal.
    if gain_slack > 0:
        t = cp.Variable(nonneg=True)
        pl = cp.Parameter(nonneg=True)
        ql = cp.Parameter(nonneg=True)
        schur = cp.bmat([[Pe, Yv], [Yv.T, cp.reshape(t, (1, 1), order="F")]])
        cons2 = [*cons, p >= pl, q >= ql, 0.5 * (schur + schur.T) >> 0]
        prob2 = cp.Problem(cp.Minimize(t), cons2)
        m.value = m_best
        pl.value = (1.0 - gain_slack) * p_opt
        ql.value = (1.0 - gain_slack) * q_opt
        if run(prob2):
            Pv = np.asarray(Pe.value, dtype=float)
            Pv = 0.5 * (Pv + Pv.T)
            try:
                Lv = np.linalg.solve(Pv, np.asarray(Yv.value, dtype=float).reshape(-1))
                f = score(Pv, Lv)
            except np.linalg.LinAlgError:
                f = math.inf
            if f <= f_best * (1.0 + 2.0 * gain_slack):
                P_best, L_best, s_best = Pv, Lv, used_solver["name"]
            else:
                notes.append("gain clean-up rejected (dbar grew); L is the raw maximiser")

    check = verify_gains(ss, L_best, P_best, g2, tol)
    if not check.ok:  # pragma: no cover - score() already filtered failing candidates
        raise DesignError(
            "the LMI solution failed verification: "
            + "; ".join(check.reasons)
            + ". Try solver='SCS' or a different pole_radius"
        )
    return _make_design(
        ss,
        band,
        gamma1,
        check,
        zeros,
        designed=True,
        objective=objective,
        solver=s_best,
        solve_time_s=time.perf_counter() - t0,
        n_solves=n_solves,
        lambda_max_bound=float(m_best),
        pole_radius=rho,
        notes=tuple(notes),
    )


# --------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------


def _num(x: float) -> float | None:
    """A float for JSON; None for inf/nan (JSON has no infinity)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _lst(a: npt.ArrayLike) -> Any:
    arr = np.asarray(a, dtype=float)
    return [_num(v) for v in arr] if arr.ndim == 1 else [_lst(r) for r in arr]


def _clst(a: npt.ArrayLike) -> list[list[float | None]]:
    return [[_num(v.real), _num(v.imag)] for v in np.asarray(a, dtype=np.complex128)]


def design_report(
    ss: StateSpace,
    band: ThetaBand,
    gamma1: float,
    *,
    design: Design | None = None,
    designer: Callable[..., Design] = design_gains,
    **design_kwargs: Any,
) -> dict[str, Any]:
    """Plain JSON-able data (lists, floats, str, bool, None for inf) for one design.

    With ``design=None`` runs ``designer(ss, band, gamma1, **design_kwargs)``
    (:func:`design_gains`); otherwise reports the given :class:`Design` (e.g. from
    :func:`evaluate_gains`) and ignores the keyword arguments. Complex eigenvalues
    are ``[re, im]`` pairs.

    Keys: model, A, B, C, E, r_m, L, P, gamma2, Q, eig_P, eig_Q, eig_A_LC, dbar,
    dbar_lemma, residual_threshold, residual_threshold_lemma, pb_residual,
    p_pos_def, q_pos_def, pb_ok, ok, reasons, band, gamma1, zeros, dbar_floor, designed,
    objective, solver, solve_time_s, n_solves, lambda_max_bound, pole_radius, notes.
    """
    d = design if design is not None else designer(ss, band, gamma1, **design_kwargs)
    c = d.check
    return {
        "model": d.ss.name,
        "A": _lst(d.ss.A),
        "B": _lst(d.ss.B),
        "C": _lst(d.ss.C),
        "E": _lst(d.ss.E),
        "r_m": float(d.ss.r_m),
        "L": _lst(d.L),
        "P": _lst(d.P),
        "gamma2": _num(d.gamma2),
        "gamma2_fitted": bool(c.gamma2_fitted),
        "Q": _lst(d.Q),
        "eig_P": _lst(d.eig_P),
        "eig_Q": _lst(d.eig_Q),
        "eig_A_LC": _clst(d.eig_A_LC),
        "dbar": _num(d.dbar),
        "dbar_lemma": _num(d.dbar_lemma),
        "residual_threshold": _num(d.residual_threshold),
        "residual_threshold_lemma": _num(d.bound.residual_threshold_lemma),
        "pb_residual": _num(c.pb_residual),
        "p_pos_def": bool(c.p_pos_def),
        "q_pos_def": bool(c.q_pos_def),
        "pb_ok": bool(c.pb_ok),
        "ok": bool(c.ok),
        "reasons": list(c.reasons),
        "band": {
            "theta_bar": float(d.band.theta_bar),
            "dtheta_max": float(d.band.dtheta_max),
            "tau_per_s": float(d.band.tau_per_s),
            "theta_e_max": float(d.band.theta_e_max),
        },
        "gamma1": float(d.gamma1),
        "zeros": _clst(d.zeros),
        "dbar_floor": _num(d.dbar_floor),
        "designed": bool(d.designed),
        "objective": d.objective,
        "solver": d.solver,
        "solve_time_s": float(d.solve_time_s),
        "n_solves": int(d.n_solves),
        "lambda_max_bound": _num(d.lambda_max_bound),
        "pole_radius": _num(d.pole_radius),
        "notes": list(d.notes),
    }


__all__: Sequence[str] = (
    "OBJECTIVES",
    "Bound",
    "Design",
    "GainCheck",
    "RoundingCheck",
    "closed_loop",
    "dbar_floor",
    "design_gains",
    "design_report",
    "evaluate_gains",
    "invariant_zeros",
    "pb_to_printed_precision",
    "precheck",
    "printed_half_units",
    "theorem1_bound",
    "verify_gains",
)


def design_gains_margin(
    ss: StateSpace,
    band: ThetaBand,
    gamma1: float,
    *,
    p_floor: float = 1e-3,
    solver: str | None = None,
    tol: float = 1e-6,
) -> Design:
    r"""Design L, P, gamma2 for the largest decay margin: maximise lambda_min(Q).

    The LMI of ``paper-notes.md``::

        maximise   q
        subject to A^T P + P A + C^T Y^T + Y C <= -q I
                   p_floor I <= P <= I,   P B = gamma2 C^T  (exact: P = gamma2 X0 + U S U^T)

    with gamma2 free and ``L = P^{-1} Y``. Unlike :func:`design_gains` (which
    minimises Theorem 1's dbar and for the passenger car returns L close to 0, an
    observer that runs almost open loop) this gives real output injection: for the
    car eig(A + LC) is about (-8200, -16, -0.2) 1/s. On the plant simulator that
    injection (L1 about 100) pushed x1_hat the wrong way while a wheel slid under
    ABS, so the shipped configuration uses the dbar design with the reference-speed
    injection instead; this design is kept as ``observer.design_objective: margin``.
    Its dbar is larger (the theoretical rule-1 threshold is not useful for the car
    either way: see :func:`dbar_floor`).

    Raises:
        DesignError: cvxpy missing; C B <= 0 or a zero with Re >= 0; infeasible; or
            the result fails :func:`verify_gains`.
    """
    zeros = precheck(ss)
    cp = _import_cvxpy()
    t0 = time.perf_counter()
    A = np.asarray(ss.A, dtype=float)
    B = _vec3(ss.B, "B")
    C = _vec3(ss.C, "C")
    I3 = np.eye(3)
    X0, U = _affine_p_basis(B, C)
    S = cp.Variable((2, 2), symmetric=True)
    g2 = cp.Variable(nonneg=True)
    Yv = cp.Variable((3, 1))
    q = cp.Variable()
    Pe = g2 * X0 + U @ S @ U.T
    Pe = 0.5 * (Pe + Pe.T)
    PAcl = Pe @ A + Yv @ C.reshape(1, 3)
    lyap = PAcl + PAcl.T
    cons = [0.5 * (lyap + lyap.T) << -q * I3, Pe >> p_floor * I3, Pe << I3, g2 >= 1e-9]
    prob = cp.Problem(cp.Maximize(q), cons)
    errors: list[str] = []
    used, _tries = _solve(prob, _solvers(solver), errors)
    if not used or q.value is None or float(q.value) <= 0:
        raise DesignError(
            "margin design: no P, L with Q > 0 found ("
            + ("; ".join(errors) or f"q = {q.value}")
            + "); check C B > 0 and the zeros of (A, B, C)"
        )
    P = np.asarray(Pe.value, dtype=float)
    P = 0.5 * (P + P.T)
    L = np.linalg.solve(P, np.asarray(Yv.value, dtype=float).ravel())
    d = evaluate_gains(ss, band, gamma1, L, P, float(g2.value), tol=tol)
    if not d.check.ok:
        raise DesignError("margin design failed verification: " + "; ".join(d.check.reasons))
    return dataclasses.replace(
        d,
        designed=True,
        objective="margin",
        solver=used,
        solve_time_s=time.perf_counter() - t0,
        n_solves=1,
        zeros=zeros,
    )
