"""What an executor runs: :class:`EpisodeTask` (everything one episode depends on), the per-worker
env cache, :func:`run_tasks` (a worker's chunk, batched where it can be) and :class:`SerialExecutor`
(in this process; the base of the others). See :mod:`chase_escape.runtime.executors`."""

from __future__ import annotations

import numbers
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable, Protocol

from chase_escape.core.records import Episode, EpisodeSpec
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.runtime.rollouts import rollout


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run: ``rollout(env(**env_kwargs), episode, record=..., obs_stats=...)``."""

    env_kwargs: dict[str, Any]
    episode: EpisodeSpec
    record: bool = False
    obs_stats: bool = False
    #: run with the other batchable tasks of its chunk in one array-stepped game (kinematic chasers
    #: only; see :mod:`chase_escape.envs.batched`); ``False`` forces the single-env loop
    batched: bool = True

    def batch_key(self) -> str | None:
        """Tasks with equal keys can share one :func:`chase_escape.envs.batched.rollout_batch`; ``None``:
        this task runs on its own."""
        from chase_escape.envs.batched import is_batchable

        e = self.episode
        if not self.batched or self.record or not is_batchable(self.env_kwargs):
            return None
        if e.options and set(e.options) - {"d_min"}:
            return None
        return repr((sorted(self.env_kwargs.items()), e.symmetry_weight, self.obs_stats, e.escapee_timeout))


_ENV_CACHE: OrderedDict[str, Any] = OrderedDict()
_ENV_CACHE_SIZE = 4


def _cached_env(env_kwargs: dict[str, Any]) -> ChaseEscapeEnv:
    key = repr(sorted(env_kwargs.items()))
    env = _ENV_CACHE.get(key)
    if env is None:
        env = ChaseEscapeEnv(**env_kwargs)
        _ENV_CACHE[key] = env
        if len(_ENV_CACHE) > _ENV_CACHE_SIZE:
            _ENV_CACHE.popitem(last=False)[1].close()
    else:
        _ENV_CACHE.move_to_end(key)
    return env


def run_task(task: EpisodeTask) -> Episode:
    """Run one task on this process's cached env."""
    env = _cached_env(task.env_kwargs)
    return rollout(env, task.episode, record=task.record, obs_stats=task.obs_stats)


def run_tasks(tasks: list[EpisodeTask]) -> list[Episode]:
    """Run tasks in order: the batchable ones together (one batch per key), the rest one by one."""
    from chase_escape.runtime.batched_rollout import rollout_batch

    out: list[Episode | None] = [None] * len(tasks)
    batches: dict[str, list[int]] = {}
    for i, task in enumerate(tasks):
        key = task.batch_key()
        if key is None:
            out[i] = run_task(task)
        else:
            batches.setdefault(key, []).append(i)
    for rows in batches.values():
        batch = [tasks[i] for i in rows]
        first, specs = batch[0], [t.episode for t in batch]
        episodes = rollout_batch(first.env_kwargs, [e.chaser for e in specs], [e.escapee for e in specs],
                                 [e.seed for e in specs], [e.options for e in specs], specs[0].symmetry_weight,
                                 first.obs_stats, specs[0].escapee_timeout)  # fmt: skip
        for i, episode in zip(rows, episodes):
            out[i] = episode
    return out  # type: ignore[return-value]


def split_into_chunks(tasks: list[EpisodeTask], n: int) -> list[list[EpisodeTask]]:
    """At most ``n`` consecutive chunks of near-equal size (a few per worker balances the load)."""
    size = max(1, -(-len(tasks) // n))
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


class Executor(Protocol):
    workers: int

    def map(self, tasks: list[EpisodeTask]) -> list[Episode]: ...

    def call(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]: ...

    def close(self) -> None: ...


class SerialExecutor:
    workers = 1

    def map(self, tasks: list[EpisodeTask]) -> list[Episode]:
        return run_tasks(list(tasks))

    def call(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        """``[fn(item) for item in items]``: any work, not only episodes (e.g. grid-search trials)."""
        return [fn(item) for item in items]

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def check_workers(workers: Any) -> int:
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
    return int(workers)
