"""Placement rules and the scripted sine target."""

from __future__ import annotations

import math

import numpy as np
import pytest

from chase_escape.core.geometry import Pose2D, planar_to_local
from chase_escape.core.scenarios import Circular, Cone, Sine, StaticZigzag, Straight, Turn, Zigzag, scenario_config


def _bearings(cfg, chaser, n=500):
    plan = cfg.begin(np.random.default_rng(0), chaser)
    out = []
    for _ in range(n):
        e = plan.place(chaser)
        lx, ly = planar_to_local(chaser, e.x, e.y)
        out.append((math.hypot(lx, ly), math.degrees(math.atan2(ly, lx))))
    return np.array(out)


def test_cone_places_ahead_of_the_current_pose():
    chaser = Pose2D(5.0, -3.0, 2.0)
    rb = _bearings(Cone(), chaser)
    assert rb[:, 0].min() >= 2.0 and rb[:, 0].max() <= 3.0
    assert np.abs(rb[:, 1]).max() <= 30.0
    assert np.abs(rb[:, 1]).max() > 25.0  # the whole sector is used


def test_circular_uses_the_full_ring():
    rb = _bearings(Circular(), Pose2D(0, 0, 0))
    assert (np.abs(rb[:, 1]) > 150).any() and (np.abs(rb[:, 1]) < 30).any()


def test_straight_places_the_target_50_m_dead_ahead_so_the_reward_is_forward_speed(make_env):
    rb = _bearings(Straight(), Pose2D(1.0, 2.0, 0.7), n=5)
    np.testing.assert_allclose(rb, [[50.0, 0.0]] * 5, atol=1e-9)
    env = make_env(chaser="unicycle", scenario="straight")
    env.reset(seed=0)
    full_speed = {"chaser_0": np.array([1.0, 0.0]), "escapee_0": np.zeros(2)}
    _, rewards, _, _, infos = env.step(full_speed)
    _, rewards, _, _, infos = env.step(full_speed)
    # the progress term of Eq. 1 at heading error 0: the distance run in one step
    assert rewards["chaser_0"] == pytest.approx(infos["chaser_0"]["chaser_speed"] * env.dt, rel=1e-6)


def test_turn_places_far_targets_on_both_sides_within_90_deg():
    rb = _bearings(Turn(), Pose2D(-2.0, 4.0, -1.2))
    assert rb[:, 0].min() >= 5.0 and rb[:, 0].max() <= 8.0
    assert np.abs(rb[:, 1]).max() <= 90.0
    assert (rb[:, 1] > 80.0).any() and (rb[:, 1] < -80.0).any()


def test_zigzag_vertices_alternate_sides_and_advance():
    start = Pose2D(1.0, 1.0, math.pi / 2)
    plan = Zigzag().begin(np.random.default_rng(4), start)
    pts = [planar_to_local(start, *plan.place(start)[:2]) for _ in range(40)]  # more than drawn
    xs, ys = np.array(pts).T
    assert np.all(np.diff(xs) >= 1.5) and np.all(np.diff(xs) <= 2.5)
    assert np.all(np.abs(ys) >= 1.0) and np.all(np.abs(ys) <= 2.0)
    assert np.all(np.sign(ys[1:]) == -np.sign(ys[:-1]))


def test_static_zigzag_is_zigzag_placement():
    a = StaticZigzag().begin(np.random.default_rng(1), Pose2D(0, 0, 0))
    b = Zigzag().begin(np.random.default_rng(1), Pose2D(0, 0, 0))
    assert [a.place(Pose2D(0, 0, 0)) for _ in range(5)] == [b.place(Pose2D(0, 0, 0)) for _ in range(5)]


def test_sine_target_runs_along_the_curve_at_2_mps():
    plan = Sine().begin(np.random.default_rng(2), Pose2D(0, 0, 0))
    pose = plan.place(Pose2D(0, 0, 0))
    assert (pose.x, pose.y) == pytest.approx((2.0, 0.0))
    a, w = plan.amplitude, plan.frequency
    assert 2.0 <= a <= 4.0 and 0.1 * math.pi <= w <= math.pi
    path = 0.0
    for _ in range(1000):
        nxt = plan.move(pose, 0.002)
        path += math.hypot(nxt.x - pose.x, nxt.y - pose.y)
        pose = nxt
        assert pose.y == pytest.approx(a * math.sin(w * (pose.x - 2.0)), abs=1e-9)
    assert path == pytest.approx(2.0 * 2.0, rel=1e-3)  # 2 s at 2 m/s


def test_sine_episode_ends_with_an_escape(make_env):
    env = make_env(chaser="unicycle", scenario="sine")
    env.reset(seed=0)
    assert env.max_steps == 10000
    while env.agents:  # the chaser stands still: the target gets 3 m away
        _, _, term, _, info = env.step({"chaser_0": np.array([-1.0, 0.0]), "escapee_0": np.zeros(2)})
    assert term["chaser_0"] and info["chaser_0"]["escaped"] and info["chaser_0"]["distance"] > 3.0


def test_sine_episode_ends_on_catch(make_env):
    from chase_escape.policies.scripted import pursuit

    env = make_env(chaser="unicycle", scenario="sine")
    obs, _ = env.reset(seed=0)
    while env.agents:
        obs, _, term, _, info = env.step(pursuit(obs))
    assert term["chaser_0"] and info["chaser_0"]["caught"] and not info["chaser_0"]["escaped"]


def test_scenario_config_resolves_names_and_overrides():
    assert scenario_config("cone", half_angle_deg=10.0) == Cone(half_angle_deg=10.0)
    with pytest.raises(ValueError, match="scenario: expected one of"):
        scenario_config("spiral")
