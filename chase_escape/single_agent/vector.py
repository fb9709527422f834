"""``ChaserEnv`` x N on the batched kinematic game, as a Gymnasium ``VectorEnv`` (CleanRL style).

:class:`ChaserVectorEnv` is what ``gymnasium.vector.SyncVectorEnv([lambda: ChaserEnv(...)] * N,
autoreset_mode="SameStep")`` gives for a kinematic chaser, stepped as arrays: row ``i`` is the
``ChaserEnv`` seeded ``seed + i`` (its episode seeds and escapee draws come from its own
generator, as ``ChaserEnv.reset`` draws them), and an episode that ends is reset in the same step
(its last observation in ``infos["final_obs"]``, masked by ``infos["_final_obs"]``). Learned
(``MLPPolicy``) escapees run batched, one matrix product per escapee of the list; other escapees
are called row by row, each row with its own copy.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from chase_escape.core.records import CHASER, ESCAPEE
from chase_escape.envs.batched import BatchedGame, check_batch_actions
from chase_escape.envs.bounds import observation_bounds
from chase_escape.policies.actors import Actor
from chase_escape.policies.escapees import ESCAPEE_TIMEOUT, MLPEscapee
from chase_escape.runtime.evaluation import resolve_escapee
from chase_escape.runtime.rollouts import escapee_rng


class ChaserVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` chaser views (``chase_escape.ChaserEnv``) of the kinematic game in one batch.

    Args:
        num_envs: episodes stepped together.
        escapee: as ``ChaserEnv``: a name, ``"mlp:<path>"``, a policy, or a list (one drawn per episode).
        scenario: defaults to ``"learned"``; other keywords as ``ChaseEscapeEnv`` (kinematic chasers only).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int,
        escapee: Any | Sequence[Any] = "static",
        scenario: Any = "learned",
        escapee_timeout: float | None = ESCAPEE_TIMEOUT,
        **env_kwargs: Any,
    ) -> None:
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise ValueError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.game = BatchedGame(scenario=scenario, **env_kwargs)
        specs = list(escapee) if isinstance(escapee, (list, tuple)) else [escapee]
        if not specs:
            raise ValueError("ChaserVectorEnv: expected at least one escapee, got an empty list")
        self._specs = [resolve_escapee(s) for s in specs]
        names = [s.name for s in self._specs]
        if not self.game.scenario.escapee_acts and any(n != "static" for n in names):
            raise ValueError(f"ChaserVectorEnv: scenario {self.game.scenario.name!r} keeps the escapee still, so "
                             f"escapee {names} would be ignored; use scenario='learned'")  # fmt: skip
        limits = self.game.escapee_config
        # one actor per (row, escapee): stateful escapees must not share state across rows
        self._actors = [[Actor("escapee", copy.deepcopy(s), limits, escapee_timeout) for s in self._specs]
                        for _ in range(self.num_envs)]  # fmt: skip
        self._learned = {k: s.policy for k, s in enumerate(self._specs) if isinstance(s.policy, MLPEscapee)}
        g = self.game  # ChaserEnv's box (chase_escape.envs.bounds), and its clip to it
        self._low, self._high = observation_bounds(g.chaser_config, g.scenario, g.max_steps, g.dt, g.default_d_min,
                                                   g.escapee_config)["chaser"]  # fmt: skip
        self.single_observation_space = gym.spaces.Box(self._low, self._high, dtype=np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._row_rngs: list[np.random.Generator] = []

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        self._row_rngs = [np.random.default_rng(s) for s in seeds]  # each row's ChaserEnv np_random
        self._which = np.zeros(self.num_envs, dtype=np.int64)
        self.game.reset([0] * self.num_envs)
        self._d_min_option = (options or {}).get("d_min")
        self._start(np.arange(self.num_envs))
        return self._chaser_obs(), self._infos()

    def step(self, actions: Any):
        if not self._row_rngs:
            raise RuntimeError("step() called before reset()")
        active = np.ones(self.num_envs, dtype=bool)
        a_c = check_batch_actions(CHASER, actions, active, self.num_envs, 2)
        a_e = self._escapee_actions(self.game.observations()[ESCAPEE])
        rewards = self.game.step(a_c, a_e)[CHASER]
        ended = [r is not None for r in self.game.end_reason]
        terminated = np.array([r is not None and r != "time limit" for r in self.game.end_reason])
        truncated = np.array([r == "time limit" for r in self.game.end_reason])
        obs = self._chaser_obs()
        infos = self._infos()
        done = np.flatnonzero(ended)
        if len(done):
            infos["final_obs"] = obs.copy()
            infos["_final_obs"] = np.asarray(ended)
            self._start(done)
            obs = self._chaser_obs()
        return obs, rewards, terminated, truncated, infos

    # --- internals -------------------------------------------------------------------------------
    def _chaser_obs(self) -> np.ndarray:
        return np.minimum(np.maximum(self.game.observations()[CHASER], self._low), self._high)

    def _start(self, rows: np.ndarray) -> None:
        """New episodes in ``rows``, drawn as ``ChaserEnv.reset`` draws them: seed, then escapee."""
        seeds = []
        for i in rows:
            rng = self._row_rngs[i]
            seeds.append(int(rng.integers(2**31)))
            self._which[i] = int(rng.integers(len(self._specs)))
        d_mins = None if self._d_min_option is None else [float(self._d_min_option)] * len(rows)
        self.game.restart(rows, seeds, d_mins)
        for i, seed in zip(rows, seeds):
            self._actors[i][self._which[i]].reset(escapee_rng(seed))
        self._last_info = {int(i): self.game.info(int(i)) for i in range(self.num_envs)} if self._needs_info() else {}

    def _needs_info(self) -> bool:
        return any(k not in self._learned for k in range(len(self._specs)))

    def _escapee_actions(self, obs: np.ndarray) -> np.ndarray:
        out = np.zeros((self.num_envs, 2))
        for k, learned in self._learned.items():  # MLPEscapee: one batched forward, normalised actions
            rows = np.flatnonzero(self._which == k)
            if len(rows):
                out[rows] = learned.policy.act(obs[rows])
        for i in range(self.num_envs):
            if int(self._which[i]) not in self._learned:
                out[i] = self._actors[i][self._which[i]].act(obs[i], self._last_info.get(i, {}))
        return check_batch_actions(ESCAPEE, out, np.ones(self.num_envs, dtype=bool), self.num_envs, 2)

    def _infos(self) -> dict[str, Any]:
        g = self.game
        if self._needs_info():
            self._last_info = {i: g.info(i) for i in range(self.num_envs)}
        names = np.array([self._specs[k].name for k in self._which])
        return {"distance": g.distance.copy(), "catches": g.catches.copy(), "caught": g.caught.copy(),
                "escaped": g.escaped.copy(), "escapee": names}  # fmt: skip
