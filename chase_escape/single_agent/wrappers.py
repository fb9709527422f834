"""Single-agent Gymnasium views of the game, for single-agent learners such as SB3.

``ChaserEnv(escapee=...)``: the chaser alone, the escapee played by a policy; with a list of
escapees one is drawn per episode (an ensemble, as in Algorithm 1's LearnToChase).
``EscapeeEnv(chaser=...)``: the escapee alone against a fixed chaser policy, in ``escape`` mode,
optionally with ``d_min`` drawn per episode (as in LearnToEscape: ``(0.5, 1.0]``).
``ChaserParallelEnv(escapee=...)``: ``ChaserEnv`` as a PettingZoo ``ParallelEnv`` whose one agent is
the chaser, for MARL libraries that take PettingZoo envs only (BenchMARL, TorchRL's wrapper).
The reward is the agent's env reward (for the chaser: Eq. 1 without the symmetry term, which needs
the learner's own policy; see :mod:`chase_escape.runtime.rollouts`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from chase_escape.core.records import CHASER, ESCAPEE
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.actors import Actor
from chase_escape.runtime.evaluation import resolve_escapee
from chase_escape.runtime.rollouts import ESCAPEE_TIMEOUT, escapee_rng
from chase_escape.single_agent import registration  # noqa: F401  (the Gymnasium ids)


class ChaserEnv(gym.Env):
    """The chaser's view. Keywords other than ``escapee`` go to :class:`ChaseEscapeEnv`.

    Args:
        escapee: a name, ``"mlp:<path>"``, a policy object, or a list of them (one per episode).
        scenario: defaults to ``"learned"``, where the escapee policy moves the dot-bot.
        escapee_timeout: seconds one ``act`` of a user's escapee may take (``None``: no limit).
    """

    metadata = ChaseEscapeEnv.metadata

    def __init__(
        self,
        escapee: Any | Sequence[Any] = "static",
        scenario: Any = "learned",
        escapee_timeout: float | None = ESCAPEE_TIMEOUT,
        **env_kwargs: Any,
    ):
        self.game = ChaseEscapeEnv(scenario=scenario, **env_kwargs)
        specs = list(escapee) if isinstance(escapee, (list, tuple)) else [escapee]
        if not specs:
            raise ValueError("ChaserEnv: expected at least one escapee, got an empty list")
        limits = self.game.escapee.config
        self.escapees = [Actor("escapee", resolve_escapee(s), limits, escapee_timeout) for s in specs]
        if not self.game.scenario.escapee_acts and any(a.name != "static" for a in self.escapees):
            raise ValueError(
                f"ChaserEnv: scenario {self.game.scenario.name!r} keeps the escapee still, so escapee "
                f"{[a.name for a in self.escapees]} would be ignored; use scenario='learned'"
            )
        self.observation_space = self.game.observation_space(CHASER)
        self.action_space = self.game.action_space(CHASER)
        self.render_mode = self.game.render_mode

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31))
        self.escapee = self.escapees[int(self.np_random.integers(len(self.escapees)))]
        obs, infos = self.game.reset(seed=episode_seed, options=options)
        self.escapee.reset(escapee_rng(episode_seed))
        self._obs, self._info = obs, infos
        return obs[CHASER], {**infos[CHASER], "escapee": self.escapee.name}

    def step(self, action: Any):
        actions = {CHASER: action, ESCAPEE: self.escapee.act(self._obs[ESCAPEE], self._info[ESCAPEE])}
        obs, rewards, terms, truncs, infos = self.game.step(actions)
        self._obs, self._info = obs, infos
        info = {**infos[CHASER], "escapee": self.escapee.name}
        return obs[CHASER], rewards[CHASER], terms[CHASER], truncs[CHASER], info

    def render(self):
        return self.game.render()

    def close(self) -> None:
        self.game.close()


class EscapeeEnv(gym.Env):
    """The escapee's view against a fixed chaser policy (``MLPPolicy``, ``"mlp:<path>"``, callable).

    Args:
        chaser_policy: the chaser's policy.
        d_min_range: ``(low, high)``: draw ``d_min`` uniformly per episode (paper: (0.5, 1.0]);
            ``None`` keeps the env's ``d_min``.
    """

    metadata = ChaseEscapeEnv.metadata

    def __init__(
        self,
        chaser_policy: Any,
        d_min_range: tuple[float, float] | None = (0.5, 1.0),
        scenario: Any = "learned",
        mode: str = "escape",
        **env_kwargs: Any,
    ):
        self.game = ChaseEscapeEnv(scenario=scenario, mode=mode, **env_kwargs)
        self.chaser = Actor("chaser", chaser_policy)
        self.d_min_range = d_min_range
        self.observation_space = self.game.observation_space(ESCAPEE)
        self.action_space = self.game.action_space(ESCAPEE)
        self.render_mode = self.game.render_mode

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        if self.d_min_range is not None and "d_min" not in options:
            low, high = self.d_min_range
            options["d_min"] = high - (high - low) * float(self.np_random.random())  # in (low, high]
        episode_seed = int(self.np_random.integers(2**31))
        obs, infos = self.game.reset(seed=episode_seed, options=options)
        self.chaser.reset(np.random.default_rng([episode_seed, 3]))  # as rollout.play: a gait restarts its phase
        self._obs, self._info = obs, infos
        return obs[ESCAPEE], infos[ESCAPEE]

    def step(self, action: Any):
        actions = {CHASER: self.chaser.act(self._obs[CHASER], self._info[CHASER]), ESCAPEE: action}
        obs, rewards, terms, truncs, infos = self.game.step(actions)
        self._obs, self._info = obs, infos
        return obs[ESCAPEE], rewards[ESCAPEE], terms[ESCAPEE], truncs[ESCAPEE], infos[ESCAPEE]

    def render(self):
        return self.game.render()

    def close(self) -> None:
        self.game.close()


class ChaserParallelEnv(ParallelEnv):
    """The chaser as the one agent (``chaser_0``) of a PettingZoo ``ParallelEnv``; the escapee is
    played by a policy, exactly as in :class:`ChaserEnv` (same keywords, same episodes for the same
    seed). ``state()`` is the game's global state, for centralised critics. The infos are the
    env's own (numbers only, as TorchRL's wrapper needs): the escapee's name is not among them."""

    metadata = ChaseEscapeEnv.metadata

    def __init__(self, escapee: Any | Sequence[Any] = "static", **kwargs: Any) -> None:
        self.view = ChaserEnv(escapee=escapee, **kwargs)
        self.game = self.view.game
        self.possible_agents = [CHASER]
        self.agents: list[str] = []
        self.state_space = self.game.state_space
        self.render_mode = self.view.render_mode
        self.metadata = self.game.metadata

    def observation_space(self, agent: str) -> gym.Space:
        return self.view.observation_space if agent == CHASER else self._unknown(agent)

    def action_space(self, agent: str) -> gym.Space:
        return self.view.action_space if agent == CHASER else self._unknown(agent)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, _ = self.view.reset(seed=seed, options=options)
        self.agents = [CHASER]
        return {CHASER: obs}, {CHASER: self.view._info[CHASER]}

    def step(self, actions: dict[str, Any]):
        if not isinstance(actions, dict) or set(actions) != {CHASER}:
            got = sorted(actions) if isinstance(actions, dict) else type(actions).__name__
            raise KeyError(f"step(): expected a dict with the one agent {CHASER!r}, got {got}")
        obs, reward, terminated, truncated, _ = self.view.step(actions[CHASER])
        if terminated or truncated:
            self.agents = []
        info = self.view._info[CHASER]
        return {CHASER: obs}, {CHASER: reward}, {CHASER: terminated}, {CHASER: truncated}, {CHASER: info}

    def state(self) -> np.ndarray:
        return self.game.state()

    def render(self):
        return self.game.render()

    def close(self) -> None:
        self.view.close()

    @staticmethod
    def _unknown(agent: str) -> Any:
        raise KeyError(f"ChaserParallelEnv: the one agent is {CHASER!r}, got {agent!r}")


__all__ = ["ChaserEnv", "ChaserParallelEnv", "EscapeeEnv"]
