"""An agile kinematic chaser: a unicycle with bounded accelerations that tips over in hard turns.

The unicycle chaser (:mod:`.unicycle`) changes speed and heading rate instantly and cannot fall,
so nothing it learns trades speed against sharp turns, the trade-off the paper's agility tests
(Sec. V, Table II) are about. This model keeps the unicycle's pose equations and adds the three
limits a legged robot has (the numbers are the Laikago's measured envelope, docs/env.md):

- forward acceleration: ``|dv/dt| <= max_accel`` (speeding up and braking);
- turning acceleration: ``|domega/dt| <= max_turn_accel``;
- tip-over: the chaser falls when its lateral (centripetal) acceleration ``|v omega|`` exceeds
  ``tip_lateral_accel``; never at or below it. A fall ends the episode in ``"chase"`` mode, as for
  the Laikago; a fallen chaser stays down (``v = omega = 0``) until the next reset.

Action ``a`` in ``[-1, 1]^2`` commands ``v* = max_speed (a0 + 1) / 2`` and
``omega* = max_turn_rate a1``; every 0.002-s simulation step moves ``v`` and ``omega`` toward the
command by at most ``max_accel dt`` and ``max_turn_accel dt``, then checks the tip-over rule, then
advances the pose with the dot-bot's unicycle equations. Observation 5-D as the unicycle's:
its current ``v``, ``omega`` and the target in its frame (3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from chase_escape.core.geometry import SCALAR
from chase_escape.robots.dotbot import unicycle_step
from chase_escape.robots.unicycle import Unicycle
from chase_escape.robots.world import World


@dataclass(frozen=True)
class AgileConfig:
    """Attributes (defaults: the Laikago envelope measured in docs/env.md):
    max_speed: top forward speed (m/s).
    max_accel: bound on |dv/dt| (m/s^2).
    max_turn_rate: |omega| bound (rad/s).
    max_turn_accel: bound on |domega/dt| (rad/s^2).
    tip_lateral_accel: the chaser falls when |v omega| exceeds this (m/s^2).
    height: height (m) of its reference point, level with the dot-bot.
    """

    name = "agile"
    max_speed: float = 2.5
    max_accel: float = 3.5
    max_turn_rate: float = 2.3
    max_turn_accel: float = 12.0
    tip_lateral_accel: float = 4.5
    height: float = 0.25

    def __post_init__(self) -> None:
        for key in ("max_speed", "max_accel", "max_turn_rate", "max_turn_accel", "tip_lateral_accel"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"AgileConfig.{key}: expected a positive finite number, got {value!r}")

    def build(self, world: World, visuals: bool = True) -> Agile:
        return Agile(world, self)


def bounded_twist(v: Any, omega: Any, v_cmd: Any, omega_cmd: Any, cfg: AgileConfig, dt: float,
                  xp: Any = SCALAR) -> tuple[Any, Any]:  # fmt: skip
    """The twist after one step of ``dt`` toward the command ``(v_cmd, omega_cmd)`` under the
    acceleration bounds, on floats (``xp=SCALAR``) or arrays (``xp=numpy``)."""
    dv_max, dw_max = cfg.max_accel * dt, cfg.max_turn_accel * dt
    return (v + xp.minimum(xp.maximum(v_cmd - v, -dv_max), dv_max),
            omega + xp.minimum(xp.maximum(omega_cmd - omega, -dw_max), dw_max))  # fmt: skip


def tips_over(v: Any, omega: Any, cfg: AgileConfig) -> Any:
    """The tip-over rule: lateral acceleration ``|v omega|`` strictly above the limit (on floats
    or arrays)."""
    return abs(v * omega) > cfg.tip_lateral_accel


def agile_step(v: Any, omega: Any, v_cmd: Any, omega_cmd: Any, still: Any, cfg: AgileConfig, dt: float,
               xp: Any = SCALAR) -> tuple[Any, Any, Any, Any]:  # fmt: skip
    """One simulation step of the agile chaser's twist, the one state machine of the single env
    and the batched game: a chaser that is not ``still`` (down, or a finished batch row) moves its
    twist toward the command under the acceleration bounds; if the new twist breaks the tip-over
    rule it falls instead (``v = omega = 0``). Returns ``(v, omega, tips, moving)``: ``moving``
    says the pose advances with the new twist this step. On floats or arrays."""
    v_new, w_new = bounded_twist(v, omega, v_cmd, omega_cmd, cfg, dt, xp)
    up = xp.logical_not(still)
    tips = xp.logical_and(up, tips_over(v_new, w_new, cfg))
    moving = xp.logical_and(up, xp.logical_not(tips))
    v = xp.where(moving, v_new, xp.where(tips, 0.0, v))
    omega = xp.where(moving, w_new, xp.where(tips, 0.0, omega))
    return v, omega, tips, moving


class Agile(Unicycle):
    """The agile chaser (see the module docstring); state ``x, y, yaw, v, omega, fallen``."""

    state_dim = 6
    config: AgileConfig

    def reset(self) -> None:
        super().reset()
        self.has_fallen = False

    def sim_step(self, command: np.ndarray, dt: float) -> None:
        self.v, self.omega, tips, moving = agile_step(self.v, self.omega, float(command[0]), float(command[1]),
                                                      self.has_fallen, self.config, dt)  # fmt: skip
        self.has_fallen = self.has_fallen or tips
        if moving:
            self.pose = unicycle_step(self.pose, self.v, self.omega, dt)

    def fallen(self) -> bool:
        return self.has_fallen

    def state(self) -> np.ndarray:
        return np.array((*self.pose, self.v, self.omega, float(self.has_fallen)))
