"""Agent names and episode records: plain data every module can import without loading a simulator.

:class:`EpisodeSpec` is one episode to play, whatever plays it (``rollout``, ``play``, an
executor's :class:`~chase_escape.runtime.executors.EpisodeTask`, ``evaluate``'s tasks);
:class:`Transition` is one env step as a learner sees it (what ``rollout.play`` yields);
:class:`Episode` is one whole episode summarised (what ``rollout.rollout`` returns, and the unit
the executors ship between processes and ``metrics.summarize`` aggregates).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

CHASER, ESCAPEE = "chaser_0", "escapee_0"
AGENTS = (CHASER, ESCAPEE)

#: Seconds an escapee's ``act`` may take before the episode is stopped with an error naming it.
ESCAPEE_TIMEOUT = 10.0


def step_info(distance: Any, heading_error: Any, chaser_speed: Any, caught: Any, catches: Any, fell: Any,
              escaped: Any, d_min: Any, step: Any, chaser_pose: Any, escapee_pose: Any, physics_error: Any,
              ) -> dict[str, Any]:  # fmt: skip
    """The facts every agent's step ``info`` carries (reward terms apart), the one set of keys of
    the single env (floats, poses as ``Pose2D``) and the batched game (arrays, one row per episode;
    poses ``(N, 3)``): ``distance`` and ``heading_error`` before any re-placement, the chaser's
    speed, this step's catch, the catches so far, ``fell`` (down, sticky), ``escaped``, the
    episode's ``d_min``, the step count, both poses and whether the physics blew up."""
    return {"distance": distance, "heading_error": heading_error, "chaser_speed": chaser_speed, "caught": caught,
            "catches": catches, "fell": fell, "escaped": escaped, "d_min": d_min, "step": step,
            "chaser_pose": chaser_pose, "escapee_pose": escapee_pose, "physics_error": physics_error}  # fmt: skip


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: the two policies (any spec :mod:`chase_escape.policies.actors` resolves), the env seed,
    ``reset`` options, the symmetry weight w3 of Eq. 1 and the time limit of one escapee ``act``."""

    chaser: Any
    escapee: Any = None
    seed: int | None = None
    options: dict[str, Any] | None = None
    symmetry_weight: float = 0.0
    escapee_timeout: float | None = ESCAPEE_TIMEOUT


class Transition(NamedTuple):
    """One env step as seen by a learner; ``state`` / ``next_state`` only with ``with_state=True``."""

    obs: dict[str, np.ndarray]
    actions: dict[str, np.ndarray]
    rewards: dict[str, float]
    next_obs: dict[str, np.ndarray]
    terminations: dict[str, bool]
    truncations: dict[str, bool]
    infos: dict[str, dict[str, Any]]
    state: np.ndarray | None = None
    next_state: np.ndarray | None = None


class BatchTransition(NamedTuple):
    """One step of N episodes side by side (what ``batched_rollout.play_batch`` yields): arrays with
    one row per episode. Rows where ``active`` is False did not step (their episode had ended):
    their values are the frozen last ones and a learner skips them. ``symmetry``: the symmetry
    penalty subtracted from each row's chaser reward (``None`` when ``symmetry_weight`` is 0)."""

    obs: dict[str, np.ndarray]
    actions: dict[str, np.ndarray]
    rewards: dict[str, np.ndarray]
    next_obs: dict[str, np.ndarray]
    terminations: np.ndarray
    truncations: np.ndarray
    active: np.ndarray
    state: np.ndarray | None = None
    next_state: np.ndarray | None = None
    symmetry: np.ndarray | None = None


@dataclass
class Episode:
    """One episode; ``outcome`` is ``"catch"`` (caught before any fall), ``"fall"`` or ``"escape"``."""

    seed: int | None
    returns: dict[str, float]
    length: int
    catches: int
    first_catch_step: int | None
    fall_step: int | None
    escaped: bool
    end_reason: str
    symmetry_penalty: float
    mean_distance: float
    mean_speed: float
    mean_heading_error: float
    escapee: str = ""
    trajectory: dict[str, np.ndarray] | None = field(default=None, repr=False)
    #: ``(count, sum, sum of squares)`` of the chaser's observations, with ``obs_stats=True``.
    obs_stats: tuple[int, np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @property
    def outcome(self) -> str:
        if self.first_catch_step is not None and (self.fall_step is None or self.first_catch_step <= self.fall_step):
            return "catch"
        return "fall" if self.fall_step is not None else "escape"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("trajectory")
        d.pop("obs_stats")
        d["outcome"] = self.outcome
        return d
