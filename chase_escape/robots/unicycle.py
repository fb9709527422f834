"""A kinematic Dubins-style chaser (the homicidal-chauffeur game) for fast algorithm tests.

It moves only forwards, faster than the dot-bot (3 m/s vs 2 m/s) but turning less sharply
(1.5 rad/s: a 2 m minimum turning radius at full speed vs the dot-bot's 1 m). No physics is
simulated, so an episode costs microseconds per step; algorithms can be compared in minutes
without learning locomotion.

Action ``a`` in ``[-1, 1]^2``: ``v = max_speed (a0 + 1) / 2`` in ``[0, max_speed]``,
``omega = max_turn_rate a1``; the pose evolves with the dot-bot's unicycle equations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from chase_escape.core.geometry import Pose2D, yaw_frame_vector
from chase_escape.robots.bullet import pybullet as p
from chase_escape.robots.dotbot import unicycle_step
from chase_escape.robots.world import World


class KinematicConfig(Protocol):
    """What the unicycle's command map and body read of a kinematic chaser's config
    (:class:`UnicycleConfig`, and :class:`chase_escape.robots.agile.AgileConfig`)."""

    @property
    def max_speed(self) -> float: ...
    @property
    def max_turn_rate(self) -> float: ...
    @property
    def height(self) -> float: ...


@dataclass(frozen=True)
class UnicycleConfig:
    """Attributes:
    max_speed: top forward speed (m/s).
    max_turn_rate: |omega| bound (rad/s).
    height: height (m) of its reference point, level with the dot-bot.
    """

    name = "unicycle"
    max_speed: float = 3.0
    max_turn_rate: float = 1.5
    height: float = 0.25

    def build(self, world: World, visuals: bool = True) -> Unicycle:  # its marker is one small box
        return Unicycle(world, self)


def commanded_twist(config: KinematicConfig, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The twist ``(v, omega)`` that normalised action(s) ``(..., 2)`` command: ``v = max_speed (a0 + 1) / 2``
    (forward only), ``omega = max_turn_rate a1``; the one command map of the single env, the batched
    game and the symmetry term."""
    a = np.asarray(action)
    return config.max_speed * 0.5 * (a[..., 0] + 1.0), config.max_turn_rate * a[..., 1]


def kinematic_observation(v: Any, omega: Any, yaw: Any, dx: Any, dy: Any, dz: Any) -> tuple[Any, ...]:
    """The kinematic chasers' observation, the one layout of the single env and the batched game:
    ``(v, omega, target x, y, z in the chaser's yaw frame)`` for the world offset ``(dx, dy, dz)``
    from the chaser to the target; numpy's sin / cos on floats and arrays alike, so that both paths
    round alike."""
    return (v, omega, *yaw_frame_vector(yaw, dx, dy, dz, np))


class Unicycle:
    """Observation 5-D: commanded speed v (m/s), turn rate omega (rad/s), target in its frame (3)."""

    action_dim = 2
    own_obs_dim = 2
    state_dim = 5  # x, y, yaw, v, omega

    def __init__(self, world: World, config: KinematicConfig) -> None:
        self.world = world
        self.config = config
        self.marker = world.add_marker(p.GEOM_BOX, (0.1, 0.3, 0.9, 1), halfExtents=(0.3, 0.15, 0.1))
        self.reset()

    def reset(self) -> None:
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self.v = 0.0
        self.omega = 0.0

    def desired_angles(self, action: np.ndarray) -> np.ndarray:
        """The commanded twist ``(v, omega)`` for a normalised action (the 'angles' of this robot)."""
        return np.array(commanded_twist(self.config, action))

    def sim_step(self, command: np.ndarray, dt: float) -> None:
        """Advance the kinematics by ``dt`` under the twist ``command = (v, omega)``."""
        self.v, self.omega = float(command[0]), float(command[1])
        self.pose = unicycle_step(self.pose, self.v, self.omega, dt)

    @property
    def position(self) -> tuple[float, float, float]:
        return (self.pose.x, self.pose.y, self.config.height)

    def pose2d(self) -> Pose2D:
        return self.pose

    def speed(self) -> float:
        return self.v

    def fallen(self) -> bool:
        return False

    def observation(self, target: tuple[float, float, float]) -> np.ndarray:
        x, y, yaw = self.pose
        dz = target[2] - self.config.height
        obs = kinematic_observation(self.v, self.omega, yaw, target[0] - x, target[1] - y, dz)
        return np.array(obs, dtype=np.float32)

    def pose_deviation(self, command: np.ndarray) -> float:
        """No reference pose for a kinematic robot: the pose term of Eq. 1 is 0."""
        return 0.0

    def state(self) -> np.ndarray:
        return np.array((*self.pose, self.v, self.omega))

    def show(self) -> None:
        """Move the visual marker to the current pose (only needed for rendering)."""
        x, y, yaw = self.pose
        orn = p.getQuaternionFromEuler((0, 0, yaw))
        p.resetBasePositionAndOrientation(
            self.marker, (x, y, self.config.height), orn, physicsClientId=self.world.client
        )

    def park(self) -> None:
        return None

    @staticmethod
    def mirror_observation(obs: np.ndarray) -> np.ndarray:
        """Psi_s: negate the turn rate and the target's lateral y."""
        out = np.array(obs, copy=True)
        out[..., 1] = -out[..., 1]
        out[..., 3] = -out[..., 3]
        return out

    @staticmethod
    def mirror_action(action: np.ndarray) -> np.ndarray:
        """Psi_a: negate the turn command."""
        out = np.array(action, copy=True)
        out[..., 1] = -out[..., 1]
        return out
