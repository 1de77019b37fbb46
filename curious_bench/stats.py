"""Statistics for the leaderboard, with scipy.stats (rliable needs pandas < 3; see DESIGN.md).

- `bernoulli_ci`: the 95 % normal-approximation CI of one success-rate point (SPEC §3):
  1.96 sqrt(p (1 - p) / n), n = evaluation rollouts behind the point.
- `seed_ci`: the 95 % Student-t CI of a mean over seeds, t(0.975, n - 1) standard errors with n
  the seeds with a finite value (with 2-3 seeds, 1.96 would be far too narrow).
- `mann_whitney`: one-tailed Mann-Whitney U (is `x` stochastically greater than `y`?),
  compared at alpha = 0.01 (SPEC §3); `welch`: Welch's unequal-variance t-test.
- `significance`: a mark from the Mann-Whitney test, or `NOT_TESTABLE` when so few seeds that
  even complete separation cannot reach alpha (`min_pvalue`).
- `iqm` / `iqm_ci`: interquartile mean (25 % trimmed mean) with a percentile-bootstrap CI.
- `auc`: the trapezoid area under a learning curve over its x axis (epochs, or env steps),
  divided by the x span: the time-averaged success between the first and the last point.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np
from scipy import stats

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile
ALPHA = 0.01
NOT_TESTABLE = "n/a"  # the mark when the samples are too small to ever reach alpha
SEED_CI = "95 % Student-t CI over seeds"  # what `seed_ci`'s half-widths are, for table notes


class Test(NamedTuple):
    statistic: float
    pvalue: float


def bernoulli_ci(p, n, z: float = Z95):
    """Half-width of the normal-approximation CI of a Bernoulli rate `p` from `n` trials."""
    p, n = np.asarray(p, float), np.asarray(n, float)
    if np.any(n <= 0):
        raise ValueError("bernoulli_ci needs n >= 1 trials per point")
    return z * np.sqrt(p * (1.0 - p) / n)


def seed_ci(x, axis: int = 0, confidence: float = 0.95):
    """(mean, half-width) over seeds along `axis`, NaNs ignored: t(1 - (1 - confidence) / 2,
    n - 1) standard errors, n = the finite values (half-width 0 where n < 2)."""
    x = np.asarray(x, float)
    n = np.sum(np.isfinite(x), axis=axis)
    with warnings.catch_warnings():  # all-NaN columns: mean NaN, no warning
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(x, axis=axis)
        sd = np.nanstd(x, axis=axis, ddof=1)
    t = stats.t.ppf(0.5 + confidence / 2, np.maximum(n - 1, 1))
    half = np.where(n >= 2, t * np.nan_to_num(sd) / np.sqrt(np.maximum(n, 1)), 0.0)
    return mean, half


def mann_whitney(x, y) -> Test:
    """One-tailed Mann-Whitney U of H1: `x` tends to be larger than `y` (U is x's statistic)."""
    x, y = _sample(x, "x"), _sample(y, "y")
    if np.ptp(np.concatenate([x, y])) == 0:  # all tied: no evidence either way
        return Test(x.size * y.size / 2.0, 1.0)
    res = stats.mannwhitneyu(x, y, alternative="greater")
    return Test(float(res.statistic), float(res.pvalue))


def welch(x, y, alternative: str = "two-sided") -> Test:
    """Welch's t-test (unequal variances) of mean(x) vs mean(y)."""
    x, y = _sample(x, "x"), _sample(y, "y")
    if x.size < 2 or y.size < 2:
        raise ValueError("Welch's t-test needs at least 2 values per sample")
    res = stats.ttest_ind(x, y, equal_var=False, alternative=alternative)
    return Test(float(res.statistic), float(res.pvalue))


def min_pvalue(n_x: int, n_y: int) -> float:
    """The smallest one-tailed p the exact Mann-Whitney test can give: 1 / C(n_x + n_y, n_x)
    (complete separation). 2 vs 2 seeds: 1/6; 3 vs 3: 0.05; 5 vs 5: 1/252."""
    return 1.0 / math.comb(n_x + n_y, n_x)


def significance(x, baseline, alpha: float = ALPHA) -> str:
    """'▲' when `x` beats `baseline` (one-tailed Mann-Whitney at alpha), '▼' when the baseline
    beats `x`, `NOT_TESTABLE` when too few seeds to ever reach alpha, '' otherwise (tested, no
    significant difference)."""
    n_x, n_y = _sample(x, "x").size, _sample(baseline, "baseline").size
    if min_pvalue(n_x, n_y) >= alpha:
        return NOT_TESTABLE
    if mann_whitney(x, baseline).pvalue < alpha:
        return "▲"
    if mann_whitney(baseline, x).pvalue < alpha:
        return "▼"
    return ""


def iqm(x) -> float:
    """Interquartile mean: the mean of the middle 50 % (scipy's 25 % trimmed mean)."""
    return float(stats.trim_mean(_sample(x, "x"), 0.25))


def iqm_ci(x, confidence: float = 0.95, n_resamples: int = 2000, seed: int = 0):
    """(low, high) percentile-bootstrap CI of the IQM; a degenerate sample gives (v, v)."""
    x = _sample(x, "x")
    if x.size < 2 or np.ptp(x) == 0:
        return iqm(x), iqm(x)
    res = stats.bootstrap((x,), lambda s, axis: stats.trim_mean(s, 0.25, axis=axis),
                          confidence_level=confidence, n_resamples=n_resamples,
                          method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def auc(curve, x=None, axis: int = -1):
    """Trapezoid area under `curve` over `x` (default epochs 1..T; the leaderboard passes env
    steps) divided by the x span: the time-average of the piecewise-linear curve, so a constant
    curve c has AUC c. A single point is its own AUC."""
    curve = np.asarray(curve, float)
    t = curve.shape[axis]
    if t == 1:
        return np.take(curve, 0, axis=axis)
    x = np.arange(1, t + 1, dtype=float) if x is None else np.asarray(x, float)
    return np.trapezoid(curve, x, axis=axis) / (x[-1] - x[0])


def _sample(x, name: str) -> np.ndarray:
    x = np.asarray(x, float).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        raise ValueError(f"sample {name} has no finite values")
    return x
