"""Known-answer tests of the leaderboard statistics against hand computations."""

import itertools
import math

import numpy as np
import pytest

from curious_bench import stats


def test_bernoulli_ci_matches_spec_formula():
    # SPEC §3: 1.96 sqrt(p(1-p)/n); p = 0.5, n = 100 -> 1.96 * 0.05.
    assert stats.bernoulli_ci(0.5, 100) == pytest.approx(1.959964 * 0.05, rel=1e-6)
    assert stats.bernoulli_ci(0.0, 95) == 0.0
    assert stats.bernoulli_ci(0.5, 95) == pytest.approx(0.1005, abs=1e-4)  # "<= 0.1 at n = 95"
    with pytest.raises(ValueError, match="n >= 1"):
        stats.bernoulli_ci(0.5, 0)


def test_seed_ci_is_student_t_over_seeds():
    x = np.array([0.2, 0.4, 0.9])
    mean, half = stats.seed_ci(x)
    sd = math.sqrt(((0.2 - 0.5) ** 2 + (0.4 - 0.5) ** 2 + (0.9 - 0.5) ** 2) / 2)
    assert mean == pytest.approx(0.5)
    assert half == pytest.approx(4.302653 * sd / math.sqrt(3), rel=1e-6)  # t(0.975, df 2)
    assert stats.seed_ci([0.3])[1] == 0.0


def test_seed_ci_ignores_nans_in_n():
    # Two finite seeds out of three: df 1 (t = 12.706), divided by sqrt(2), not sqrt(3).
    mean, half = stats.seed_ci([0.2, np.nan, 0.6])
    sd = math.sqrt(((0.2 - 0.4) ** 2 + (0.6 - 0.4) ** 2) / 1)
    assert mean == pytest.approx(0.4)
    assert half == pytest.approx(12.706205 * sd / math.sqrt(2), rel=1e-6)
    # Per column along axis 0: each column's own count of finite seeds.
    mean, half = stats.seed_ci(np.array([[0.2, 0.5], [0.6, np.nan], [0.4, np.nan]]))
    np.testing.assert_allclose(mean, [0.4, 0.5])
    np.testing.assert_allclose(half, [4.302653 * 0.2 / math.sqrt(3), 0.0], rtol=1e-6)


def _exact_mwu_greater(x, y):
    """Hand-rolled exact one-tailed p: share of relabellings with U >= the observed U."""
    pooled = list(x) + list(y)

    def u(a, b):
        return sum((ai > bj) + 0.5 * (ai == bj) for ai in a for bj in b)

    observed = u(x, y)
    count = total = 0
    for idx in itertools.combinations(range(len(pooled)), len(x)):
        a = [pooled[i] for i in idx]
        b = [pooled[i] for i in range(len(pooled)) if i not in idx]
        total += 1
        count += u(a, b) >= observed
    return observed, count / total


def test_mann_whitney_one_tailed_known_answers():
    # x entirely above y: U = 9 and p = 1 / C(6, 3) = 0.05.
    res = stats.mann_whitney([4, 5, 6], [1, 2, 3])
    assert res.statistic == 9 and res.pvalue == pytest.approx(0.05)
    # The other tail: U = 0, p = 1.
    assert stats.mann_whitney([1, 2, 3], [4, 5, 6]).pvalue == pytest.approx(1.0)
    x, y = [0.3, 0.9, 0.5, 0.8], [0.1, 0.6, 0.2, 0.4, 0.35]
    u, p = _exact_mwu_greater(x, y)
    res = stats.mann_whitney(x, y)
    assert res.statistic == u and res.pvalue == pytest.approx(p)


def test_significance_marks_need_alpha_001():
    # 5 vs 5 fully separated: exact p = 1 / C(10, 5) = 1/252 < 0.01.
    hi, lo = [0.9, 0.8, 0.95, 0.85, 0.99], [0.1, 0.2, 0.15, 0.05, 0.3]
    assert stats.significance(hi, lo) == "▲"
    assert stats.significance(lo, hi) == "▼"
    # 5 vs 5 with overlap: tested, no significant difference.
    assert stats.significance([0.1, 0.5, 0.3, 0.7, 0.9], [0.2, 0.4, 0.6, 0.8, 0.1]) == ""
    assert stats.significance([1] * 5, [1] * 5) == ""


