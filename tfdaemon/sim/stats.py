"""Confidence intervals for the evaluation's rates and latency percentiles.

Pure functions of counts (no numpy, no scipy: the bench must not need the test extras).
Every interval is two-sided at ``level`` (0.95), with ``alpha = 1 - level``.

* **Proportion, exact (Clopper & Pearson, Biometrika 26, 1934).** For ``k`` successes of
  ``n`` the bounds solve

  .. math::

      P(X \\ge k \\mid n, p_{lo}) = \\alpha/2, \\qquad P(X \\le k \\mid n, p_{hi}) = \\alpha/2

  (``p_lo = 0`` at ``k = 0``, ``p_hi = 1`` at ``k = n``), found by bisection on the
  binomial CDF. It never undercovers, which is what a target's lower bound needs: 300 of
  300 gives ``p_lo = 0.9878``, 22 of 22 only ``0.846``.
* **Proportion, Wilson (JASA 22, 1927)**, the score interval, reported beside it:
  ``(p + z^2/2n -/+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)``.
* **Poisson rate (Garwood, Biometrika 28, 1936).** For ``k`` events in exposure ``E``
  (hours), ``lambda_lo = G^-1(alpha/2; k) / E`` and ``lambda_hi = G^-1(1 - alpha/2; k + 1)
  / E`` with ``G`` the unit-scale gamma CDF; by the Poisson-gamma identity that is the
  ``lambda`` at which ``P(X >= k) = alpha/2`` and ``P(X <= k) = alpha/2``. Zero events in
  200 h: upper bound ``3.689 / 200 h = 18.4 per 1000 h``.
* **Quantile, distribution-free.** The sample ``q``-quantile's interval is
  ``[x_(l), x_(u)]`` between order statistics, with ranks from ``Binomial(n, q)``:
  ``l`` the largest rank with ``P(B < l) <= alpha/2`` and ``u`` the smallest with
  ``P(B < u) >= 1 - alpha/2`` (Conover, *Practical Nonparametric Statistics*, 3rd ed.,
  3.2). With too few samples a bound does not exist and is ``None``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

LEVEL = 0.95


def _binom_cdf(k: int, n: int, p: float) -> float:
    """P(X <= k) for X ~ Binomial(n, p), summed in log space."""
    if k < 0:
        return 0.0
    if k >= n:
        return 1.0
    if p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 0.0
    lp, lq = math.log(p), math.log1p(-p)
    lnf = math.lgamma(n + 1)
    terms = [lnf - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * lp + (n - i) * lq
             for i in range(k + 1)]
    m = max(terms)
    return min(1.0, math.exp(m) * sum(math.exp(t - m) for t in terms))


def _poisson_cdf(k: int, lam: float) -> float:
    """P(X <= k) for X ~ Poisson(lam)."""
    if k < 0:
        return 0.0
    if lam <= 0.0:
        return 1.0
    terms = [-lam + i * math.log(lam) - math.lgamma(i + 1) for i in range(k + 1)]
    m = max(terms)
    return min(1.0, math.exp(m) * sum(math.exp(t - m) for t in terms))


def _bisect(f: Callable[[float], float], lo: float, hi: float, target: float,
            increasing: bool) -> float:
    """The x in [lo, hi] with f(x) = target for a monotone f (to 1e-15 relative)."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        v = f(mid)
        if (v < target) == increasing:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * max(1.0, abs(hi)):
            break
    return 0.5 * (lo + hi)


def clopper_pearson(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """Exact two-sided interval of a proportion ``k / n`` (module doc)."""
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, n > 0; got k={k}, n={n}")
    a2 = (1.0 - level) / 2.0
    # P(X >= k | p) = 1 - cdf(k - 1) rises with p
    lo = 0.0 if k == 0 else _bisect(lambda p: 1.0 - _binom_cdf(k - 1, n, p), 0.0, 1.0, a2, True)
    # P(X <= k | p) falls with p
    hi = 1.0 if k == n else _bisect(lambda p: _binom_cdf(k, n, p), 0.0, 1.0, a2, False)
    return lo, hi


def wilson(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (module doc)."""
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, n > 0; got k={k}, n={n}")
    z = _z(level)
    p = k / n
    den = 1.0 + z * z / n
    mid = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, (mid - half) / den), min(1.0, (mid + half) / den)


def poisson_rate(k: int, exposure: float, level: float = LEVEL) -> tuple[float, float]:
    """Exact (Garwood) interval of the rate of ``k`` events in ``exposure`` (module doc)."""
    if k < 0 or not (exposure > 0 and math.isfinite(exposure)):
        raise ValueError(f"need k >= 0 and exposure > 0; got k={k}, exposure={exposure}")
    a2 = (1.0 - level) / 2.0
    top = 10.0 * (k + 10.0)
    lo = 0.0 if k == 0 else _bisect(lambda m: 1.0 - _poisson_cdf(k - 1, m), 0.0, top, a2, True)
    hi = _bisect(lambda m: _poisson_cdf(k, m), 0.0, top, a2, False)
    return lo / exposure, hi / exposure


def quantile_ci(xs: Sequence[float], q: float, level: float = LEVEL
                ) -> tuple[float | None, float | None]:
    """Distribution-free interval of the ``q``-quantile of the sample ``xs`` (module doc)."""
    if not 0.0 < q < 1.0:
        raise ValueError(f"q must be in (0, 1), got {q}")
    n = len(xs)
    if n == 0:
        return None, None
    s = sorted(xs)
    a2 = (1.0 - level) / 2.0
    lo: float | None = None
    # ranks are 1-based: x_(r) = s[r - 1]; P(B < r) = cdf(r - 1)
    for r in range(n, 0, -1):
        if _binom_cdf(r - 1, n, q) <= a2:
            lo = s[r - 1]
            break
    hi: float | None = None
    for r in range(1, n + 1):
        if _binom_cdf(r - 1, n, q) >= 1.0 - a2:
            hi = s[r - 1]
            break
    return lo, hi


def _z(level: float) -> float:
    """The standard normal quantile 1 - (1 - level)/2, by bisection on erf."""
    target = 1.0 - (1.0 - level) / 2.0
    return _bisect(lambda x: 0.5 * (1.0 + math.erf(x / math.sqrt(2.0))), 0.0, 10.0, target,
                   True)
