"""The chase-and-escape game itself, on plain arrays: no PettingZoo, no Gymnasium.

:class:`ChaseEscapeGame` owns the PyBullet world, the chaser robot, the escapee dot-bot and the
scenario's placement plan, and applies the paper's rules (Sec. III): a catch when
``d_t <= d_min`` (re-placing the escapee by the scenario's rule, or ending the episode in the
``sine`` test), a fall (ending the episode in ``"chase"`` mode), an escape beyond the scenario's
``escape_distance``, the time limit, and a physics blow-up. Each step returns a :class:`GameStep`
with the distance, the outcome flags, the end reason and the reward terms of Eq. 1 and of "Learn
to Escape" by name. :class:`chase_escape.envs.pettingzoo_env.ChaseEscapeEnv` is the thin PettingZoo adapter over it
(dicts, spaces, input validation), as PettingZoo's ``multiwalker.py`` is over
``multiwalker_base.py``.

Actions reach the game already checked and inside ``[-1, 1]``; the game does not validate them.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from chase_escape.core import rules
from chase_escape.core.geometry import Pose2D, heading_error, target_distance
from chase_escape.core.keywords import GameKeywords
from chase_escape.core.records import step_info
from chase_escape.core.scenarios import Plan
from chase_escape.robots import DotBot, dotbot_config
from chase_escape.robots.world import SIM_TIMESTEP, SPHERE, World

#: Why an episode ended (``GameStep.end_reason``); ``None`` while it goes on.
END_REASONS = ("chaser fell", "escapee caught", "escapee escaped", "time limit", "physics error")


class GameStep(NamedTuple):
    """What the game reports after ``reset`` or one ``step``.

    ``distance`` and ``heading_error`` are measured before any re-placement (the catch is scored
    there); ``replaced`` says the escapee then jumped to a new spot, so ``escapee_pose`` and the
    observations are already the new ones.
    """

    chaser_obs: np.ndarray
    escapee_obs: np.ndarray
    distance: float
    heading_error: float
    chaser_speed: float
    chaser_pose: Pose2D
    escapee_pose: Pose2D
    step: int
    catches: int
    d_min: float
    caught: bool = False
    fell: bool = False
    escaped: bool = False
    replaced: bool = False
    physics_error: bool = False
    end_reason: str | None = None
    chaser_reward: float = 0.0
    escapee_reward: float = 0.0
    chaser_terms: dict[str, float] = {}  # noqa: RUF012 - never mutated (a NamedTuple field's default)
    escapee_terms: dict[str, float] = {}  # noqa: RUF012

    @property
    def truncated(self) -> bool:
        return self.end_reason == "time limit"

    @property
    def terminated(self) -> bool:
        return self.end_reason is not None and not self.truncated

    def info(self) -> dict[str, Any]:
        """The per-step facts every agent's ``info`` carries (reward terms excluded)."""
        return step_info(self.distance, self.heading_error, self.chaser_speed, self.caught, self.catches, self.fell,
                         self.escaped, self.d_min, self.step, self.chaser_pose, self.escapee_pose,
                         self.physics_error)  # fmt: skip


