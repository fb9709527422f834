"""Comparing trained chasers across seeds, as reviewers of RL comparisons ask (Agarwal et al. 2021,
"Deep RL at the edge of the statistical precipice"): the mean and the interquartile mean (IQM) of
each row's per-seed scores with 95 % stratified bootstrap intervals, and the probability that one
row improves on another, ``P(X > Y)``, with its interval; and, from the measured spread, how many
seeds a difference of means needs to show (:func:`seeds_needed`).

Scores are a ``(runs, tasks)`` matrix per row: one run per seed, one column per evaluation set
(e.g. pooled unseen catch, best-response escape rate). The bootstrap is *stratified*: each task's
runs are resampled on their own, which is what scipy's ``bootstrap`` does with one sample per task.
We use ``scipy.stats.bootstrap`` (percentile intervals, as rliable): rliable itself does not import
beside the current pandas / arch releases (``arch 7.2``: ``deprecate_kwarg() missing ... new_arg_name``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

REPS = 2000
CONFIDENCE = 0.95


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of every score of the matrix: the mean of its middle 50 %.

    ``scipy.stats.trim_mean(scores, 0.25)``'s own steps (the same partition, slice and mean, so the
    same bits) without its argument handling, which was most of the aggregate's time (2000 bootstrap
    calls per interval: 26 s for the study's aggregate, 5 s without it)."""
    flat = np.asarray(scores, dtype=np.float64).ravel()
    cut = int(0.25 * flat.size)
    return float(np.mean(np.partition(flat, (cut, flat.size - cut - 1))[cut : flat.size - cut]))


def mean(scores: np.ndarray) -> float:
    return float(np.mean(scores))


def _columns(scores: ArrayLike) -> list[np.ndarray]:
    scores = np.asarray(scores, dtype=np.float64)
    if scores.ndim == 1:
        scores = scores[:, None]
    if scores.ndim != 2 or scores.shape[0] < 2:
        raise ValueError(f"scores: expected a (runs, tasks) matrix with at least 2 runs, got shape {scores.shape}")
    return [scores[:, t] for t in range(scores.shape[1])]


def interval(scores: ArrayLike, statistic: Callable[[np.ndarray], float], seed: int = 0,
             reps: int = REPS) -> tuple[float, float, float]:  # fmt: skip
    """``(point, low, high)``: ``statistic`` of the matrix and its stratified bootstrap interval."""
    columns = _columns(scores)
    point = statistic(np.column_stack(columns))
    res = stats.bootstrap(columns, lambda *cols: statistic(np.column_stack(cols)), n_resamples=reps,
                          vectorized=False, confidence_level=CONFIDENCE, method="percentile",
                          rng=np.random.default_rng(seed))  # fmt: skip
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def _improvement(x_cols: list[np.ndarray], y_cols: list[np.ndarray]) -> float:
    """Mean over tasks of ``P(X > Y) + P(X = Y) / 2`` (the Mann-Whitney U statistic over ``n m``)."""
    out = []
    for x, y in zip(x_cols, y_cols):
        diff = x[:, None] - y[None, :]
        out.append(float(np.mean(diff > 0) + 0.5 * np.mean(diff == 0)))
    return float(np.mean(out))


def probability_of_improvement(x: ArrayLike, y: ArrayLike, seed: int = 0,
                               reps: int = REPS) -> tuple[float, float, float]:  # fmt: skip
    """``(P(X > Y), low, high)`` for two rows' ``(runs, tasks)`` matrices (runs may differ in number,
    tasks must match), each row's runs resampled on their own within each task."""
    x_cols, y_cols = _columns(x), _columns(y)
    if len(x_cols) != len(y_cols):
        raise ValueError(f"probability_of_improvement: {len(x_cols)} tasks against {len(y_cols)}")
    k = len(x_cols)
    point = _improvement(x_cols, y_cols)
    res = stats.bootstrap([*x_cols, *y_cols], lambda *cols: _improvement(list(cols[:k]), list(cols[k:])),
                          n_resamples=reps, vectorized=False, confidence_level=CONFIDENCE, method="percentile",
                          rng=np.random.default_rng(seed))  # fmt: skip
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def seeds_needed(x: ArrayLike, y: ArrayLike, power: float = 0.8, alpha: float = 0.05) -> int | None:
    """Seeds per row for a two-sided test of equal means at level ``alpha`` to detect the measured
    difference with probability ``power``, from the measured spread (the normal approximation
    ``n = 2 ((z_{1 - alpha/2} + z_power) s / d)^2``, ``d`` the difference of the rows' mean scores,
    ``s`` their pooled per-seed standard deviation); ``None`` where the means are equal (no number
    of seeds separates them). The answer to "how many seeds would settle it", as far as two or
    three seeds can estimate a spread."""
    # each run's mean over the tasks, one score per seed
    xs, ys = (np.asarray(v, dtype=np.float64) for v in (x, y))
    xs, ys = xs.reshape(xs.shape[0], -1).mean(axis=1), ys.reshape(ys.shape[0], -1).mean(axis=1)
    d = abs(float(xs.mean() - ys.mean()))
    if d == 0.0:
        return None
    s = float(np.sqrt((xs.var(ddof=1) + ys.var(ddof=1)) / 2))
    z = stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)
    return max(2, int(np.ceil(2 * (z * s / d) ** 2)))


def summary_table(rows: Mapping[str, ArrayLike], reference: str, seed: int = 0, reps: int = REPS) -> list[dict]:
    """One dict per row: runs, mean and IQM with their intervals, and ``P(reference > row)`` with its
    interval for every other row."""
    out = []
    for label, scores in rows.items():
        m, m_lo, m_hi = interval(scores, mean, seed, reps)
        q, q_lo, q_hi = interval(scores, iqm, seed, reps)
        row = {"row": label, "runs": int(np.asarray(scores).shape[0]), "mean": m, "mean_ci": [m_lo, m_hi],
               "iqm": q, "iqm_ci": [q_lo, q_hi]}  # fmt: skip
        if label != reference:
            p, lo, hi = probability_of_improvement(rows[reference], scores, seed, reps)
            row[f"p_{reference}_better"] = p
            row[f"p_{reference}_better_ci"] = [lo, hi]
            row["seeds_needed"] = seeds_needed(rows[reference], scores)
        out.append(row)
    return out


__all__ = ["interval", "iqm", "mean", "probability_of_improvement", "seeds_needed", "summary_table"]
