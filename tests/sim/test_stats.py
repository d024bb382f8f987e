"""The evaluation's intervals against scipy's (an independent implementation)."""

from __future__ import annotations

import math

import pytest
from scipy import stats as ss
from scipy.stats import binomtest

from tfdaemon.sim.stats import clopper_pearson, poisson_rate, quantile_ci, wilson


@pytest.mark.parametrize(("k", "n"), [(0, 1), (0, 22), (22, 22), (21, 22), (300, 300),
                                      (297, 300), (1, 1000), (500, 1000), (3, 7)])
def test_clopper_pearson_matches_scipy(k: int, n: int) -> None:
    ref = binomtest(k, n).proportion_ci(0.95, method="exact")
    lo, hi = clopper_pearson(k, n)
    assert lo == pytest.approx(ref.low, abs=1e-9)
    assert hi == pytest.approx(ref.high, abs=1e-9)


@pytest.mark.parametrize(("k", "n"), [(0, 22), (22, 22), (11, 12), (150, 160)])
def test_wilson_matches_scipy(k: int, n: int) -> None:
    ref = binomtest(k, n).proportion_ci(0.95, method="wilson")
    lo, hi = wilson(k, n)
    assert lo == pytest.approx(ref.low, abs=1e-9)
    assert hi == pytest.approx(ref.high, abs=1e-9)


def test_the_figures_the_readme_quotes() -> None:
    # 22 of 22 does not show 99 %; 300 of 300 shows 98.8 % at 95 % confidence
    assert clopper_pearson(22, 22)[0] == pytest.approx(0.8456, abs=1e-4)
    assert clopper_pearson(300, 300)[0] == pytest.approx(0.98778, abs=1e-5)


@pytest.mark.parametrize(("k", "hours"), [(0, 200.0), (1, 200.0), (5, 10.0), (40, 3.5)])
def test_poisson_rate_matches_the_chi2_form(k: int, hours: float) -> None:
    lo_ref = 0.0 if k == 0 else ss.chi2.ppf(0.025, 2 * k) / 2 / hours
    hi_ref = ss.chi2.ppf(0.975, 2 * k + 2) / 2 / hours
    lo, hi = poisson_rate(k, hours)
    assert lo == pytest.approx(lo_ref, rel=1e-9, abs=1e-12)
    assert hi == pytest.approx(hi_ref, rel=1e-9)
    if k == 0:
        assert hi * 1000 == pytest.approx(-math.log(0.025) / hours * 1000, rel=1e-9)


def test_quantile_ci_bounds_the_true_quantile_by_its_rank_rule() -> None:
    xs = [float(i) for i in range(1, 101)]  # 1..100
    lo, hi = quantile_ci(xs, 0.95)
    # ranks from Binomial(100, 0.95): P(B < l) <= 0.025, P(B < u) >= 0.975
    b = ss.binom(100, 0.95)
    assert lo is not None and hi is not None
    assert b.cdf(lo - 1) <= 0.025 < b.cdf(lo)
    assert b.cdf(hi - 2) < 0.975 <= b.cdf(hi - 1)
    assert lo <= 95 <= hi
    # three samples: the p95 is above the 2nd with 99.3 % (P(B <= 1) = 0.007), but no
    # order statistic is above it with 97.5 %: no upper bound
    assert quantile_ci([0.1, 0.2, 0.3], 0.95) == (0.2, None)
    assert quantile_ci([], 0.5) == (None, None)


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError):
        clopper_pearson(3, 2)
    with pytest.raises(ValueError):
        poisson_rate(0, 0.0)
    with pytest.raises(ValueError):
        quantile_ci([1.0], 1.0)