def test_too_few_seeds_are_marked_not_testable():
    # 3 vs 3 fully separated: p = 1 / C(6, 3) = 0.05, the smallest attainable, > alpha 0.01.
    assert stats.min_pvalue(3, 3) == pytest.approx(0.05)
    assert stats.min_pvalue(2, 2) == pytest.approx(1 / 6)
    assert stats.min_pvalue(5, 5) == pytest.approx(1 / 252)
    assert stats.significance([4, 5, 6], [1, 2, 3]) == stats.NOT_TESTABLE
    assert stats.significance([1, 1], [1, 1]) == stats.NOT_TESTABLE
    assert stats.significance([4, 5, 6], [1, 2, 3], alpha=0.06) == "▲"  # reachable at 0.06
    # NaN seeds do not count: 5 values with 2 NaNs is a 3-seed sample.
    assert stats.significance([4, 5, 6, np.nan, np.nan], [0, 1, 2, 3, 0.5]) == stats.NOT_TESTABLE


def test_welch_matches_hand_computation():
    x, y = np.array([1.0, 2, 3, 4]), np.array([2.0, 4, 6, 8, 10])
    vx, vy = x.var(ddof=1) / 4, y.var(ddof=1) / 5
    t = (x.mean() - y.mean()) / math.sqrt(vx + vy)
    df = (vx + vy) ** 2 / (vx ** 2 / 3 + vy ** 2 / 4)
    from scipy import stats as sps

    res = stats.welch(x, y)
    assert res.statistic == pytest.approx(t)
    assert res.pvalue == pytest.approx(2 * sps.t.sf(abs(t), df))
    with pytest.raises(ValueError, match="at least 2"):
        stats.welch([1.0], [2.0, 3.0])


def test_iqm_and_bootstrap_ci():
    assert stats.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert stats.iqm([0, 0, 1, 1, 1, 1, 10, 100]) == pytest.approx(1.0)  # outliers trimmed
    x = np.random.default_rng(0).normal(0.5, 0.1, 40)
    low, high = stats.iqm_ci(x)
    assert low < stats.iqm(x) < high and high - low < 0.2
    assert stats.iqm_ci([0.7, 0.7, 0.7]) == pytest.approx((0.7, 0.7))


def test_auc_is_normalised_trapezoid():
    assert stats.auc([0.0, 1.0]) == pytest.approx(0.5)
    assert stats.auc([0.0, 0.5, 1.0, 1.0]) == pytest.approx((0.25 + 0.75 + 1.0) / 3)
    assert stats.auc([0.4, 0.4, 0.4]) == pytest.approx(0.4)
    assert stats.auc([0.3]) == pytest.approx(0.3)
    np.testing.assert_allclose(stats.auc(np.array([[0.0, 1.0], [1.0, 1.0]])), [0.5, 1.0])


def test_empty_sample_is_an_error():
    with pytest.raises(ValueError, match="no finite values"):
        stats.iqm([np.nan])


# -- time to competence, right-censored ----------------------------------------------------------

def test_time_to_competence_first_crossing_censoring_and_unevaluated():
    env_steps = np.array([100, 200, 300, 400])
    success = np.array([[0.2, 0.0, np.nan, np.nan],   # module 0 reaches 0.5 at 200, 0.9 at 400
                        [0.6, 0.1, 0.9, np.nan],      # module 1 never: censored at 400
                        [0.4, 0.2, np.nan, np.nan],   # module 2: NaN epochs never count
                        [0.9, 0.3, 0.95, np.nan]])    # module 3 is never evaluated: NaN
    half = stats.time_to_competence(success, env_steps, 0.5)
    np.testing.assert_array_equal(half.steps[:3], [200, 400, 200])
    assert np.isnan(half.steps[3])
    np.testing.assert_array_equal(half.censored, [False, True, False, False])
    high = stats.time_to_competence(success, env_steps, 0.9)
    np.testing.assert_array_equal(high.steps[:3], [400, 400, 200])
    np.testing.assert_array_equal(high.censored, [False, True, False, False])
    with pytest.raises(ValueError, match="epochs"):
        stats.time_to_competence(success[:, 0], env_steps, 0.5)


def test_censored_times_rank_after_every_observed_time():
    # A seed that reached competence in the very last epoch (400) must rank before one that
    # never did (censored at 400): the two are not tied.
    ranks = stats.censored_ranks([400, 400, 100], [False, True, True])
    assert ranks[0] < ranks[1] == ranks[2]


