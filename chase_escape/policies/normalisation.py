"""Running observation statistics for ARS-style normalisation (Mania et al. 2018, "V2"): the input
of a policy becomes ``(s - mean) / std`` with the statistics of every observation the trainer's
rollouts visited; they are not parameters, they travel and save with the policy."""

from __future__ import annotations

import numpy as np


class RunningMeanStd:
    """Mean and variance of every observation seen, merged batch by batch (Chan et al.'s parallel
    update), for ARS-style normalisation. ``std`` is 1 where the variance is below ``1e-8``
    (a constant input, e.g. the target's fixed height), as in ARS."""

    def __init__(self, dim: int) -> None:
        self.count = 0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)  # sum of squared deviations from the mean

    def update(self, count: int, total: np.ndarray, total_sq: np.ndarray) -> None:
        """Merge a batch given as its size, sum and sum of squares."""
        if count <= 0:
            return
        b_mean = total / count
        b_m2 = np.maximum(total_sq - count * b_mean * b_mean, 0.0)
        n = self.count + count
        delta = b_mean - self.mean
        self.mean = self.mean + delta * (count / n)
        self.m2 = self.m2 + b_m2 + delta * delta * (self.count * count / n)
        self.count = n

    @property
    def var(self) -> np.ndarray:
        return self.m2 / self.count if self.count > 1 else np.ones_like(self.mean)

    @property
    def std(self) -> np.ndarray:
        var = self.var
        return np.where(var < 1e-8, 1.0, np.sqrt(np.maximum(var, 1e-8)))
