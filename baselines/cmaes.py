"""A short pycma wrapper (the EvoJAX ``cma_wrapper`` pattern): ask -> evaluate -> tell, maximising.

pycma minimises, so fitness is negated on ``tell``. Its normal draws come from our own seeded
``numpy.random.Generator`` (pycma's ``randn`` option) instead of NumPy's global state, so a pickled
``CMAES`` carries its whole random state and a resumed run draws exactly what an uninterrupted one
would. ``diagonal=True`` (pycma's ``CMA_diagonal``) by default: at the MLP's ~6.7k dimensions full
CMA costs seconds per iteration and its covariance learning rates (~4e-8) learn nothing.
"""

from __future__ import annotations

import math

import cma
import numpy as np


class _Randn:
    """``randn(n, dim)`` for pycma from a private generator (picklable, unlike a lambda)."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class CMAES:
    """Maximise a fitness over parameter vectors.

    Args:
        x0: initial mean.
        sigma0: initial step size (paper: 0.1).
        popsize: candidates per iteration (paper: 256).
        seed: seeds the sampling generator.
        diagonal: diagonal covariance (separable CMA); ``False`` for full CMA.
        mirrored: mirrored (antithetic) sampling, unconditional: candidates ``2k`` and ``2k + 1``
            are ``mean + sigma z`` and ``mean - sigma z`` (pycma's ``CMA_mirrors``, method 0).
        mean_lr: learning rate of the mean (pycma's ``CMA_cmean``; 1 is standard CMA-ES).
    """

    def __init__(
        self,
        x0: np.ndarray,
        sigma0: float,
        popsize: int,
        seed: int,
        diagonal: bool = True,
        mirrored: bool = False,
        mean_lr: float = 1.0,
    ) -> None:
        opts = {
            "popsize": int(popsize),
            "CMA_diagonal": bool(diagonal),
            "CMA_cmean": float(mean_lr),
            "randn": _Randn(seed),
            "seed": math.nan,  # pycma's global seeding is off: the generator above is the seed
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "tolx": 0,
            "tolfun": 0,
            "tolflatfitness": 10**9,
            "tolfunhist": 0,
            "tolstagnation": 10**9,
            "maxiter": math.inf,
        }
        if mirrored:  # otherwise pycma's default (no mirrors from population 6 up) stays
            opts.update(CMA_mirrors=int(popsize) // 2, CMA_mirrormethod=0)
        self.es = cma.CMAEvolutionStrategy(np.asarray(x0, dtype=np.float64), sigma0, opts)
        self._pending: list[np.ndarray] | None = None

    @property
    def popsize(self) -> int:
        return self.es.popsize

    def ask(self) -> np.ndarray:
        """``(popsize, dim)`` candidates."""
        self._pending = self.es.ask()
        return np.array(self._pending)

    def tell(self, fitness: np.ndarray) -> None:
        """Fitness of the last ``ask``'s candidates, higher is better."""
        if self._pending is None:
            raise RuntimeError("CMAES.tell() without a preceding ask()")
        fitness = np.asarray(fitness, dtype=np.float64)
        if fitness.shape != (len(self._pending),):
            raise ValueError(f"CMAES.tell: expected {len(self._pending)} fitness values, got shape {fitness.shape}")
        self.es.tell(self._pending, (-fitness).tolist())
        self._pending = None

    @property
    def mean(self) -> np.ndarray:
        """The distribution mean (pycma's ``xfavorite``), what we evaluate and deploy."""
        return np.array(self.es.mean)

    @property
    def sigma(self) -> float:
        return float(self.es.sigma)
