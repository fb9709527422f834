"""Finite bounds of the observations and the state, from the physics and the game's limits.

Every part of the observation has a bound that the robot or the game gives:

- joint angles: the Laikago's joint limits, widened by ``JOINT_LIMIT_MARGIN`` because PyBullet
  enforces them softly (measured overshoot up to 0.08 rad in hard falls);
- joint velocities: the URDF's motor velocity limit (100 rad/s; measured peaks 46 rad/s), times
  the observation's ``velocity_scale``;
- the kinematic chasers' speed and turn rate: their twist limits (exact);
- relative positions: the *reach* of an episode, the farthest the escapee can be from the chaser:
  the scenario's farthest placement plus both robots' top speeds times the episode's length. For
  the kinematic chasers it is exact; the Laikago's speed is bounded by ``LAIKAGO_SPEED_BOUND``
  (four times its measured peak of 2.8 m/s), which the physics does not guarantee;
- the escapee's relative heading: ``[-pi, pi]``.

The state adds world positions (bounded by the reach plus the chaser's own travel), a unit
quaternion, and the Laikago's base velocities, which no limit of the robot bounds: they get
``LAIKAGO_SPEED_BOUND`` and ``LAIKAGO_SPIN_BOUND``. The env clips what it returns to these boxes, so
observations always lie in their space; with the kinematic chasers the clip never changes a value.
Wide as they are (a reach of tens of metres), these bounds make SuperSuit's ``normalize_obs_v0``
and PettingZoo's API checks accept the env; a learner wants running statistics instead
(``obs_norm``, docs/training.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from chase_escape.core.scenarios import Cone, ScenarioConfig, Sine, Zigzag
from chase_escape.robots import AgileConfig, DotBotConfig, LaikagoConfig, UnicycleConfig
from chase_escape.robots.laikago import LOWER_LIMITS, UPPER_LIMITS

JOINT_LIMIT_MARGIN = 0.25  # rad
URDF_JOINT_VELOCITY = 100.0  # rad/s, laikago_toes_zup.urdf <limit velocity="100">
LAIKAGO_SPEED_BOUND = 10.0  # m/s, base speed
LAIKAGO_SPIN_BOUND = 50.0  # rad/s, base angular velocity
HEIGHT_BOUND = 2.0  # m: the Laikago's base and the dot-bot stay within this of the ground


def placement_radius(scenario: ScenarioConfig, d_min: float) -> float:
    """The farthest from the chaser that ``scenario`` places (or starts) the escapee."""
    if isinstance(scenario, Cone):
        return float(scenario.max_radius)
    if isinstance(scenario, Zigzag):  # the next vertex from anywhere within d_min of the last one
        return math.hypot(scenario.forward_step[1], 2.0 * scenario.lateral_offset[1]) + float(d_min)
    if isinstance(scenario, Sine):
        return float(scenario.start_ahead)
    raise TypeError(f"placement_radius: unknown scenario {scenario!r}")


def chaser_top_speed(chaser: Any) -> float:
    return LAIKAGO_SPEED_BOUND if isinstance(chaser, LaikagoConfig) else float(chaser.max_speed)


def reach(chaser: Any, scenario: ScenarioConfig, max_steps: int, dt: float, d_min: float,
          escapee: DotBotConfig) -> float:  # fmt: skip
    """The farthest the escapee can be from the chaser in an episode (module docstring)."""
    seconds = max_steps * dt
    return placement_radius(scenario, d_min) + (chaser_top_speed(chaser) + escapee.max_speed) * seconds


def _own_bounds(chaser: Any) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the chaser's own part of its observation (before the escapee's position)."""
    if isinstance(chaser, LaikagoConfig):
        w = URDF_JOINT_VELOCITY * chaser.velocity_scale
        low = np.concatenate((LOWER_LIMITS - JOINT_LIMIT_MARGIN, np.full(12, -w)))
        high = np.concatenate((UPPER_LIMITS + JOINT_LIMIT_MARGIN, np.full(12, w)))
        return low, high
    if isinstance(chaser, (UnicycleConfig, AgileConfig)):
        return np.array([0.0, -chaser.max_turn_rate]), np.array([chaser.max_speed, chaser.max_turn_rate])
    raise TypeError(f"chaser: unknown config {chaser!r}")


def observation_bounds(chaser: Any, scenario: ScenarioConfig, max_steps: int, dt: float, d_min: float,
                       escapee: DotBotConfig) -> dict[str, tuple[np.ndarray, np.ndarray]]:  # fmt: skip
    """``{"chaser": (low, high), "escapee": (low, high)}`` as float32 arrays."""
    r = reach(chaser, scenario, max_steps, dt, d_min, escapee)
    low, high = _own_bounds(chaser)
    target = np.array([r, r, r + HEIGHT_BOUND])  # the escapee in the chaser's (possibly tilted) frame
    chaser = (np.concatenate((low, -target)), np.concatenate((high, target)))
    return {
        "chaser": (chaser[0].astype(np.float32), chaser[1].astype(np.float32)),
        "escapee": (np.array([-r, -r, -math.pi], np.float32), np.array([r, r, math.pi], np.float32)),
    }


def state_bounds(chaser: Any, scenario: ScenarioConfig, max_steps: int, dt: float, d_min: float,
                 escapee: DotBotConfig) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Bounds of ``ChaseEscapeEnv.state()``: chaser state, escapee (x, y, yaw), step / max_steps."""
    r = reach(chaser, scenario, max_steps, dt, d_min, escapee)
    travel = chaser_top_speed(chaser) * max_steps * dt  # the chaser starts at the origin
    world = r + travel
    own_low, own_high = _own_bounds(chaser)
    if isinstance(chaser, LaikagoConfig):
        q_lo, q_hi = own_low[:12], own_high[:12]
        qd = URDF_JOINT_VELOCITY
        v, w = LAIKAGO_SPEED_BOUND, LAIKAGO_SPIN_BOUND
        low = [-travel, -travel, -HEIGHT_BOUND, *[-1.0] * 4, *[-v] * 3, *[-w] * 3, *q_lo, *[-qd] * 12]
        high = [travel, travel, HEIGHT_BOUND, *[1.0] * 4, *[v] * 3, *[w] * 3, *q_hi, *[qd] * 12]
    else:  # x, y, yaw, v, omega (+ fallen for the agile chaser)
        low = [-travel, -travel, -math.pi, *own_low] + ([0.0] if isinstance(chaser, AgileConfig) else [])
        high = [travel, travel, math.pi, *own_high] + ([1.0] if isinstance(chaser, AgileConfig) else [])
    low += [-world, -world, -math.pi, 0.0]
    high += [world, world, math.pi, 1.0]
    return np.array(low, np.float32), np.array(high, np.float32)
