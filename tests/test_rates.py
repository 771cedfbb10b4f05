"""Wilson score intervals and binned rates (drift.studies.rates), against values computed by hand and by SciPy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from drift.studies.rates import Z_95, binned_rates, wilson_interval


def test_z_is_the_normal_quantile():
    assert Z_95 == pytest.approx(stats.norm.ppf(0.975), abs=1e-12)


@pytest.mark.parametrize(("k", "n"), [(0, 10), (10, 10), (3, 10), (57, 200), (1, 1)])
def test_wilson_solves_the_score_quadratic(k, n):
    # the score interval is the set of p with |k/n - p| <= z sqrt(p (1 - p) / n): solve that quadratic directly
    z = stats.norm.ppf(0.975)
    a, b, c = 1 + z * z / n, -(2 * k / n + z * z / n), (k / n) ** 2
    disc = math.sqrt(b * b - 4 * a * c)
    lo, hi = (-b - disc) / (2 * a), (-b + disc) / (2 * a)
    r = wilson_interval(k, n)
    assert r.low == pytest.approx(max(lo, 0.0), abs=1e-12) and r.high == pytest.approx(min(hi, 1.0), abs=1e-12)
    assert r.low <= r.rate <= r.high and r.confidence == pytest.approx(0.95, abs=1e-12)


def test_wilson_known_value():
    # 0 of 10: the upper bound is z^2 / (n + z^2) = 0.2775 (Brown, Cai & DasGupta 2001 give 0.278)
    assert wilson_interval(0, 10).high == pytest.approx(0.27753, abs=1e-5)
    assert wilson_interval(0, 10).low == 0.0


def test_wilson_coverage_is_near_nominal():
    # Monte-Carlo coverage of the 95 % interval at p = 0.3, n = 200 (seeded): within a few per cent of 0.95
    rng = np.random.default_rng(0)
    ks = rng.binomial(200, 0.3, size=4000)
    covered = np.mean([(r := wilson_interval(int(k), 200)).low <= 0.3 <= r.high for k in ks])
    assert 0.93 <= covered <= 0.97


def test_wilson_rejects_bad_input():
    for args in ((3, 2), (-1, 5), (1.5, 5), (1, -2)):
        with pytest.raises(ValueError):
            wilson_interval(*args)
    with pytest.raises(ValueError, match="z"):
        wilson_interval(1, 2, z=0.0)
    empty = wilson_interval(0, 0)
    assert math.isnan(empty.rate) and (empty.low, empty.high) == (0.0, 1.0)
    assert empty.as_dict()["rate"] is None


def test_binned_rates_count_every_run_once():
    values = [0.5, 0.55, 0.7, 0.8, 1.0, 0.99]
    outcomes = [True, False, True, True, False, True]
    bins = binned_rates(values, outcomes, [0.5, 0.75, 1.0])
    assert [b["n"] for b in bins] == [3, 3] and [b["successes"] for b in bins] == [2, 2]
    assert bins[1]["high_edge"] == 1.0 and bins[0]["centre"] == 0.625
    with pytest.raises(ValueError, match="outside"):
        binned_rates([1.2], [True], [0.5, 1.0])
    with pytest.raises(ValueError, match="increasing"):
        binned_rates([0.6], [True], [1.0, 0.5])
    with pytest.raises(ValueError, match="same length"):
        binned_rates([0.6, 0.7], [True], [0.5, 1.0])


@pytest.mark.parametrize("n", [1, 7, 200, 1000, 12345])
def test_interval_contains_the_rate_at_the_extremes(n):
    for k in (0, n):
        r = wilson_interval(k, n)
        assert r.low <= r.rate <= r.high
    assert wilson_interval(0, n).low == 0.0 and wilson_interval(n, n).high == 1.0
