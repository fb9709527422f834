"""Laikago: PD torques, joint limits, standing, the fall rule and the mirror maps Psi_s / Psi_a."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from chase_escape.robots.laikago import (
    LOWER_LIMITS,
    MIRROR_PERMUTATION,
    MOTOR_JOINTS,
    REFERENCE_POSE,
    UPPER_LIMITS,
    Laikago,
)

STILL = {"escapee_0": np.zeros(2)}
TOES = (3, 7, 11, 15)  # FR, FL, RR, RL


def test_pd_torques_follow_the_formula(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    env.reset(seed=0)
    robot = env.chaser
    robot.q = np.linspace(-1.0, 0.5, 12)
    robot.qdot = np.linspace(3.0, -3.0, 12)
    action = np.linspace(-0.6, 0.6, 12)
    q_des = robot.desired_angles(action)
    assert q_des == pytest.approx(np.clip(REFERENCE_POSE + 0.5 * action, LOWER_LIMITS, UPPER_LIMITS))
    expected = 180.0 * (q_des - robot.q) - 8.0 * robot.qdot
    assert np.abs(expected).max() > 100  # the case exercises the torque clip
    assert robot.pd_torques(q_des) == pytest.approx(np.clip(expected, -100.0, 100.0))


def test_desired_angles_are_clipped_to_joint_limits(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    q_des = env.chaser.desired_angles(np.ones(12) * 1e6)
    assert np.array_equal(q_des, np.minimum(REFERENCE_POSE + 0.5e6, UPPER_LIMITS))


def test_standing_pose_holds_for_an_episode(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    env.reset(seed=0)
    while env.agents:
        _, _, term, trunc, info = env.step({"chaser_0": np.zeros(12), **STILL})
    assert trunc["chaser_0"] and not term["chaser_0"] and not info["chaser_0"]["fell"]
    assert 0.45 < env.chaser.position[2] < 0.53


def test_joint_limits_are_enforced(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    env.reset(seed=0)
    robot = env.chaser
    q_des = REFERENCE_POSE.copy()
    q_des[2] = 1.0  # FR knee beyond its upper limit of 0 rad
    for _ in range(300):
        robot.sim_step(q_des, 0.002)
    assert robot.q[2] < 0.1  # a soft limit: at most a small overshoot


def _knock_over(env):
    cid = env.world.client
    orn = p.getQuaternionFromEuler((1.6, 0.0, 0.0))
    p.resetBasePositionAndOrientation(env.chaser.body, (0, 0, 0.4), orn, physicsClientId=cid)
    env.chaser.read_state()


def test_knocked_over_robot_falls_and_ends_a_chase(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    env.reset(seed=0)
    _knock_over(env)
    _, _, term, trunc, info = env.step({"chaser_0": np.zeros(12), **STILL})
    assert info["chaser_0"]["fell"] and term["chaser_0"] and term["escapee_0"] and not trunc["chaser_0"]
    assert env.agents == []


def test_escape_mode_runs_on_after_a_fall(make_env):
    env = make_env(chaser="laikago", scenario="learned", mode="escape", max_steps=50)
    env.reset(seed=0)
    _knock_over(env)
    steps = 0
    while env.agents:
        _, _, term, trunc, info = env.step({"chaser_0": np.zeros(12), "escapee_0": np.array([1.0, 0.0])})
        steps += 1
        assert info["chaser_0"]["fell"]
    assert steps == 50 and trunc["chaser_0"] and not term["chaser_0"]


def test_mirror_maps_are_involutions_and_fix_symmetric_poses(make_env):
    env = make_env(chaser="laikago")
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(5, 27))
    act = rng.uniform(-1, 1, size=(5, 12))
    assert np.array_equal(env.mirror_observation(env.mirror_observation(obs)), obs)
    assert np.array_equal(env.mirror_action(env.mirror_action(act)), act)
    symmetric = np.zeros(27)
    symmetric[:12] = REFERENCE_POSE
    assert np.array_equal(env.mirror_observation(symmetric), symmetric)
    single = rng.normal(size=27)
    mirrored = env.mirror_observation(single)
    assert mirrored[25] == -single[25] and mirrored[24] == single[24]
    assert np.array_equal(mirrored[0:3], single[3:6])  # FL takes FR's angles


def test_mirrored_joint_angles_mirror_the_feet_in_the_simulator(make_env):
    """Psi_a is checked against the real kinematics: mirrored angles give y-mirrored toes."""
    env = make_env(chaser="laikago")
    env.reset(seed=0)
    cid, body = env.world.client, env.chaser.body
    p.resetBasePositionAndOrientation(body, (0, 0, 2.0), (0, 0, 0, 1), physicsClientId=cid)
    q = REFERENCE_POSE + np.random.default_rng(1).uniform(-0.4, 0.4, 12)

    def toes(angles):
        for k, j in enumerate(MOTOR_JOINTS):
            p.resetJointState(body, j, angles[k], physicsClientId=cid)
        return np.array([p.getLinkState(body, t, computeForwardKinematics=1, physicsClientId=cid)[4] for t in TOES])

    a, b = toes(q), toes(q[MIRROR_PERMUTATION])
    mirrored_a = a[[1, 0, 3, 2]] * np.array([1, -1, 1])
    # the URDF's left and right legs differ by ~2 mm in hip offsets
    assert np.abs(b - mirrored_a).max() < 0.01


def test_mirror_action_matches_static_method():
    a = np.arange(12.0)
    assert np.array_equal(Laikago.mirror_action(a), a[MIRROR_PERMUTATION])
