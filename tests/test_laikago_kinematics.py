"""The Laikago's closed-form leg kinematics against PyBullet's own forward kinematics."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pybullet_data
import pytest

from chase_escape.robots.laikago import LOWER_LIMITS, MOTOR_JOINTS, REFERENCE_POSE, UPPER_LIMITS, URDF
from chase_escape.robots.laikago_kinematics import joint_angles, toe_positions

TOES = (3, 7, 11, 15)


@pytest.fixture(scope="module")
def pybullet_toes():
    cid = p.connect(p.DIRECT)
    p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
    body = p.loadURDF(URDF, (0, 0, 0), useFixedBase=True, flags=p.URDF_IGNORE_VISUAL_SHAPES, physicsClientId=cid)

    def toes(q):
        for k, j in enumerate(MOTOR_JOINTS):
            p.resetJointState(body, j, q[k], physicsClientId=cid)
        return np.array([p.getLinkState(body, t, computeForwardKinematics=1, physicsClientId=cid)[4] for t in TOES])

    yield toes
    p.disconnect(cid)


def _random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    return [np.clip(REFERENCE_POSE + rng.uniform(-0.6, 0.6, 12), LOWER_LIMITS, UPPER_LIMITS) for _ in range(n)]


def test_forward_kinematics_is_pybullets(pybullet_toes):
    for q in _random_poses(50):
        np.testing.assert_allclose(toe_positions(q), pybullet_toes(q), atol=2e-5)  # the constants' 5 decimals


def test_inverse_kinematics_recovers_the_joint_angles(pybullet_toes):
    for q in _random_poses(50, seed=1):
        np.testing.assert_allclose(joint_angles(pybullet_toes(q)), q, atol=3e-4)  # the URDF numbers' rounding
        ours = toe_positions(q)
        np.testing.assert_allclose(toe_positions(joint_angles(ours)), ours, atol=1e-12)  # the closed form is exact
    np.testing.assert_allclose(joint_angles(toe_positions(REFERENCE_POSE)), REFERENCE_POSE, atol=1e-12)


def test_a_toe_out_of_reach_gets_the_leg_pointed_at_it_within_the_knee_range():
    toes = toe_positions(REFERENCE_POSE)
    standing = toes[0].copy()
    toes[0, 2] -= 1.0  # a metre below the FR foot
    q = joint_angles(toes)
    assert np.isfinite(q).all() and LOWER_LIMITS[2] <= q[2] <= UPPER_LIMITS[2]
    assert q[2] == UPPER_LIMITS[2]  # the knee as straight as its range allows
    reached = toe_positions(q)[0]
    assert np.linalg.norm(reached - toes[0]) < np.linalg.norm(standing - toes[0])  # towards the target
