"""Statistics for the reports: bootstrap intervals, Mann-Whitney U, binomial agreement tests."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict

DEFAULT_BOOT = 2000


class Interval(BaseModel):
    """A point estimate with a confidence interval."""

    model_config = ConfigDict(extra="forbid")

    estimate: float
    """The statistic on the sample (NaN for an empty sample)."""
    low: float
    """Lower bound."""
    high: float
    """Upper bound."""
    level: float = 0.95
    """Confidence level."""


def bootstrap_ci(
    values: Sequence[float],
    rng: np.random.Generator,
    n_boot: int = DEFAULT_BOOT,
    level: float = 0.95,
) -> Interval:
    """Percentile bootstrap interval of the mean of values."""
    x = np.asarray([v for v in values if v is not None and not math.isnan(v)], dtype=float)
    if x.size == 0:
        return Interval(estimate=math.nan, low=math.nan, high=math.nan, level=level)
    if not 0 < level < 1:
        raise ValueError(f"confidence level must be in (0, 1), got {level}")
    est = float(x.mean())
    if x.size == 1 or np.all(x == x[0]):
        return Interval(estimate=est, low=est, high=est, level=level)
    idx = rng.integers(0, x.size, size=(n_boot, x.size))
    means = x[idx].mean(axis=1)
    alpha = (1 - level) / 2
    lo, hi = np.quantile(means, [alpha, 1 - alpha])
    return Interval(estimate=est, low=float(lo), high=float(hi), level=level)


def bootstrap_curve(
    columns: Sequence[Sequence[float]], rng: np.random.Generator, n_boot: int = DEFAULT_BOOT, level: float = 0.95
) -> list[Interval]:
    """One bootstrap interval of the mean per column (e.g. per step)."""
    return [bootstrap_ci(col, rng, n_boot, level) for col in columns]


class MannWhitney(BaseModel):
    """Two-sided Mann-Whitney U test of two samples."""

    model_config = ConfigDict(extra="forbid")

    u: float
    """U statistic of the first sample."""
    p_value: float
    """Two-sided p-value."""
    rank_biserial: float
    """Effect size in [-1, 1]: positive when the first sample tends to be larger."""
    n_a: int
    """Size of the first sample."""
    n_b: int
    """Size of the second sample."""
    median_a: float
    """Median of the first sample."""
    median_b: float
    """Median of the second sample."""


def mann_whitney(a: Sequence[float], b: Sequence[float]) -> MannWhitney | None:
    """Mann-Whitney U of a vs b (None if either is empty); identical constant samples give p = 1."""
    from scipy.stats import mannwhitneyu

    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if xa.size == 0 or xb.size == 0:
        return None
    if np.all(xa == xa[0]) and np.all(xb == xa[0]):
        u, p = xa.size * xb.size / 2.0, 1.0
    else:
        res = mannwhitneyu(xa, xb, alternative="two-sided")
        u, p = float(res.statistic), float(res.pvalue)
    return MannWhitney(
        u=u, p_value=p, rank_biserial=2 * u / (xa.size * xb.size) - 1, n_a=int(xa.size), n_b=int(xb.size),
        median_a=float(np.median(xa)), median_b=float(np.median(xb)),
    )


class Agreement(BaseModel):
    """Whether an observed count agrees with an exact probability, by a two-sided binomial test."""

    model_config = ConfigDict(extra="forbid")

    successes: int
    """Observed successes."""
    trials: int
    """Trials."""
    expected: float
    """Exact probability of success."""
    observed: float
    """successes / trials."""
    p_value: float
    """Two-sided exact binomial p-value."""
    low: float
    """Clopper-Pearson lower bound of the observed proportion."""
    high: float
    """Clopper-Pearson upper bound."""
    agrees: bool
    """p_value >= alpha."""


def binomial_agreement(successes: int, trials: int, expected: float, alpha: float = 0.01) -> Agreement:
    """Exact two-sided binomial test of successes out of trials against probability expected."""
    from scipy.stats import binomtest

    if trials <= 0:
        raise ValueError("binomial agreement needs at least one trial")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must be in [0, {trials}], got {successes}")
    p = min(max(float(expected), 0.0), 1.0)
    res = binomtest(successes, trials, p)
    ci = res.proportion_ci(confidence_level=1 - alpha, method="exact")
    return Agreement(
        successes=successes, trials=trials, expected=p, observed=successes / trials,
        p_value=float(res.pvalue), low=float(ci.low), high=float(ci.high), agrees=bool(res.pvalue >= alpha),
    )


def fisher_reach(k_a: int, n_a: int, k_b: int, n_b: int) -> float:
    """Two-sided Fisher exact p-value that two reach proportions differ (1.0 if undefined)."""
    from scipy.stats import fisher_exact

    if n_a <= 0 or n_b <= 0:
        return 1.0
    return float(fisher_exact([[k_a, n_a - k_a], [k_b, n_b - k_b]]).pvalue)


def format_p(p: float) -> str:
    """A p-value for a table: '<0.001' or three significant digits."""
    if p is None or math.isnan(p):
        return "n/a"
    return "<0.001" if p < 0.001 else f"{p:.3g}"


def min_detectable_difference(n: int, discordance: float = 1.0, alpha: float = 0.05, power: float = 0.8) -> float:
    """Smallest paired difference in a rate that n items detect (two-sided alpha, given power).

    Normal approximation to the paired test of per-item outcomes in {0, 1}: the difference of two
    entries on item i is d_i in {-1, 0, 1}, whose variance is at most the share of items on which
    they differ (discordance), so MDD = (z_{1-alpha/2} + z_{power}) * sqrt(discordance / n).
    discordance 1 is the worst case (every item differs).
    """
    from statistics import NormalDist

    if n <= 0:
        return math.nan
    if not 0 < alpha < 1 or not 0 < power < 1:
        raise ValueError(f"alpha and power must be in (0, 1), got {alpha}, {power}")
    z = NormalDist().inv_cdf(1 - alpha / 2) + NormalDist().inv_cdf(power)
    return min(1.0, z * math.sqrt(min(max(discordance, 0.0), 1.0) / n))
