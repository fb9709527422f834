"""The study's statistics on hand-made score matrices: known means and IQMs, intervals that cover
the true value of a known distribution, and the probability of improvement at its extremes."""

from __future__ import annotations

import numpy as np
import pytest

from chase_escape_baselines.experiments.statistics import (
    interval,
    iqm,
    mean,
    probability_of_improvement,
    seeds_needed,
    summary_table,
)


def test_mean_and_iqm_of_a_hand_made_matrix():
    scores = np.array([[0.0, 10.0], [1.0, 11.0], [2.0, 12.0], [100.0, 13.0]])  # 8 scores, one outlier
    assert mean(scores) == pytest.approx(149.0 / 8)
    # sorted: 0 1 2 10 11 12 13 100; the middle half is 2 10 11 12
    assert iqm(scores) == pytest.approx((2 + 10 + 11 + 12) / 4)


def test_iqm_gives_scipys_trim_mean_to_the_bit():
    """The committed aggregates were made with ``scipy.stats.trim_mean``; the faster ``iqm`` must
    give the same floats, or regenerating them would change their digits."""
    from scipy import stats

    rng = np.random.default_rng(5)
    for size in range(1, 40):
        for scores in (rng.random(size), rng.integers(0, 5, (size, 2)) / 3, rng.normal(60, 20, (size, 3))):
            assert iqm(scores) == float(stats.trim_mean(np.ravel(scores), 0.25)), scores


def test_the_bootstrap_interval_covers_the_true_mean_of_a_known_distribution():
    rng = np.random.default_rng(3)
    samples = rng.normal(0.6, 0.1, size=(40, 2))  # 40 runs, 2 tasks, true mean 0.6
    point, low, high = interval(samples, mean, seed=0, reps=1000)
    assert low < 0.6 < high and low < point < high
    assert high - low < 0.06  # about 4 standard errors of a 80-score mean (0.1 / sqrt(80) = 0.011)
    point_q, low_q, high_q = interval(samples, iqm, seed=0, reps=1000)
    assert low_q < 0.6 < high_q
    assert interval(samples, mean, seed=0, reps=1000) == (point, low, high)  # a fixed seed repeats


def test_a_row_that_beats_every_run_has_probability_one_and_equal_rows_one_half():
    better, worse = np.array([[0.9], [0.8], [0.95]]), np.array([[0.1], [0.2], [0.3], [0.25]])
    assert probability_of_improvement(better, worse, reps=200) == (1.0, 1.0, 1.0)
    p, low, high = probability_of_improvement(worse, worse, reps=500)
    assert p == 0.5 and low < 0.5 < high
    # half the pairs above, half below: 0.5 exactly
    assert probability_of_improvement(np.array([[1.0], [3.0]]), np.array([[2.0], [2.0]]), reps=50)[0] == 0.5


def test_summary_table_names_every_row_and_compares_against_the_reference():
    rows = {"pi_adversary": np.array([[0.7], [0.8], [0.75]]), "pi_cone": np.array([[0.5], [0.55], [0.6]])}
    table = summary_table(rows, "pi_adversary", reps=300)
    assert [r["row"] for r in table] == ["pi_adversary", "pi_cone"]
    assert table[1]["p_pi_adversary_better"] == 1.0 and "p_pi_adversary_better" not in table[0]
    assert table[0]["mean"] == pytest.approx(0.75) and table[0]["mean_ci"][0] <= 0.75 <= table[0]["mean_ci"][1]


def test_one_run_is_refused():
    with pytest.raises(ValueError, match="at least 2 runs"):
        interval(np.array([[0.5]]), mean)


def test_seeds_needed_follows_the_normal_approximation():
    # means 0.75 and 0.55 (d = 0.2), per-seed standard deviations 0.05 and 0.05 (s = 0.05):
    # n = 2 ((1.960 + 0.842) 0.05 / 0.2)^2 = 0.98 -> at least 2 seeds
    x, y = np.array([[0.7], [0.8], [0.75]]), np.array([[0.5], [0.6], [0.55]])
    assert seeds_needed(x, y) == 2
    # the same spread, a 4x smaller difference: 16 x 0.98 = 15.7 -> 16 seeds
    assert seeds_needed(x, y + 0.15) == 16
    assert seeds_needed(x, x) is None  # equal means: no number of seeds separates them
    table = summary_table({"a": x, "b": y + 0.15}, "a", reps=100)
    assert table[1]["seeds_needed"] == 16 and "seeds_needed" not in table[0]
