"""One LearnToEscape iteration (Algorithm 1, lines 9-13): every escapee's CMA-ES asks for its
candidates, each candidate plays ``escape``-mode rollouts against one fixed chaser on its seeds,
and each CMA-ES is told its candidates' mean escapee return ``d_t - d_{t-1}`` summed over the
episode. Algorithm 1's escape stages and the best-response test both train escapees with it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from chase_escape.core.records import Episode, EpisodeSpec
from chase_escape.runtime.executors import EpisodeTask

from .cma import CMAES


def learn_to_escape_step(
    cmas: Sequence[CMAES],
    seeds: Sequence[Sequence[int]],
    d_mins: Sequence[float],
    chaser: Any,
    env_kwargs: dict[str, Any],
    escapee: Callable[[int, np.ndarray], Any],
    executor: Any,
    batched: bool = True,
) -> tuple[list[np.ndarray], list[Episode]]:
    """Ask, play and tell once for every escapee ``k``: its candidates escape ``chaser`` in
    ``env_kwargs`` (escape mode) on ``seeds[k]`` with catch distance ``d_mins[k]``; ``escapee(k, x)``
    makes candidate ``x`` of escapee ``k`` a named escapee. Returns each escapee's candidate
    fitnesses (as told) and the episodes, in the order played."""
    tasks, sizes = [], []
    for k, (cma, seeds_k) in enumerate(zip(cmas, seeds)):
        candidates = cma.ask()
        sizes.append(len(candidates))
        options = {"d_min": d_mins[k]}
        tasks += [EpisodeTask(env_kwargs, EpisodeSpec(chaser, escapee(k, x), seed, options), batched=batched)
                  for x in candidates for seed in seeds_k]  # fmt: skip
    episodes = executor.map(tasks)
    returns = np.array([e.returns["escapee_0"] for e in episodes])
    fitness, i = [], 0
    for k, cma in enumerate(cmas):
        n = sizes[k] * len(seeds[k])
        fit = returns[i : i + n].reshape(sizes[k], -1).mean(axis=1)
        i += n
        cma.tell(fit)
        fitness.append(fit)
    return fitness, episodes


__all__ = ["learn_to_escape_step"]
