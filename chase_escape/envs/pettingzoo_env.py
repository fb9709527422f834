"""ChaseEscapeEnv: the chase-and-escape game of Tang, Tan and Harada as a PettingZoo ``ParallelEnv``.

A chaser (the Unitree Laikago quadruped in PyBullet, a kinematic unicycle, or the agile kinematic
chaser: a unicycle with bounded accelerations that tips over in hard turns) tries to come within
``d_min`` of an escapee dot-bot.

==================  =========================================================================
agents              ``["chaser_0", "escapee_0"]``
chaser action       ``Box(-1, 1, (12,))`` Laikago: desired angles ``q_ref + 0.5 a`` (rad), PD
                    control; ``Box(-1, 1, (2,))`` unicycle: ``v = 3 (a0+1)/2`` m/s, ``w = 1.5 a1``;
                    agile: the same form commands a twist reached under acceleration bounds
chaser observation  Laikago 27-D: 12 joint angles (rad), 12 joint velocities x 0.1 (rad/s),
                    escapee position in the base frame (3, m). Unicycle / agile 5-D: ``v, w``, escapee (3)
escapee action      ``Box(-1, 1, (2,))``: twist ``(v, w) = (2 a0 m/s, 2 a1 rad/s)``; used only in
                    the ``learned`` scenario (elsewhere validated, then ignored)
escapee observation 3-D: chaser base (x, y) in the dot-bot's frame (m), chaser heading minus the
                    dot-bot's (rad)
state               chaser state (Laikago 37, unicycle 5, agile 6), escapee (x, y, yaw), step / max_steps
rewards             Eq. 1 for the chaser (symmetry term left to the rollout API), d_t - d_{t-1}
                    for the escapee; every term by name in ``infos``
==================  =========================================================================

Modes: ``"chase"`` ends the episode when the chaser falls; ``"escape"`` (escapee training) runs
to ``max_steps`` whatever happens. A catch (``d_t <= d_min``) re-places the escapee by the
scenario's rule and the episode goes on (the ``sine`` scenario ends instead); the jump in
distance of a re-placement is never rewarded. Out-of-range finite actions are clipped to
``[-1, 1]``; malformed ones raise ``ValueError`` / ``TypeError`` naming the agent, before any state
changes. See ``docs/env.md`` for the full reference.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from chase_escape.core.keywords import GameKeywords, check_d_min
from chase_escape.core.records import CHASER, ESCAPEE
from chase_escape.core.rewards import CHASER_TERMS, ESCAPEE_TERMS
from chase_escape.envs import render as _render
from chase_escape.envs.bounds import observation_bounds, state_bounds
from chase_escape.envs.game import ChaseEscapeGame, GameStep
from chase_escape.robots import chaser_config
from chase_escape.robots.laikago import LaikagoConfig


class ChaseEscapeEnv(ParallelEnv):
    """Chaser vs escapee over PyBullet.

    Args:
        chaser, scenario, and every other game keyword (``mode``, ``max_steps``, ``d_min``,
            ``catch_bonus``, ``pose_weight``, ``fall_penalty``, ``fall_time_penalty``,
            ``action_repeat``, ``escapee``, ``num_solver_iterations``, ``progress_discount``): see
            :class:`chase_escape.core.keywords.GameKeywords`, which checks them.
        render_mode: ``None``, ``"rgb_array"`` (TinyRenderer, headless) or ``"human"`` (GUI).
        render_size: ``(width, height)`` of rgb_array frames.
        max_cycles: PettingZoo's name for ``max_steps`` (its ``max_cycles_test``); give one of the two.
    """

    metadata: dict[str, Any] = {
        "name": "chase_escape_v0",
        # rgb_array first: PettingZoo's render_test makes a human env, then one env per mode while
        # the first is still alive, and PyBullet allows one GUI per process
        "render_modes": ["rgb_array", "human"],
        "render_fps": 50,  # per instance: 1 / (0.002 s x action_repeat)
        "is_parallelizable": True,
    }

    def __init__(
        self,
        chaser: Any = "laikago",
        scenario: Any = "cone",
        *,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (320, 240),
        max_cycles: int | None = None,
        **keywords: Any,
    ) -> None:
        # what a copy or an unpickled env is built from (__reduce__)
        self._keywords = {"chaser": chaser, "scenario": scenario, "render_mode": render_mode,
                          "render_size": render_size, "max_cycles": max_cycles, **keywords}  # fmt: skip
        if max_cycles is not None:  # PettingZoo's name for the episode length (its max_cycles_test)
            max_steps = keywords.get("max_steps")
            if max_steps is not None and max_steps != max_cycles:
                raise ValueError(f"max_cycles: the same as max_steps (env steps), give one; got {max_cycles!r} "
                                 f"and max_steps={max_steps!r}")  # fmt: skip
            keywords["max_steps"] = max_cycles
        self.game_keywords = game = GameKeywords.from_keywords(
            "ChaseEscapeEnv", {"chaser": chaser, "scenario": scenario, **keywords}
        )
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode: expected None, 'rgb_array' or 'human', got {render_mode!r}")
        self.render_size = _check_render_size(render_size)
        self.chaser_config = chaser_config(game.chaser)
        self.scenario = game.scenario
        self.default_d_min = game.d_min
        self.render_mode = render_mode
        # Headless, the robot's visual meshes are never drawn: skip them (most of an env's memory).
        self.game = ChaseEscapeGame(
            self.chaser_config, game, gui=render_mode == "human", visuals=render_mode is not None
        )
        g = self.game
        self.mode, self.max_steps, self.dt, self.action_repeat = g.mode, g.max_steps, g.dt, g.action_repeat
        # frames come once per env step: the instance's rate follows action_repeat (class default: 500 Hz / 10)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        self.catch_bonus, self.pose_weight, self.fall_penalty = game.catch_bonus, game.pose_weight, game.fall_penalty
        self.world, self.chaser, self.escapee = g.world, g.chaser, g.escapee

        self.possible_agents = [CHASER, ESCAPEE]
        self.agents: list[str] = []
        # finite boxes from the physics and the game's limits (chase_escape.envs.bounds); what the env
        # returns is clipped to them, which never changes a kinematic chaser's values
        limits = (self.chaser_config, self.scenario, self.max_steps, self.dt, self.default_d_min, self.escapee.config)
        bounds = observation_bounds(*limits)
        self._obs_bounds = {CHASER: bounds["chaser"], ESCAPEE: bounds["escapee"]}
        self._obs_spaces = {agent: spaces.Box(low, high, dtype=np.float32) for agent, (low, high) in
                            self._obs_bounds.items()}  # fmt: skip
        self._act_spaces = {
            CHASER: spaces.Box(-1.0, 1.0, (self.chaser.action_dim,), np.float32),
            ESCAPEE: spaces.Box(-1.0, 1.0, (2,), np.float32),
        }
        self._chaser_action_shape = (self.chaser.action_dim,)  # read every step: not through the Box
        self._state_bounds = state_bounds(*limits)
        self.state_space = spaces.Box(*self._state_bounds, dtype=np.float32)
        self._rng: np.random.Generator | None = None
        self._ended: str | None = "reset() has not been called yet"
        self._trails: tuple[list, list] = ([], [])

    # --- PettingZoo API ------------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"reset(options=...): expected a dict such as {{'d_min': 0.6}} or None, got {options!r}")
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        # Other keys are ignored, as Gymnasium envs do (PettingZoo's own tests pass one of their own).
        opts = options or {}
        d_min = self.default_d_min if "d_min" not in opts else check_d_min(opts["d_min"])
        first = self.game.reset(self._rng, d_min)
        self.agents = self.possible_agents[:]
        self._ended = None
        self._trails = ([], [])
        if self.render_mode is not None:
            self._record_trails(first)
        info = first.info()
        infos = {CHASER: info | dict.fromkeys(CHASER_TERMS, 0.0), ESCAPEE: info | dict.fromkeys(ESCAPEE_TERMS, 0.0)}
        return self._observations(first), infos

    def step(self, actions: dict[str, Any]):
        if self._ended is not None:
            raise RuntimeError(f"step() called but the episode is over ({self._ended}); call reset() first")
        a_chaser, a_escapee = self._check_actions(actions)
        out = self.game.step(a_chaser, a_escapee)
        if self.render_mode is not None:
            if out.replaced:
                self._trails[1].append(None)  # no trail line across the jump
            self._record_trails(out)
        info = out.info()
        obs = self._observations(out)
        rewards = {CHASER: out.chaser_reward, ESCAPEE: out.escapee_reward}
        terminated, truncated = out.terminated, out.truncated
        terms = {CHASER: terminated, ESCAPEE: terminated}
        truncs = {CHASER: truncated, ESCAPEE: truncated}
        infos = {CHASER: info | out.chaser_terms, ESCAPEE: info | out.escapee_terms}
        if out.end_reason is not None:
            self.agents = []
            self._ended = f"{out.end_reason} at step {out.step}"
        return obs, rewards, terms, truncs, infos

    def state(self) -> np.ndarray:
        if self._ended == "reset() has not been called yet":
            raise RuntimeError("state(): call reset() first; there is no episode yet")
        low, high = self._state_bounds
        return np.minimum(np.maximum(self.game.state(), low), high)

    def _observations(self, out: GameStep) -> dict[str, np.ndarray]:
        (c_low, c_high), (e_low, e_high) = self._obs_bounds[CHASER], self._obs_bounds[ESCAPEE]
        chaser = np.minimum(np.maximum(out.chaser_obs, c_low, out=out.chaser_obs), c_high, out=out.chaser_obs)
        escapee = np.minimum(np.maximum(out.escapee_obs, e_low, out=out.escapee_obs), e_high, out=out.escapee_obs)
        return {CHASER: chaser, ESCAPEE: escapee}

    # --- the game's state, read-only --------------------------------------------------------------
    @property
    def steps(self) -> int:
        """Env steps taken in this episode."""
        return self.game.steps

    @property
    def catches(self) -> int:
        return self.game.catches

    @property
    def d_min(self) -> float:
        """This episode's catch distance (m)."""
        return self.game.d_min

    @property
    def end_reason(self) -> str | None:
        """Why the episode is over (e.g. ``"time limit at step 2000"``), ``None`` while it runs."""
        return self._ended

    @property
    def trails(self) -> tuple[list, list]:
        """The chaser's and the escapee's ground tracks drawn into rgb_array frames (``None`` breaks
        the escapee's line where it was re-placed); empty without a render mode."""
        return self._trails

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            warnings.warn("render() called with render_mode=None; pass render_mode='rgb_array'", stacklevel=2)
            return None
        if not self._trails[0]:
            raise RuntimeError("render(): call reset() first; there is no episode to draw yet")
        self._show_markers()
        if self.render_mode == "human":
            return None
        return _render.frame(self.world.client, self._trails, self.render_size)

    def close(self) -> None:
        """Release the PyBullet client; calling it twice is harmless."""
        game = getattr(self, "game", None)
        if game is not None:
            game.close()
        self.agents = []
        self._ended = "the env is closed"

    def __reduce__(self):
        # A copy must not share this env's PyBullet client (stepping it would move this env's robot,
        # closing it would disconnect this env): copying and pickling build a new env from the same
        # keywords, which is what vector-env builders (SuperSuit's concat_vec_envs_v1) rely on.
        return (_env_from_keywords, (self._keywords,))

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: pybullet may already be gone
            pass

    # --- mirror maps for the symmetry term of Eq. 1 --------------------------------------------
    def mirror_observation(self, obs: np.ndarray) -> np.ndarray:
        """Psi_s for the chaser: the observation mirrored across the sagittal plane."""
        return self.chaser.mirror_observation(obs)

    def mirror_action(self, action: np.ndarray) -> np.ndarray:
        """Psi_a for the chaser: the (normalised) action mirrored across the sagittal plane."""
        return self.chaser.mirror_action(action)

    # --- internals -----------------------------------------------------------------------------
    def _check_actions(self, actions: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        if type(actions) is not dict or len(actions) != 2 or CHASER not in actions or ESCAPEE not in actions:
            if not isinstance(actions, dict):
                raise TypeError(f"step(): expected a dict {{agent: action}}, got {type(actions).__name__}")
            missing = [a for a in self.agents if a not in actions]
            unknown = [a for a in actions if a not in self.agents]
            if missing or unknown:
                raise KeyError(
                    f"step(): expected actions for exactly {self.agents}; missing {missing}, unknown {unknown}"
                )
        return (
            check_action(CHASER, actions[CHASER], self._chaser_action_shape),
            check_action(ESCAPEE, actions[ESCAPEE], (2,)),
        )

    def _record_trails(self, out: GameStep) -> None:
        c, e = out.chaser_pose, out.escapee_pose
        self._trails[0].append((c.x, c.y))
        self._trails[1].append((e.x, e.y))

    def _show_markers(self) -> None:
        self.chaser.show()
        _render.place_marker(self.world.client, self.game.escapee_marker, self.escapee.pose, self.escapee.config.height)


def _env_from_keywords(keywords: dict[str, Any]) -> ChaseEscapeEnv:
    """A new env (its own PyBullet client, not reset) from the keywords of another: what copying
    or unpickling an env gives."""
    return ChaseEscapeEnv(**keywords)


def check_action(agent: str, action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The action as a real array in [-1, 1] (clipped if it was finite but out of range).

    The common case, a float array of the right shape inside the box, costs one numpy call (a few
    Python comparisons on its floats are cheaper than numpy's reductions on 2 or 12 values); it is
    returned as is (the env never writes into it). Anything else gets a clear error.
    """
    arr = action if type(action) is np.ndarray else np.asarray(action)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{agent}: expected a real-valued action array of shape {shape}, got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(f"{agent}: expected an action of shape {shape}, got shape {arr.shape}")
    values = arr.tolist()
    # min / max may skip a NaN (their comparisons are False); the sum does not, nor an inf
    if min(values) >= -1.0 and max(values) <= 1.0 and math.isfinite(sum(values)):
        return arr
    if not np.isfinite(arr).all():
        raise ValueError(f"{agent}: expected finite action values, got {arr.tolist()}")
    return np.minimum(np.maximum(arr, -1.0), 1.0)


def _check_render_size(size: Any) -> tuple[int, int]:
    try:
        w, h = size
        ok = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 1 <= v <= 4096 for v in (w, h))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"render_size: expected (width, height), two integers from 1 to 4096 pixels, got {size!r}")
    return int(w), int(h)


__all__ = ["CHASER", "ESCAPEE", "ChaseEscapeEnv", "LaikagoConfig"]