class ChaseEscapeGame:
    """The game's state and rules (see the module docstring).

    Args:
        chaser: a chaser robot config (``LaikagoConfig`` / ``UnicycleConfig`` / ``AgileConfig``),
            built in a new world.
        keywords: the game's checked keywords (:class:`chase_escape.core.keywords.GameKeywords`;
            its ``chaser`` is not read: ``chaser`` is the resolved one).
        gui: open PyBullet's GUI instead of a headless client.
        visuals: load the robot's visual meshes (needed only to render).
    """

    _plan: Plan | None  # the scenario's placement plan, None until the first reset

    def __init__(self, chaser: Any, keywords: GameKeywords, gui: bool = False, visuals: bool = True) -> None:
        self.keywords = keywords
        self.scenario, self.mode, self.max_steps = keywords.scenario, keywords.mode, keywords.episode_steps
        self.d_min = keywords.d_min
        self.action_repeat = keywords.action_repeat
        self.dt = SIM_TIMESTEP * self.action_repeat
        escapee = dotbot_config(keywords.escapee)
        self.world = World(gui=gui, num_solver_iterations=keywords.num_solver_iterations)
        self.chaser = chaser.build(self.world, visuals=visuals)
        self.escapee = DotBot(escapee)
        self.escapee_marker = self.world.add_marker(SPHERE, (0.9, 0.1, 0.1, 1), radius=0.12)  # shows the dot-bot
        self.world.snapshot()  # every body is loaded: each reset restores this state
        self.steps = 0
        self.catches = 0
        self._rng: np.random.Generator | None = None
        self._plan = None
        self._d_prev = math.nan
        self._has_fallen = False

    # --- the rules ------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, d_min: float | None = None) -> GameStep:
        """Start an episode: robot at its start pose, escapee placed by the scenario with ``rng``."""
        self._rng = rng
        if d_min is not None:
            self.d_min = float(d_min)
        self.world.restore(park_body=self.chaser.park())
        self.chaser.reset()
        start = self.chaser.pose2d()
        self._plan = plan = self.scenario.begin(rng, start)
        self.escapee.pose = plan.place(start)
        self.steps = 0
        self.catches = 0
        self._has_fallen = False
        self._d_prev = self.distance(start)
        chaser_obs, escapee_obs = self.observations(start)
        return GameStep(chaser_obs, escapee_obs, self._d_prev, self.heading_error(start), self.chaser.speed(),
                        start, self.escapee.pose, 0, 0, self.d_min)  # fmt: skip

    def step(self, chaser_action: np.ndarray, escapee_action: np.ndarray) -> GameStep:
        """One game step: ``action_repeat`` simulation steps, then catch / fall / escape / time rules."""
        q_des = self.chaser.desired_angles(chaser_action)
        acts = self.scenario.escapee_acts
        v, omega = self.escapee.twist(escapee_action) if acts else (0.0, 0.0)
        dt = SIM_TIMESTEP
        for _ in range(self.action_repeat):
            self.chaser.sim_step(q_des, dt)
            if acts:
                self.escapee.step(v, omega, dt)
            else:
                assert self._plan is not None  # set by reset
                self.escapee.pose = self._plan.move(self.escapee.pose, dt)
        self.steps += 1

        pose = self.chaser.pose2d()
        d = self.distance(pose)
        heading_error = self.heading_error(pose)
        fell = self.chaser.fallen()
        caught, r_chaser, chaser_terms, r_escapee, escapee_terms = rules.score_step(
            self.keywords, self._d_prev, d, heading_error, self.d_min, self.chaser.pose_deviation(q_des),
            fell and not self._has_fallen, self.steps, self.dt,
        )  # fmt: skip
        self._has_fallen = self._has_fallen or fell
        reason, escaped = rules.end_reason(fell, caught, d, self.steps, mode=self.mode,
                                           end_on_catch=self.scenario.end_on_catch,
                                           escape_distance=self.scenario.escape_distance,
                                           max_steps=self.max_steps)  # fmt: skip
        replaced = False
        d_next = d
        if caught:
            self.catches += 1
            if not self.scenario.end_on_catch:  # re-place; the next step's progress starts from the new distance
                assert self._plan is not None  # set by reset
                self.escapee.pose = self._plan.place(pose)
                d_next = self.distance(pose)
                replaced = True
        self._d_prev = d_next

        chaser_obs, escapee_obs = self.observations(pose)
        physics_error = not math.isfinite(np.add.reduce(chaser_obs))  # NaN / inf anywhere (or a float32 overflow)
        if physics_error:  # a blown-up simulation ends the episode with a clean observation
            chaser_obs = np.nan_to_num(chaser_obs, nan=0.0, posinf=0.0, neginf=0.0)
            reason = "physics error"
            r_chaser = r_escapee = 0.0
        return GameStep(
            chaser_obs, escapee_obs, d, heading_error, self.chaser.speed(), pose, self.escapee.pose,
            self.steps, self.catches, self.d_min, caught, fell, escaped, replaced, physics_error, reason,
            float(r_chaser), float(r_escapee), chaser_terms, escapee_terms,
        )  # fmt: skip

    # --- public views of the state --------------------------------------------------------------
    def place_escapee(self, pose: Pose2D) -> None:
        """Put the escapee at ``pose`` (world frame) and measure the next step's progress from there:
        a hand-built state for tests and scripted set-ups."""
        self.escapee.pose = pose
        self._d_prev = self.distance(self.chaser.pose2d())

    @property
    def previous_distance(self) -> float:
        """``d_{t-1}``: the distance the next step's progress term starts from."""
        return self._d_prev

    def distance(self, chaser: Pose2D | None = None) -> float:
        """Horizontal distance from the chaser's base (or ``chaser``) to the escapee (m)."""
        chaser = self.chaser.pose2d() if chaser is None else chaser
        e = self.escapee.pose
        return target_distance(chaser.x, chaser.y, e.x, e.y)

    def heading_error(self, chaser: Pose2D | None = None) -> float:
        """theta: the angle from the chaser's heading to the direction of the escapee, in [-pi, pi)."""
        chaser = self.chaser.pose2d() if chaser is None else chaser
        e = self.escapee.pose
        return heading_error(chaser.x, chaser.y, chaser.yaw, e.x, e.y)

    def observations(self, chaser: Pose2D | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(chaser observation, escapee observation)`` of the current state."""
        chaser = self.chaser.pose2d() if chaser is None else chaser
        e = self.escapee.pose
        return (
            self.chaser.observation((e.x, e.y, self.escapee.config.height)),
            np.array(self.escapee.observation(chaser), dtype=np.float32),
        )

    def state(self) -> np.ndarray:
        """Chaser state, escapee ``(x, y, yaw)`` and ``step / max_steps``, as float32."""
        e = self.escapee.pose
        extra = (e.x, e.y, e.yaw, self.steps / self.max_steps)
        return np.concatenate((self.chaser.state(), extra)).astype(np.float32)

    def close(self) -> None:
        self.world.close()
