"""The one implementation of the summary statistics, against scipy.stats."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from ccmpc.analysis.stats import describe, wilson_interval

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("n", [2, 3, 5, 50])
def test_describe_matches_scipy(n):
    values = np.random.default_rng(n).normal(20.0, 1.5, size=n)
    d = describe(values)
    assert d.n == n
    assert d.mean == pytest.approx(float(np.mean(values)), rel=1e-14)
    assert d.std == pytest.approx(float(stats.tstd(values)), rel=1e-12)
    lo, hi = stats.t.interval(0.95, n - 1, loc=np.mean(values), scale=stats.sem(values))
    assert d.ci95 == pytest.approx((lo, hi), rel=1e-12)
    assert d.mean_std() == {"mean": d.mean, "std": d.std}
    assert d.to_dict() == {"n": n, "mean": d.mean, "std": d.std, "ci95": list(d.ci95)}


def test_describe_of_zero_and_one_value():
    assert describe([]).to_dict() == {"n": 0, "mean": None, "std": None, "ci95": [None, None]}
    assert describe([2.5]).to_dict() == {"n": 1, "mean": 2.5, "std": 0.0, "ci95": [2.5, 2.5]}


@pytest.mark.parametrize(("k", "n"), [(0, 1), (0, 100), (1, 10), (50, 100), (7, 9), (9, 9)])
def test_wilson_interval_matches_scipy(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_wilson_interval_without_trials_is_nan():
    assert all(math.isnan(x) for x in wilson_interval(0, 0))
