"""The dot-bot's kinematics against the paper's equations, and both agents' frame conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from chase_escape.core.geometry import Pose2D
from chase_escape.robots import DotBot, DotBotConfig, unicycle_step


def test_unicycle_step_matches_paper_equations():
    pose = Pose2D(1.0, -2.0, 0.3)
    v, w, dt = 1.7, -1.2, 0.002
    nxt = unicycle_step(pose, v, w, dt)
    assert nxt.x == pytest.approx(1.0 + v * math.cos(0.3) * dt, abs=1e-15)
    assert nxt.y == pytest.approx(-2.0 + v * math.sin(0.3) * dt, abs=1e-15)
    assert nxt.yaw == pytest.approx(0.3 + w * dt, abs=1e-15)


def test_escapee_actions_scale_to_twist_limits(make_env):
    env = make_env(chaser="unicycle", scenario="learned")
    env.reset(seed=3)
    start = env.escapee.pose
    # out-of-range actions are clipped: (5, -5) acts as (1, -1) -> v = 2 m/s, w = -2 rad/s
    env.step({"chaser_0": np.array([-1.0, 0.0]), "escapee_0": np.array([5.0, -5.0])})
    e = env.escapee.pose
    assert e.x == pytest.approx(start.x + 2.0 * math.cos(start.yaw) * 0.002, abs=1e-12)
    assert e.y == pytest.approx(start.y + 2.0 * math.sin(start.yaw) * 0.002, abs=1e-12)
    assert math.remainder(e.yaw - (start.yaw - 2.0 * 0.002), 2 * math.pi) == pytest.approx(0, abs=1e-12)


def test_escapee_still_in_placement_scenarios(make_env):
    env = make_env(chaser="unicycle", scenario="cone")
    env.reset(seed=0)
    start = env.escapee.pose
    for _ in range(10):
        env.step({"chaser_0": np.array([-1.0, 0.0]), "escapee_0": np.array([1.0, 1.0])})
    assert env.escapee.pose == start


def test_escapee_observation_components():
    bot = DotBot(DotBotConfig())
    bot.pose = Pose2D(1.0, 1.0, math.pi / 2)  # facing +y
    chaser = Pose2D(1.0, 3.0, 0.0)  # 2 m ahead of the dot-bot, facing +x
    x, y, rel_yaw = bot.observation(chaser)
    assert (x, y) == pytest.approx((2.0, 0.0), abs=1e-12)
    assert rel_yaw == pytest.approx(-math.pi / 2)


def test_chaser_observation_holds_escapee_in_local_frame(make_env):
    env = make_env(chaser="unicycle", scenario="cone")
    env.reset(seed=0)
    env.chaser.pose = Pose2D(0.0, 0.0, math.pi / 2)  # facing +y
    env.escapee.pose = Pose2D(-1.0, 2.0, 0.0)
    obs, _ = env.game.observations()
    # 2 m ahead, 1 m to the left (+y in the local frame), same height
    assert obs[2:] == pytest.approx([2.0, 1.0, 0.0], abs=1e-6)
