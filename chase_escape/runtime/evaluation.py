"""``evaluate``: many episodes of a chaser against one escapee or an ensemble, through an executor.

Episode ``i`` uses the env seed ``seed + i``; with an ensemble, the escapee of episode ``i`` is
drawn from a generator seeded by that seed, so the same call gives the same episodes on every
executor. Chaser and escapee names are resolved here, in the calling process, so policies
registered at run time work on pool and Ray workers too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from chase_escape.core.metrics import format_summary, summarize
from chase_escape.core.records import ESCAPEE_TIMEOUT, Episode, EpisodeSpec
from chase_escape.policies.actors import make_chaser
from chase_escape.policies.escapees import NamedEscapee, make_escapee
from chase_escape.runtime.executors import EpisodeTask, SerialExecutor


def resolve_escapee(spec: Any) -> NamedEscapee:
    """A picklable, named escapee policy from anything ``make_escapee`` takes (``None``: static)."""
    if isinstance(spec, NamedEscapee):
        return spec
    spec = "static" if spec is None else spec
    name = spec if isinstance(spec, str) else type(spec).__name__
    return NamedEscapee(name, make_escapee(spec))


def resolve_chaser(spec: Any) -> Any:
    """A registered chaser name made into its policy here, so that names registered at run time
    work on pool and Ray workers; ``"mlp:<path>"`` and policy objects travel as they are."""
    if isinstance(spec, str) and not spec.startswith("mlp:"):
        return make_chaser(spec)
    return spec


@dataclass
class Evaluation:
    episodes: list[Episode]
    summary: dict[str, Any]

    def __str__(self) -> str:
        return format_summary(self.summary)


def policy_env_kwargs(env_kwargs: dict[str, Any], chaser: Any) -> dict[str, Any]:
    """``env_kwargs`` completed with what a saved chaser policy (``"mlp:<path>"`` or a loaded one)
    records of the robot it was trained on: its ``action_repeat`` where ``env_kwargs`` gives none,
    its robot where they name none, and its ``action_scale`` where they name that robot. What
    ``env_kwargs`` sets stays; other chasers leave them as they are."""
    if isinstance(chaser, str) and chaser.startswith("mlp:"):
        from chase_escape.policies.gaits import load_policy

        metadata = load_policy(chaser.removeprefix("mlp:"), role="chaser").metadata
    else:
        metadata = getattr(chaser, "metadata", None) or {}
    if "robot" not in metadata:
        return env_kwargs
    from chase_escape.robots import policy_chaser

    out = dict(env_kwargs)
    if "action_repeat" not in out and "action_repeat" in metadata:
        out["action_repeat"] = int(metadata["action_repeat"])
    robot = out.get("chaser", metadata["robot"])
    if isinstance(robot, str):
        out["chaser"] = policy_chaser(robot, metadata)
    return out


def evaluation_tasks(
    env_kwargs: dict[str, Any],
    chaser: Any,
    escapee: Any = None,
    episodes: int = 10,
    seed: int = 0,
    options: dict[str, Any] | None = None,
    symmetry_weight: float = 0.0,
    escapee_timeout: float | None = ESCAPEE_TIMEOUT,
    batched: bool = True,
) -> list[EpisodeTask]:
    pool = [resolve_escapee(e) for e in (escapee if isinstance(escapee, (list, tuple)) else [escapee])]
    chaser = resolve_chaser(chaser)
    tasks = []
    for i in range(episodes):
        s = seed + i
        pick = 0 if len(pool) == 1 else int(np.random.default_rng([s, 2]).integers(len(pool)))
        episode = EpisodeSpec(chaser, pool[pick], s, options, symmetry_weight, escapee_timeout)
        tasks.append(EpisodeTask(dict(env_kwargs), episode, batched=batched))
    return tasks


def evaluate(
    env_kwargs: dict[str, Any],
    chaser: Any,
    escapee: Any | Sequence[Any] = None,
    episodes: int = 10,
    seed: int = 0,
    executor: Any = None,
    options: dict[str, Any] | None = None,
    symmetry_weight: float = 0.0,
    escapee_timeout: float | None = ESCAPEE_TIMEOUT,
    batched: bool = True,
) -> Evaluation:
    """Run ``episodes`` episodes and aggregate them (see :func:`chase_escape.core.metrics.summarize`).

    Args:
        env_kwargs: keywords of :class:`chase_escape.ChaseEscapeEnv` (e.g. ``{"chaser": "unicycle",
            "scenario": "learned"}``).
        chaser: the chaser policy (an ``MLPPolicy``, ``"mlp:<path>"``, a callable, ``"pursuit"``...).
        escapee: one escapee (name, ``"mlp:<path>"``, policy object) or a list to draw from.
        executor: an executor from :mod:`chase_escape.runtime.executors`; serial if omitted.
        escapee_timeout: seconds one ``act`` of a user's escapee may take (``None``: no limit).
        batched: kinematic chasers step all of a worker's episodes as one array batch
            (:mod:`chase_escape.envs.batched`); ``False`` runs the single env episode by episode.

    A saved chaser policy brings its robot and ``action_repeat`` where ``env_kwargs`` leave them
    out (:func:`policy_env_kwargs`), as ``chase-escape eval`` does.
    """
    env_kwargs = policy_env_kwargs(env_kwargs, chaser)
    tasks = evaluation_tasks(env_kwargs, chaser, escapee, episodes, seed, options, symmetry_weight, escapee_timeout,
                             batched)  # fmt: skip
    results = (executor or SerialExecutor()).map(tasks)
    return Evaluation(results, summarize(results))
