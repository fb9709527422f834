"""The escapee dot-bot (paper, "Robots"): a kinematic unicycle floating at a fixed height.

Twist commands ``(v, omega)`` with ``|v| <= max_speed`` and ``|omega| <= max_turn_rate`` evolve the
state exactly as the paper's equations (explicit Euler, heading updated after the position uses it)::

    theta' = theta + omega dt;  x' = x + v cos(theta) dt;  y' = y + v sin(theta) dt
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from chase_escape.core.geometry import Pose2D, planar_offset, unicycle_advance


@dataclass(frozen=True)
class DotBotConfig:
    """Attributes:
    max_speed: |v| bound (m/s); the paper's 2 m/s, a little slower than the Laikago chaser.
    max_turn_rate: |omega| bound (rad/s); the paper's 2 rad/s.
    height: fixed height (m) at which it floats.
    """

    max_speed: float = 2.0
    max_turn_rate: float = 2.0
    height: float = 0.25


def dotbot_config(escapee: DotBotConfig | None) -> DotBotConfig:
    """The game's ``escapee`` keyword resolved: ``None`` is the paper's dot-bot (``DotBotConfig()``)."""
    if escapee is None:
        return DotBotConfig()
    if not isinstance(escapee, DotBotConfig):
        raise TypeError(f"escapee: expected a DotBotConfig or None, got {escapee!r}")
    return escapee


def dotbot_twist(config: DotBotConfig, a0: Any, a1: Any) -> tuple[Any, Any]:
    """The twist ``(v, omega) = (max_speed a0, max_turn_rate a1)`` a normalised action commands
    (floats, or arrays of episodes)."""
    return config.max_speed * a0, config.max_turn_rate * a1


def unicycle_step(pose: Pose2D, v: float, omega: float, dt: float) -> Pose2D:
    """One explicit-Euler step of the unicycle model (the paper's dot-bot equations)."""
    return Pose2D(*unicycle_advance(pose.x, pose.y, pose.yaw, v, omega, dt))


class DotBot:
    """Kinematic escapee. ``action`` is normalised: ``(v, omega) = (max_speed a0, max_turn_rate a1)``."""

    action_dim = 2
    obs_dim = 3

    def __init__(self, config: DotBotConfig) -> None:
        self.config = config
        self.pose = Pose2D(0.0, 0.0, 0.0)

    def twist(self, action) -> tuple[float, float]:
        return dotbot_twist(self.config, float(action[0]), float(action[1]))

    def step(self, v: float, omega: float, dt: float) -> None:
        self.pose = unicycle_step(self.pose, v, omega, dt)

    def observation(self, chaser: Pose2D) -> tuple[float, float, float]:
        """Chaser base (x, y) in the dot-bot's planar frame and the chaser's heading relative to its own."""
        e = self.pose
        return planar_offset(e.x, e.y, e.yaw, chaser.x, chaser.y, chaser.yaw)
