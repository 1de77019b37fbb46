"""Statistics for the leaderboard, with scipy.stats (rliable needs pandas < 3; see DESIGN.md).

- `bernoulli_ci`: the 95 % normal-approximation CI of one success-rate point (SPEC §3):
  1.96 sqrt(p (1 - p) / n), n = evaluation rollouts behind the point.
- `seed_ci`: the 95 % Student-t CI of a mean over seeds, t(0.975, n - 1) standard errors with n
  the seeds with a finite value (with 2-3 seeds, 1.96 would be far too narrow).
- `mann_whitney`: one-tailed Mann-Whitney U (is `x` stochastically greater than `y`?), its
  exact permutation p-value (ties included; counted, not sampled, at any number of seeds),
  compared at alpha = 0.01 (SPEC §3); `welch`: Welch's unequal-variance t-test.
- `significance`: a mark from the Mann-Whitney test, or `NOT_TESTABLE` when so few seeds that
  even complete separation cannot reach alpha (`min_pvalue`).
- `iqm` / `iqm_ci`: interquartile mean (25 % trimmed mean) with a percentile-bootstrap CI.
- `auc`: the trapezoid area under a learning curve over its x axis (epochs, or env steps),
  divided by the x span: the time-averaged success between the first and the last point.
- `time_to_competence`: per module, the env steps at which eval success first reaches a
  threshold, right-censored at the budget (`Censored`); `censored_ranks` turns such times into
  values a rank test can compare (a censored time ties with every other censored time and is
  later than every observed one), and `time_significance` marks them (lower is better).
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
    """One-tailed Mann-Whitney U of H1: `x` tends to be larger than `y` (U is x's statistic),
    with the exact permutation p-value, ties included.

    Hand-written because neither of scipy's exact options fits: `method="exact"` assumes no
    ties, yet censored times and saturated success rates nearly always tie (its normal
    fallback can give p < 0.01 at 5 vs 5 seeds where the exact p is 0.024), and
    `PermutationMethod()` draws 9 999 random permutations once there are more distinct ones
    (10 vs 10 seeds: 184 756), so its p changes from run to run; made exhaustive it takes about
    a second per test at 10 vs 10. Here the null distribution of x's rank sum is counted
    exactly by dynamic programming over the pooled midranks (`tests/test_stats.py` checks it
    against scipy's exhaustive permutation test)."""
    x, y = _sample(x, "x"), _sample(y, "y")
    n = x.size
    # Doubled midranks are integers, so rank sums index an array.
    ranks2 = np.rint(2.0 * stats.rankdata(np.concatenate([x, y]))).astype(np.int64)
    observed = int(ranks2[:n].sum())
    u = observed / 2.0 - n * (n + 1) / 2.0
    if np.ptp(ranks2) == 0:  # all tied: no evidence either way
        return Test(u, 1.0)
    # ways[k, s]: the number of k-subsets of the pooled values whose doubled rank sum is s.
    ways = np.zeros((n + 1, int(ranks2.sum()) + 1))
    ways[0, 0] = 1.0
    for r in ranks2:
        ways[1:, r:] = ways[1:, r:] + ways[:-1, :-r]  # the right side is read before writing
    pvalue = ways[n, observed:].sum() / math.comb(ranks2.size, n)
    return Test(u, float(min(pvalue, 1.0)))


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
    better, worse = pvalues(x, baseline)
    return "▲" if better < alpha else "▼" if worse < alpha else ""


def pvalues(x, baseline) -> tuple[float, float]:
    """(p that `x` is larger than `baseline`, p that it is smaller): both one-tailed tests
    behind a mark."""
    return mann_whitney(x, baseline).pvalue, mann_whitney(baseline, x).pvalue


NO_BASELINE = "no baseline"  # the mark when the baseline agent has no (finite) values there


def mark(x, baseline) -> str:
    """`significance`, guarded: NO_BASELINE when the baseline has no finite value (or is None),
    NOT_TESTABLE when `x` has none. The one mark of the leaderboard and the scaling tables."""
    if baseline is None or not np.isfinite(np.asarray(baseline, float)).any():
        return NO_BASELINE
    if not np.isfinite(np.asarray(x, float)).any():
        return NOT_TESTABLE
    return significance(x, baseline)


def time_mark(mine: "Censored", base: "Censored | None") -> str:
    """`time_significance` (lower is better), guarded as `mark`."""
    if base is None or not np.isfinite(base.steps).any():
        return NO_BASELINE
    if not np.isfinite(mine.steps).any():
        return NOT_TESTABLE
    return time_significance(*mine, *base)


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


# -- the stop rule ---------------------------------------------------------------------------------
HOLD_EPOCHS = 2  # one evaluation is noisy; a second in a row shows the level held


def first_held(curve, level: float | None) -> int | None:
    """The index of the first epoch at which `curve` (epochs,) has been >= `level` for
    `HOLD_EPOCHS` epochs in a row, where a budget's `stop_at` ends a seed's trial; None if it
    never has (or `level` is None)."""
    if level is None:
        return None
    reached = np.asarray(curve, float) >= level
    held = np.ones(max(reached.size - HOLD_EPOCHS + 1, 0), bool)
    for lag in range(HOLD_EPOCHS):
        held &= reached[lag:reached.size - HOLD_EPOCHS + 1 + lag]
    return int(np.argmax(held)) + HOLD_EPOCHS - 1 if held.any() else None


# -- time to competence (right-censored) ---------------------------------------------------------
COMPETENCE_THRESHOLDS = (0.5, 0.9)


class Censored(NamedTuple):
    """Env steps until a threshold was first reached (per module); where `censored`, it was not
    reached by the end of the run and `steps` holds the budget (the last epoch's env steps)."""

    steps: np.ndarray  # (N,) float; NaN where a module was never evaluated (distractors)
    censored: np.ndarray  # (N,) bool


def time_to_competence(success, env_steps, threshold: float) -> Censored:
    """First env steps at which `success` (epochs, N) reaches `threshold`, per module.

    Epochs where a module was not evaluated (NaN) never count as reaching it; a module with no
    evaluated epoch at all gets NaN. Never reached: censored at `env_steps[-1]`."""
    success = np.asarray(success, float)
    env_steps = np.asarray(env_steps, float)
    if success.ndim != 2 or success.shape[0] != env_steps.shape[0] or env_steps.size == 0:
        raise ValueError(f"need success (epochs, N) and env_steps (epochs,), got "
                         f"{success.shape} and {env_steps.shape}")
    reached = np.nan_to_num(success, nan=-1.0) >= threshold
    first = np.argmax(reached, axis=0)
    hit = reached.any(axis=0)
    steps = np.where(hit, env_steps[first], env_steps[-1])
    steps = np.where(np.isfinite(success).any(axis=0), steps, np.nan)
    return Censored(steps, ~hit & np.isfinite(steps))


def seeds_time_to_competence(trials, module: str | tuple[str, ...], threshold: float,
                             since: float = 0) -> Censored:
    """Per trial (seed): env steps until `module`'s eval success first reached `threshold`,
    censored at its budget; NaN for a trial whose task has no such module. A tuple of modules
    means the mean of their eval successes, epoch by epoch. `since`: count env steps from
    there, over the epochs that end after it only (a recovery from a fault at `since`).
    `trials` are `store.Trial`s (anything with `module_names` and `epochs["eval_success"]`,
    `["env_steps"]`)."""
    group = (module,) if isinstance(module, str) else tuple(module)
    steps, censored = [], []
    for t in trials:
        if not set(group) <= set(t.module_names):
            steps.append(np.nan)
            censored.append(False)
            continue
        columns = [t.module_names.index(m) for m in group]
        after = t.epochs["env_steps"] > since
        curve = t.epochs["eval_success"][after][:, columns].mean(axis=1, keepdims=True)
        if not after.any():  # the run ended before the fault: no time, not a censored one
            steps.append(np.nan)
            censored.append(False)
            continue
        c = time_to_competence(curve, t.epochs["env_steps"][after] - since, threshold)
        steps.append(float(c.steps[0]))
        censored.append(bool(c.censored[0]))
    return Censored(np.asarray(steps), np.asarray(censored))


def passing_order(trial, threshold: float) -> str:
    """The order in which a trial's achievable modules first reached `threshold`: 'reach <
    push0 = push1' (`=`: in the same epoch); modules that never did are left out ('none')."""
    names = [n for n, a in zip(trial.module_names, trial.achievable) if a]
    columns = [trial.module_names.index(n) for n in names]
    c = time_to_competence(trial.epochs["eval_success"][:, columns], trial.epochs["env_steps"],
                           threshold)
    reached = sorted(((s, n) for s, n, cens in zip(c.steps, names, c.censored)
                      if np.isfinite(s) and not cens), key=lambda x: x[0])  # ties: task order
    if not reached:
        return "none"
    text = reached[0][1]
    for (before, _), (step, name) in zip(reached, reached[1:]):
        text += (" = " if step == before else " < ") + name
    return text


def censored_ranks(steps, censored) -> np.ndarray:
    """Times a rank test can compare: censored ones become one step past the largest budget in
    the sample, so they tie with each other and rank after every observed time."""
    steps, censored = np.asarray(steps, float), np.asarray(censored, bool)
    later = np.nanmax(steps) + 1.0 if np.isfinite(steps).any() else 1.0
    return np.where(censored, later, steps)


def time_significance(steps, censored, base_steps, base_censored, alpha: float = ALPHA) -> str:
    """Like `significance`, for censored times to competence where lower is better: '▲' when
    these times are significantly shorter than the baseline's (one-tailed Mann-Whitney on
    `censored_ranks` of the pooled sample), '▼' when longer."""
    return significance(*_earliness(steps, censored, base_steps, base_censored), alpha)


def time_pvalues(steps, censored, base_steps, base_censored) -> tuple[float, float]:
    """(p that these times are shorter than the baseline's, p that they are longer): the
    one-tailed tests behind `time_significance`."""
    return pvalues(*_earliness(steps, censored, base_steps, base_censored))


def _earliness(steps, censored, base_steps, base_censored) -> tuple[np.ndarray, np.ndarray]:
    """Negated `censored_ranks` of the pooled sample, split back: larger is earlier."""
    pooled = -censored_ranks(np.concatenate([steps, base_steps]),
                             np.concatenate([censored, base_censored]))
    return pooled[:len(steps)], pooled[len(steps):]


def median_time(steps, censored) -> tuple[float, bool]:
    """The median time over seeds, and whether it is censored: when half the seeds or more
    never got there the median is only known to be at least the budget, returned as the budget
    with censored True; otherwise the ordinary median (with an even number of seeds, the mean
    of the two middle times, both observed since fewer than half are censored)."""
    steps, censored = np.asarray(steps, float), np.asarray(censored, bool)
    finite = np.isfinite(steps)
    if not finite.any():
        return float("nan"), False
    steps, censored = steps[finite], censored[finite]
    if 2 * censored.sum() >= steps.size:
        return float(steps[censored].max()), True
    return float(np.median(censored_ranks(steps, censored))), False


def quartiles(x) -> tuple[float, float]:
    """(25th, 75th percentile) of the finite values, NaNs where there are none."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return (float("nan"),) * 2 if x.size == 0 else tuple(map(float, np.percentile(x, [25, 75])))


def format_time(steps: float, censored: bool) -> str:
    """'24k', '>80k' (censored at the budget), '' for NaN."""
    if not np.isfinite(steps):
        return ""
    text = f"{steps / 1000:.0f}k" if steps >= 1000 else f"{steps:.0f}"
    return (">" if censored else "") + text
