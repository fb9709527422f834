"""The kinematic game batched: N unicycle- or agile-chaser episodes stepped as arrays (VMAS style).

:class:`BatchedGame` holds N episodes of the game of :mod:`chase_escape.envs.game` for the kinematic
chasers (the unicycle, and the agile chaser with its acceleration bounds and tip-over rule),
every scenario included (``learned`` with the escapee acting, ``sine`` with its
scripted target), and steps them together: chaser and dot-bot kinematics, observations, catches,
escapes, falls, time limits and the reward terms of Eq. 1 are numpy expressions over the batch.
Placements stay per episode: episode ``i`` keeps its own ``numpy.random.Generator`` seeded with
``seeds[i]`` and its own scenario plan, and draws only at reset and at its catches, so episode
``i`` of a batch is the episode the single env plays with seed ``seeds[i]``.

Every rule and formula is the single env's own function, called on arrays: the kinematics
(``robots.agile.agile_step``, ``robots.unicycle.commanded_twist``, ``robots.dotbot.dotbot_twist``),
distance and heading error (``core.geometry``), the catch test and both rewards
(``core.rules.score_step``), the end rules (``core.rules.end_of_step``), the observation layout
(``robots.unicycle.kinematic_observation``) and the info keys (``core.records.step_info``); what is
the batch's own is the masking of finished rows and the per-row placement draws. The arithmetic
is thus the single env's, operation for operation, but evaluated by numpy's vector kernels,
which may round the last bit differently from the scalar ``math`` functions the single env uses
(on the 2-core machine with AVX-512, of 10^5 draws: ``arctan2`` in 7.4 %, ``exp`` in 4.7 %,
``hypot`` in 0.5 %, ``arctan`` in 0.14 %; ``sin``, ``cos`` and ``sqrt`` agree), and batched matrix
products sum in another order than one matrix-vector product. So returns agree to about 1e-12,
not bit for bit; catches, outcomes and lengths agree exactly (tested on every scenario in
``tests/test_batched.py``).

:func:`chase_escape.runtime.batched_rollout.rollout_batch` runs whole episodes with batched policies; the
executors use it for every task on a kinematic chaser. :class:`BatchedParallelEnv` is the
PettingZoo-style API over the batch (dicts of arrays, one row per episode); see ``docs/batched.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from chase_escape.core import rules
from chase_escape.core.geometry import Pose2D, heading_error, planar_offset, target_distance, unicycle_advance
from chase_escape.core.keywords import GAME_KEYWORDS, GameKeywords
from chase_escape.core.records import CHASER, ESCAPEE, step_info
from chase_escape.core.scenarios import Sine, SinePlan, sine_advance, sine_pose
from chase_escape.envs.bounds import observation_bounds
from chase_escape.robots import KINEMATIC_CHASERS, AgileConfig, KinematicConfig, chaser_config, dotbot_config
from chase_escape.robots.agile import agile_step
from chase_escape.robots.dotbot import dotbot_twist
from chase_escape.robots.unicycle import commanded_twist, kinematic_observation
from chase_escape.robots.world import SIM_TIMESTEP


def is_batchable(env_kwargs: dict[str, Any]) -> bool:
    """Whether episodes of an env with these keywords can run in a :class:`BatchedGame`."""
    try:
        cfg = chaser_config(env_kwargs.get("chaser", "laikago"))
    except (TypeError, ValueError):
        return False
    return isinstance(cfg, KINEMATIC_CHASERS) and set(env_kwargs) <= set(GAME_KEYWORDS)


class BatchedGame:
    """N episodes of the kinematic game; keywords as :class:`chase_escape.envs.pettingzoo_env.ChaseEscapeEnv`.

    ``reset(seeds, d_mins=None)`` starts N episodes; ``step(chaser_actions, escapee_actions)``
    takes ``(N, 2)`` arrays in ``[-1, 1]`` and advances every episode still running
    (``self.active``); finished episodes keep their final state.
    """

    def __init__(self, chaser: Any = "unicycle", scenario: Any = "cone", **keywords: Any) -> None:
        # the single env's checks, so both refuse the same values with the same message
        self.keywords = game = GameKeywords.from_keywords("BatchedGame", {"chaser": chaser, "scenario": scenario,
                                                                          **keywords})  # fmt: skip
        self.chaser_config = chaser_config(game.chaser)
        if not isinstance(self.chaser_config, KINEMATIC_CHASERS):
            raise ValueError(
                f"BatchedGame: expected a kinematic chaser ('unicycle', 'agile'), got {self.chaser_config.name!r}"
            )
        self.agile = isinstance(self.chaser_config, AgileConfig)
        self.scenario = game.scenario
        self.max_steps = game.episode_steps
        self.default_d_min = game.d_min
        self.mode = game.mode  # the rewards read the rest of the keywords (rules.score_step)
        self.action_repeat = game.action_repeat
        self.dt = SIM_TIMESTEP * self.action_repeat
        self.escapee_config = dotbot_config(game.escapee)
        self.n = 0

    # --- episodes ------------------------------------------------------------------------------
    def reset(self, seeds: Sequence[int | None], d_mins: ArrayLike | None = None) -> dict[str, np.ndarray]:
        """Start ``len(seeds)`` episodes; returns the first observations ``{agent: (N, dim)}``."""
        n = self.n = len(seeds)
        if n == 0:
            raise ValueError("BatchedGame.reset: expected at least one seed, got none")
        self.seeds: list[int | None] = [None] * n
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.plans: list[Any] = [None] * n
        self.d_min: np.ndarray = np.full(n, self.default_d_min)
        # the state, one float64 row per episode: chaser pose and twist, escapee pose, distances,
        # and the sine scenario's curve (amplitude, frequency, position along it)
        self.cx: np.ndarray = np.zeros(n)
        self.cy: np.ndarray = np.zeros(n)
        self.cyaw: np.ndarray = np.zeros(n)
        self.v: np.ndarray = np.zeros(n)
        self.omega: np.ndarray = np.zeros(n)
        self.ex: np.ndarray = np.zeros(n)
        self.ey: np.ndarray = np.zeros(n)
        self.eyaw: np.ndarray = np.zeros(n)
        self.d_prev: np.ndarray = np.zeros(n)
        self.distance: np.ndarray = np.zeros(n)
        self.heading_error: np.ndarray = np.zeros(n)
        self.amp: np.ndarray = np.zeros(n)
        self.freq: np.ndarray = np.zeros(n)
        self.u: np.ndarray = np.zeros(n)
        self.steps: np.ndarray = np.zeros(n, dtype=np.int64)
        self.catches: np.ndarray = np.zeros(n, dtype=np.int64)
        self.active: np.ndarray = np.ones(n, dtype=bool)
        self.caught: np.ndarray = np.zeros(n, dtype=bool)
        self.escaped: np.ndarray = np.zeros(n, dtype=bool)
        self.fallen: np.ndarray = np.zeros(n, dtype=bool)  # the agile chaser is down (sticky until reset)
        self.fall_step: np.ndarray = np.full(n, -1)  # the step of the first fall, -1 for none
        self.end_reason: list[str | None] = [None] * n
        self.restart(np.arange(n), seeds, d_mins)
        return self.observations()

    def restart(self, rows: ArrayLike, seeds: Sequence[int | None], d_mins: ArrayLike | None = None) -> None:
        """Start new episodes in ``rows`` (seeded ``seeds``), the other rows untouched (autoreset)."""
        rows = np.asarray(rows, dtype=np.int64)
        start = _ORIGIN
        for k, i in enumerate(rows):
            seed_k = seeds[k]
            seed = None if seed_k is None else int(seed_k)
            rng = np.random.default_rng(seed)
            self.seeds[i], self.rngs[i] = seed, rng
            self.plans[i] = plan = self.scenario.begin(rng, start)
            self.ex[i], self.ey[i], self.eyaw[i] = plan.place(start)
            if isinstance(self.scenario, Sine):  # the scripted target's curve, as arrays
                sine = cast(SinePlan, plan)
                self.amp[i], self.freq[i], self.u[i] = sine.amplitude, sine.frequency, sine.u
        self.d_min[rows] = self.default_d_min if d_mins is None else np.asarray(d_mins, dtype=np.float64)
        for name in ("cx", "cy", "cyaw", "v", "omega"):
            getattr(self, name)[rows] = 0.0
        self.steps[rows] = 0
        self.catches[rows] = 0
        self.active[rows] = True
        self.caught[rows] = False
        self.escaped[rows] = False
        self.fallen[rows] = False
        self.fall_step[rows] = -1
        for i in rows:
            self.end_reason[i] = None
        self.d_prev[rows] = target_distance(self.cx[rows], self.cy[rows], self.ex[rows], self.ey[rows], np)
        self.distance[rows] = self.d_prev[rows]
        self.heading_error[rows] = self._heading_error()[rows]

    def step(self, chaser_actions: np.ndarray, escapee_actions: np.ndarray) -> dict[str, np.ndarray]:
        """Advance every active episode one env step; returns the rewards ``{agent: (N,)}`` (0 for
        finished episodes) and updates the state, ``distance``, ``caught``, ``escaped``,
        ``end_reason`` and ``active``."""
        a = np.asarray(chaser_actions, dtype=np.float64)
        act = self.active.copy()  # the episodes this step advances (self.active changes below)
        everyone = bool(act.all())  # the common case: no np.where needed to freeze finished rows
        c = cast(KinematicConfig, self.chaser_config)  # __init__ refuses the other chasers
        agile = cast(AgileConfig, self.chaser_config)
        v_cmd, omega_cmd = commanded_twist(c, a)
        if not everyone:
            v_cmd, omega_cmd = np.where(act, v_cmd, self.v), np.where(act, omega_cmd, self.omega)
        v, omega, fallen = (self.v, self.omega, self.fallen) if self.agile else (v_cmd, omega_cmd, self.fallen)
        acts = self.scenario.escapee_acts
        if acts:
            ea = np.asarray(escapee_actions, dtype=np.float64)
            ev, ew = dotbot_twist(self.escapee_config, ea[:, 0], ea[:, 1])
        dt = SIM_TIMESTEP
        cx, cy, cyaw, ex, ey, eyaw = self.cx, self.cy, self.cyaw, self.ex, self.ey, self.eyaw
        for _ in range(self.action_repeat):
            if self.agile:  # robots.agile.Agile.sim_step on arrays; finished rows stand still
                v, omega, tips, moving = agile_step(v, omega, v_cmd, omega_cmd, fallen | ~act, agile, dt, np)
                fallen = fallen | tips
                nx, ny, nyaw = unicycle_advance(cx, cy, cyaw, v, omega, dt, np)
                cx, cy, cyaw = np.where(moving, nx, cx), np.where(moving, ny, cy), np.where(moving, nyaw, cyaw)
            else:
                cx, cy, cyaw = unicycle_advance(cx, cy, cyaw, v, omega, dt, np)
            if acts:
                ex, ey, eyaw = unicycle_advance(ex, ey, eyaw, ev, ew, dt, np)
            elif isinstance(self.scenario, Sine):
                ex, ey, eyaw = self._sine_move(dt, act)

        def keep(new: np.ndarray, old: np.ndarray) -> np.ndarray:  # finished episodes keep their state
            return new if everyone else np.where(act, new, old)

        self.cx, self.cy, self.cyaw = keep(cx, self.cx), keep(cy, self.cy), keep(cyaw, self.cyaw)
        self.ex, self.ey, self.eyaw = keep(ex, self.ex), keep(ey, self.ey), keep(eyaw, self.eyaw)
        self.v, self.omega = v, omega
        self.steps = self.steps + act
        fell = fallen & act
        first_fall = fell & ~self.fallen
        self.fallen = fallen
        if self.agile:
            self.fall_step = np.where(first_fall, self.steps, self.fall_step)

        d = target_distance(self.cx, self.cy, self.ex, self.ey, np)
        heading_error = self._heading_error()
        # a kinematic chaser has no reference pose: the pose term's deviation is 0
        caught, r_chaser, _, r_escapee, _ = rules.score_step(self.keywords, self.d_prev, d, heading_error, self.d_min,
                                                             0.0, first_fall, self.steps, self.dt, np)  # fmt: skip
        if not everyone:  # finished rows: no catch, and their rewards are 0 (below)
            caught &= act
        d_next = d.copy()
        # the end rules on the rows this step advanced (finished rows keep their state)
        rows = np.arange(self.n) if everyone else np.flatnonzero(act)
        reasons, escapes = rules.end_of_step(fell[rows], caught[rows], d[rows], self.steps[rows], mode=self.mode,
                                             end_on_catch=self.scenario.end_on_catch,
                                             escape_distance=self.scenario.escape_distance,
                                             max_steps=self.max_steps)  # fmt: skip
        ended = {int(i): reason for i, reason in zip(rows, reasons) if reason is not None}
        escaped = np.zeros(self.n, dtype=bool)
        escaped[rows] = escapes
        caught_rows = np.flatnonzero(caught)
        if len(caught_rows):  # rare: per-episode placement draws
            for i in caught_rows:
                self.catches[i] += 1
                if not self.scenario.end_on_catch:
                    x, y, yaw = self.plans[i].place(Pose2D(float(self.cx[i]), float(self.cy[i]), float(self.cyaw[i])))
                    self.ex[i], self.ey[i], self.eyaw[i] = x, y, yaw
                    d_next[i] = target_distance(self.cx[i], self.cy[i], x, y)  # math's, as the single env's
        self.d_prev = keep(d_next, self.d_prev)
        self.distance, self.heading_error = keep(d, self.distance), keep(heading_error, self.heading_error)
        self.caught, self.escaped = keep(caught, self.caught), keep(escaped, self.escaped)
        for row, reason in ended.items():
            self.end_reason[row] = reason
            self.active[row] = False
        if everyone:
            return {CHASER: r_chaser, ESCAPEE: r_escapee}
        return {CHASER: np.where(act, r_chaser, 0.0), ESCAPEE: np.where(act, r_escapee, 0.0)}

    # --- views -------------------------------------------------------------------------------------
    def observations(self) -> dict[str, np.ndarray]:
        """``{CHASER: (N, 5), ESCAPEE: (N, 3)}`` float32, as the single env's observations."""
        chaser_height = cast(KinematicConfig, self.chaser_config).height
        dx, dy, dz = self.ex - self.cx, self.ey - self.cy, self.escapee_config.height - chaser_height
        chaser = np.empty((self.n, 5), dtype=np.float32)
        for k, column in enumerate(kinematic_observation(self.v, self.omega, self.cyaw, dx, dy, dz)):
            chaser[:, k] = column
        escapee = np.empty((self.n, 3), dtype=np.float32)
        escapee[:, 0], escapee[:, 1], escapee[:, 2] = planar_offset(self.ex, self.ey, self.eyaw, self.cx, self.cy,
                                                                    self.cyaw, np)  # fmt: skip
        return {CHASER: chaser, ESCAPEE: escapee}

    def ended(self) -> tuple[np.ndarray, np.ndarray]:
        """``(terminated, truncated)`` per episode, from ``end_reason``: a time limit truncates, any
        other reason terminates; an ended episode keeps its flag until its row restarts."""
        truncated = np.array([r == rules.TIME_LIMIT for r in self.end_reason])
        terminated = np.array([r is not None and r != rules.TIME_LIMIT for r in self.end_reason])
        return terminated, truncated

    def state(self) -> np.ndarray:
        """``(N, state_dim)`` float32, row ``i`` the single env's ``state()`` of episode ``i``: chaser
        ``x, y, yaw, v, omega`` (and ``fallen`` for the agile chaser), escapee ``x, y, yaw`` and
        ``step / max_steps``."""
        cols = [self.cx, self.cy, self.cyaw, self.v, self.omega]
        if self.agile:
            cols.append(self.fallen.astype(np.float64))
        cols += [self.ex, self.ey, self.eyaw, self.steps / self.max_steps]
        return np.stack(cols, axis=1).astype(np.float32)

    def info(self, i: int) -> dict[str, Any]:
        """Episode ``i``'s info dict, as the single env's (for escapees that read it)."""
        return step_info(float(self.distance[i]), float(self.heading_error[i]), float(self.v[i]), bool(self.caught[i]),
                         int(self.catches[i]), bool(self.fallen[i]), bool(self.escaped[i]), float(self.d_min[i]),
                         int(self.steps[i]), Pose2D(float(self.cx[i]), float(self.cy[i]), float(self.cyaw[i])),
                         Pose2D(float(self.ex[i]), float(self.ey[i]), float(self.eyaw[i])), False)  # fmt: skip

    def infos(self) -> dict[str, np.ndarray]:
        """Every episode's info as arrays, one row per episode (``step_info``'s keys; poses
        ``(N, 3)``), plus ``active``."""
        chaser_pose = np.stack((self.cx, self.cy, self.cyaw), axis=1)
        escapee_pose = np.stack((self.ex, self.ey, self.eyaw), axis=1)
        return step_info(self.distance.copy(), self.heading_error.copy(), self.v.copy(), self.caught.copy(),
                         self.catches.copy(), self.fallen.copy(), self.escaped.copy(), self.d_min.copy(),
                         self.steps.copy(), chaser_pose, escapee_pose, np.zeros(self.n, dtype=bool),
                         ) | {"active": self.active.copy()}  # fmt: skip

    def _heading_error(self) -> np.ndarray:
        return heading_error(self.cx, self.cy, self.cyaw, self.ex, self.ey, np)

    def _sine_move(self, dt: float, act: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``scenarios.SinePlan.move`` on arrays (every episode starts at the origin facing +x)."""
        cfg = cast(Sine, self.scenario)
        self.u = np.where(act, sine_advance(self.u, self.amp, self.freq, cfg, dt, np), self.u)
        return sine_pose(self.u, self.amp, self.freq, cfg, _ORIGIN, np)


_ORIGIN = Pose2D(0.0, 0.0, 0.0)  # where every batched episode starts (BatchedGame.restart)


def check_batch_actions(agent: str, actions: np.ndarray, active: np.ndarray, n: int, dim: int) -> np.ndarray:
    """The env's action rule on a batch: real, shape ``(n, dim)``, finite; clipped to [-1, 1]."""
    arr = np.asarray(actions)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{agent}: expected real-valued actions of shape ({n}, {dim}), got dtype {arr.dtype}")
    if arr.shape != (n, dim):
        raise ValueError(f"{agent}: expected actions of shape ({n}, {dim}) (one row per episode), got {arr.shape}")
    bad = active & ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{agent}: expected finite action values, got {arr[i].tolist()} in episode {i}")
    return np.minimum(np.maximum(arr.astype(np.float64), -1.0), 1.0)


class BatchedParallelEnv:
    """N kinematic chase-escape episodes behind a PettingZoo-style parallel API of arrays (VMAS style).

    ``reset(seed)`` (an int: episodes ``seed, seed + 1, ...``; or one seed per episode) returns
    ``(observations, infos)`` with ``observations[agent]`` of shape ``(num_envs, obs_dim)``;
    ``step(actions)`` takes ``{agent: (num_envs, 2)}`` and returns ``(observations, rewards,
    terminations, truncations, infos)``, each a dict over both agents of arrays with one row per
    episode. Row ``i`` is the single env's episode with seed ``seed_i``. An episode that has ended
    stays ended (its rewards are 0, its flags stay set, ``infos[agent]["active"]`` is False) until
    the next ``reset``; ``step`` after every episode has ended is an error. Keywords as
    :class:`chase_escape.envs.pettingzoo_env.ChaseEscapeEnv`, kinematic chasers only.
    """

    metadata = {"name": "chase_escape_batched_v0"}

    def __init__(self, num_envs: int, **env_kwargs: Any) -> None:
        from gymnasium import spaces

        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise ValueError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.game = BatchedGame(**env_kwargs)
        self.possible_agents = [CHASER, ESCAPEE]
        self.agents: list[str] = []
        g = self.game  # the single env's boxes (chase_escape.envs.bounds), and its clip to them
        bounds = observation_bounds(g.chaser_config, g.scenario, g.max_steps, g.dt, g.default_d_min, g.escapee_config)
        self._obs_bounds = {CHASER: bounds["chaser"], ESCAPEE: bounds["escapee"]}
        self._obs_spaces = {a: spaces.Box(low, high, dtype=np.float32) for a, (low, high) in self._obs_bounds.items()}
        self._act_spaces = {a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in self.possible_agents}
        self._terminated = self._truncated = np.zeros(self.num_envs, dtype=bool)

    def observation_space(self, agent: str):
        """One episode's observation space (a row of the batch)."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str):
        return self._act_spaces[agent]

    def reset(self, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        if seed is None or isinstance(seed, (int, np.integer)):
            base = 0 if seed is None else int(seed)
            seeds = [base + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...): expected {self.num_envs} seeds (one per episode), got {len(seeds)}")
        d_min = (options or {}).get("d_min")
        d_mins = None if d_min is None else np.broadcast_to(np.asarray(d_min, dtype=np.float64), (self.num_envs,))
        obs = self._clipped(self.game.reset(seeds, d_mins))
        self.agents = self.possible_agents[:]
        self._terminated = np.zeros(self.num_envs, dtype=bool)
        self._truncated = np.zeros(self.num_envs, dtype=bool)
        return obs, self._infos()

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called but every episode of the batch is over; call reset() first")
        if not isinstance(actions, dict):
            raise TypeError(f"step(): expected a dict {{agent: actions}}, got {type(actions).__name__}")
        missing = [a for a in self.possible_agents if a not in actions]
        unknown = [a for a in actions if a not in self.possible_agents]
        if missing or unknown:
            raise KeyError(f"step(): expected actions for exactly {self.possible_agents}; missing {missing}, "
                           f"unknown {unknown}")  # fmt: skip
        active = self.game.active
        a_c = check_batch_actions(CHASER, actions[CHASER], active, self.num_envs, 2)
        a_e = check_batch_actions(ESCAPEE, actions[ESCAPEE], active, self.num_envs, 2)
        rewards = self.game.step(a_c, a_e)
        self._terminated, self._truncated = self.game.ended()
        if not self.game.active.any():
            self.agents = []
        both = lambda x: {CHASER: x.copy(), ESCAPEE: x.copy()}  # noqa: E731
        obs = self._clipped(self.game.observations())
        return obs, rewards, both(self._terminated), both(self._truncated), self._infos()

    def _clipped(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: np.minimum(np.maximum(o, self._obs_bounds[a][0]), self._obs_bounds[a][1]) for a, o in obs.items()}

    def _infos(self) -> dict[str, dict[str, np.ndarray]]:
        common = self.game.infos()
        return {CHASER: dict(common), ESCAPEE: dict(common)}

    def close(self) -> None:
        self.agents = []