def test_time_significance_lower_is_better_with_censoring():
    budget = 1000.0
    fast = np.array([100, 200, 300, 400, 500.0])
    slow = np.full(5, budget)  # never reached: all censored at the budget
    none, every = np.zeros(5, bool), np.ones(5, bool)
    assert stats.time_significance(fast, none, slow, every) == "▲"  # p = 1/252 < 0.01
    assert stats.time_significance(slow, every, fast, none) == "▼"
    assert stats.time_significance(slow, every, slow, every) == ""  # all tied: no evidence
    # Reaching it in the last epoch still beats never reaching it.
    last = np.full(5, budget)
    assert stats.time_significance(last, none, slow, every) == "▲"
    assert stats.time_significance(fast[:3], none[:3], slow[:3], every[:3]) == stats.NOT_TESTABLE
    # the tests behind the marks: (p shorter, p longer)
    assert stats.time_pvalues(fast, none, slow, every) == pytest.approx((1 / 252, 1.0))
    assert stats.time_pvalues(slow, every, slow, every) == (1.0, 1.0)


def test_median_time_is_censored_when_half_the_seeds_never_got_there():
    assert stats.median_time([100, 200, 300], [False] * 3) == (200.0, False)
    assert stats.median_time([100, 200, 1000, 1000, 1000], [False, False, True, True, True]) \
        == (1000.0, True)
    # Even seeds: the ordinary median, the mean of the two middle times (not the lower one).
    assert stats.median_time([100, 200, 300, 1000], [False, False, False, True]) == (250.0, False)
    # Exactly half censored: the median is not known to be below the budget.
    assert stats.median_time([100, 200, 1000, 1000], [False, False, True, True]) == (1000.0, True)
    assert stats.format_time(1000.0, True) == ">1k"
    assert stats.format_time(24_000.0, False) == "24k"
    assert stats.format_time(float("nan"), False) == ""


def test_mann_whitney_is_exact_under_ties():
    # 4 of 5 seeds at 100 steps and one censored, against 5 censored: the exact permutation
    # p-value is 6/252 = 0.0238 (the normal approximation said 0.00998: a false mark).
    fast = np.array([100, 100, 100, 100, 1001.0])
    never = np.full(5, 1001.0)
    assert stats.mann_whitney(-fast, -never).pvalue == pytest.approx(6 / 252)
    assert stats.significance(-fast, -never) == ""


def test_mann_whitney_matches_scipys_exhaustive_permutation_test_with_ties():
    from scipy import stats as sps

    rng = np.random.default_rng(3)
    for n_x, n_y in ((5, 5), (4, 7), (6, 3)):
        x = rng.integers(0, 4, n_x) / 4.0  # few distinct values: many ties
        y = rng.integers(0, 4, n_y) / 4.0
        if np.ptp(np.concatenate([x, y])) == 0:
            continue
        want = sps.mannwhitneyu(x, y, alternative="greater",
                                method=sps.PermutationMethod(n_resamples=np.inf))
        got = stats.mann_whitney(x, y)
        assert got.statistic == pytest.approx(want.statistic)
        assert got.pvalue == pytest.approx(want.pvalue, rel=1e-9)


def test_mann_whitney_is_exact_and_deterministic_at_10_vs_10_seeds():
    # 184 756 distinct splits: scipy's default permutation method would sample 9 999 of them
    # (p = 1e-4 at best, and a different p on every call).
    x, y = np.arange(10) + 10.0, np.arange(10) + 0.5
    assert stats.mann_whitney(x, y).pvalue == pytest.approx(1 / 184_756, rel=1e-12)
    a, b = np.r_[x[:7], y[:3]], np.r_[y[3:], x[7:]]
    assert stats.mann_whitney(a, b).pvalue == stats.mann_whitney(a, b).pvalue


def test_the_shared_mark_guards_missing_values():
    five, nan = np.arange(5.0), np.full(5, np.nan)
    assert stats.mark(five + 10, five) == "▲" and stats.mark(five, five + 10) == "▼"
    assert stats.mark(five, None) == stats.mark(five, nan) == stats.NO_BASELINE
    assert stats.mark(nan, five) == stats.NOT_TESTABLE
    steps = stats.Censored(five * 100, np.zeros(5, bool))
    assert stats.time_mark(steps, None) == stats.NO_BASELINE
    assert stats.time_mark(stats.Censored(nan, np.zeros(5, bool)), steps) == stats.NOT_TESTABLE
    later = stats.Censored(five * 100 + 1000, np.zeros(5, bool))
    assert stats.time_mark(steps, later) == "▲"  # earlier is better


def test_the_stop_rule_needs_the_level_held_two_epochs_in_a_row():
    assert stats.first_held([0.1, 0.95, 0.9, 1.0], 0.9) == 2
    assert stats.first_held([0.95, 0.1, 0.95], 0.9) is None  # never twice in a row
    assert stats.first_held([1.0], 0.9) is None and stats.first_held([1.0, 1.0], None) is None
