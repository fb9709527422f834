"""Chaser robots and the escapee dot-bot.

A chaser is chosen by name (``"laikago"``, ``"unicycle"``, ``"agile"``) or by passing its frozen config
dataclass (e.g. ``LaikagoConfig(kp=200)``); :func:`chaser_config` resolves either.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Union

from chase_escape.robots.agile import Agile, AgileConfig
from chase_escape.robots.dotbot import DotBot, DotBotConfig, dotbot_config, unicycle_step
from chase_escape.robots.laikago import Laikago, LaikagoConfig
from chase_escape.robots.unicycle import KinematicConfig, Unicycle, UnicycleConfig

ChaserConfig = Union[LaikagoConfig, UnicycleConfig, AgileConfig]
CHASERS: dict[str, type[ChaserConfig]] = {"laikago": LaikagoConfig, "unicycle": UnicycleConfig, "agile": AgileConfig}
#: the chasers without physics: the batched game (chase_escape.envs.batched) steps them as arrays
KINEMATIC_CHASERS = (UnicycleConfig, AgileConfig)


def chaser_config(chaser: str | ChaserConfig, **overrides: Any) -> ChaserConfig:
    """Resolve a chaser name or config, applying keyword overrides to its fields."""
    if isinstance(chaser, str):
        if chaser not in CHASERS:
            raise ValueError(f"chaser: expected one of {sorted(CHASERS)}, got {chaser!r}")
        chaser = CHASERS[chaser]()
    elif not isinstance(chaser, tuple(CHASERS.values())):
        raise TypeError(f"chaser: expected a name or LaikagoConfig / UnicycleConfig / AgileConfig, got {chaser!r}")
    return dataclasses.replace(chaser, **overrides) if overrides else chaser


def chaser_spec(robot: str, action_scale: float | None = None) -> str | ChaserConfig:
    """The env's ``chaser`` keyword for ``robot`` trained with the Laikago's ``action_scale``: the
    name itself where the scale is the default (or ``None``: a policy saved before the option),
    so that every run and policy from before keeps its plain name; else a ``LaikagoConfig``."""
    if action_scale is None or float(action_scale) == LaikagoConfig.action_scale:
        return robot
    if robot != "laikago":
        raise ValueError(f"action_scale: applies to the laikago chaser only, got {action_scale!r} for {robot!r}")
    return LaikagoConfig(action_scale=float(action_scale))


def policy_chaser(robot: str, metadata: dict[str, Any]) -> str | ChaserConfig:
    """The env's ``chaser`` keyword for a saved policy on ``robot``: its metadata's ``action_scale``."""
    return chaser_spec(robot, metadata.get("action_scale") if metadata.get("robot", robot) == robot else None)


#: each chaser config's robot class (its dimensions and mirror maps are class-level)
ROBOT_CLASSES: dict[type, type[Laikago] | type[Unicycle]] = {
    LaikagoConfig: Laikago,
    UnicycleConfig: Unicycle,
    AgileConfig: Agile,
}


def robot_class(chaser: str | ChaserConfig) -> type[Laikago] | type[Unicycle]:
    """The robot class a chaser name or config builds, without building a world for it."""
    return ROBOT_CLASSES[type(chaser_config(chaser))]


def chaser_dims(chaser: str | ChaserConfig) -> tuple[int, int]:
    """``(observation size, action size)`` of a chaser, without building a world for it."""
    robot = robot_class(chaser)
    return robot.own_obs_dim + 3, robot.action_dim


__all__ = [
    "CHASERS",
    "KINEMATIC_CHASERS",
    "ROBOT_CLASSES",
    "Agile",
    "AgileConfig",
    "ChaserConfig",
    "DotBot",
    "DotBotConfig",
    "KinematicConfig",
    "Laikago",
    "LaikagoConfig",
    "Unicycle",
    "UnicycleConfig",
    "chaser_config",
    "chaser_dims",
    "chaser_spec",
    "dotbot_config",
    "policy_chaser",
    "robot_class",
    "unicycle_step",
]
