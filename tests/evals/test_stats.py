"""Bootstrap intervals, Mann-Whitney U and the binomial agreement test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from llmscaffold.evals.stats import binomial_agreement, bootstrap_ci, fisher_reach, format_p, mann_whitney


def test_bootstrap_covers_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    small = bootstrap_ci(rng.normal(3.0, 1.0, 20), np.random.default_rng(1))
    large = bootstrap_ci(rng.normal(3.0, 1.0, 2000), np.random.default_rng(1))
    assert small.low < small.estimate < small.high
    assert large.low < 3.0 < large.high
    assert (large.high - large.low) < (small.high - small.low) / 3


def test_bootstrap_is_seeded_and_handles_degenerate_samples():
    vals = [1, 2, 2, 3, 5, 1, 4]
    a = bootstrap_ci(vals, np.random.default_rng(7))
    b = bootstrap_ci(vals, np.random.default_rng(7))
    assert a == b
    const = bootstrap_ci([2, 2, 2], np.random.default_rng(0))
    assert (const.low, const.estimate, const.high) == (2, 2, 2)
    empty = bootstrap_ci([], np.random.default_rng(0))
    assert math.isnan(empty.estimate)
    assert bootstrap_ci([1, float("nan"), 3], np.random.default_rng(0)).estimate == 2


def test_mann_whitney_detects_shift_and_not_noise():
    rng = np.random.default_rng(3)
    a, b = rng.integers(3, 6, 40), rng.integers(1, 4, 40)
    res = mann_whitney(a, b)
    assert res is not None and res.p_value < 1e-6 and res.rank_biserial > 0.5
    same = mann_whitney(rng.integers(1, 5, 40), rng.integers(1, 5, 40))
    assert same.p_value > 0.001
    assert mann_whitney([2, 2], [2, 2, 2]).p_value == 1.0
    assert mann_whitney([], [1]) is None


def test_binomial_agreement():
    ok = binomial_agreement(48, 100, 0.5)
    assert ok.agrees and ok.low < 0.5 < ok.high and ok.observed == 0.48
    bad = binomial_agreement(80, 100, 0.5)
    assert not bad.agrees and bad.p_value < 1e-6
    assert binomial_agreement(0, 50, 0.0).agrees
    with pytest.raises(ValueError):
        binomial_agreement(5, 0, 0.5)
    with pytest.raises(ValueError):
        binomial_agreement(11, 10, 0.5)


def test_fisher_and_format():
    assert fisher_reach(8, 40, 0, 40) < 0.01
    assert fisher_reach(1, 40, 1, 40) == 1.0
    assert format_p(0.0001) == "<0.001" and format_p(0.04567) == "0.0457" and format_p(float("nan")) == "n/a"
