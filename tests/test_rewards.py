"""Each reward term on hand-built states; catch and re-placement; Eq. 1 from the env."""

from __future__ import annotations

import math

import numpy as np
import pytest

from chase_escape.core.geometry import Pose2D, planar_to_local
from chase_escape.core.rewards import chaser_reward, escapee_reward

STILL = {"escapee_0": np.zeros(2)}


def test_chaser_reward_terms():
    total, terms = chaser_reward(
        d_prev=2.0, d=1.9, heading_error=-0.4, caught=False, pose_deviation=3.0,
        catch_bonus=1.5, pose_weight=0.01,
    )  # fmt: skip
    assert terms["reward_progress"] == pytest.approx(math.exp(-0.4) * 0.1)
    assert terms["reward_catch"] == 0.0
    assert terms["reward_pose"] == pytest.approx(-0.03)
    assert total == pytest.approx(math.exp(-0.4) * 0.1 - 0.03)
    _, caught_terms = chaser_reward(0.6, 0.45, 0.0, True, 0.0, 1.5, 0.01)
    assert caught_terms["reward_catch"] == 1.5


def test_progress_discount_gains_counts_a_distance_loss_in_full():
    for discount in ("paper", "gains"):  # a gain is discounted either way
        _, terms = chaser_reward(2.0, 1.9, 1.2, False, 0.0, 1.0, 0.0, progress_discount=discount)
        assert terms["reward_progress"] == pytest.approx(math.exp(-1.2) * 0.1)
    # the target pulls away by 0.3 while the chaser faces 1.2 rad off it: Eq. 1 charges e^-1.2 of it
    _, paper = chaser_reward(2.0, 2.3, 1.2, False, 0.0, 1.0, 0.0)
    _, gains = chaser_reward(2.0, 2.3, 1.2, False, 0.0, 1.0, 0.0, progress_discount="gains")
    assert paper["reward_progress"] == pytest.approx(-math.exp(-1.2) * 0.3)
    assert gains["reward_progress"] == pytest.approx(-0.3)


def test_env_progress_discount_gains_on_a_hand_built_state(make_env):
    env = make_env(chaser="unicycle", scenario="cone", progress_discount="gains")
    env.reset(seed=0)
    env.game.place_escapee(Pose2D(-3.0, 4.0, 0.0))  # behind-left: full speed along +x moves away
    _, rew, _, _, info = env.step({"chaser_0": np.array([1.0, 0.0]), **STILL})
    d = math.hypot(-3.0 - 0.006, 4.0)
    assert d > 5.0 and info["chaser_0"]["heading_error"] == pytest.approx(math.atan2(4.0, -3.006))
    assert rew["chaser_0"] == pytest.approx(5.0 - d)  # no e^-|theta|: a loss counts in full
    with pytest.raises(ValueError, match="progress_discount"):
        make_env(chaser="unicycle", progress_discount="losses")


def test_escapee_reward():
    total, terms = escapee_reward(d_prev=2.0, d=2.25)
    assert total == terms["reward_distance"] == pytest.approx(0.25)


def test_env_rewards_follow_eq1_on_a_hand_built_state(make_env):
    env = make_env(chaser="unicycle", scenario="cone", catch_bonus=2.0)
    env.reset(seed=0)
    env.game.place_escapee(Pose2D(3.0, 4.0, 0.0))
    assert env.game.previous_distance == 5.0  # from the unicycle's start at the origin
    _, rew, _, _, info = env.step({"chaser_0": np.array([1.0, 0.0]), **STILL})
    # full speed 3 m/s along +x for 0.002 s
    d = math.hypot(3.0 - 0.006, 4.0)
    theta = math.atan2(4.0, 3.0 - 0.006)
    assert info["chaser_0"]["distance"] == pytest.approx(d)
    assert info["chaser_0"]["heading_error"] == pytest.approx(theta)
    assert rew["chaser_0"] == pytest.approx(math.exp(-theta) * (5.0 - d))
    assert rew["escapee_0"] == pytest.approx(d - 5.0)
    assert info["escapee_0"]["reward_distance"] == pytest.approx(d - 5.0)


def test_laikago_pose_term_uses_commanded_angles(make_env):
    env = make_env(chaser="laikago", scenario="cone", pose_weight=0.1)
    env.reset(seed=0)
    action = np.zeros(12)
    action[[1, 4]] = 0.4  # both front upper legs +0.2 rad
    _, _, _, _, info = env.step({"chaser_0": action, **STILL})
    assert info["chaser_0"]["reward_pose"] == pytest.approx(-0.1 * math.hypot(0.2, 0.2))


def test_catch_replaces_escapee_in_cone_without_rewarding_the_jump(make_env):
    env = make_env(chaser="unicycle", scenario="cone", d_min=0.5)
    env.reset(seed=1)
    env.game.place_escapee(Pose2D(0.4, 0.0, 0.0))
    _, rew, term, trunc, info = env.step({"chaser_0": np.array([-1.0, 0.0]), **STILL})
    assert info["chaser_0"]["caught"] and info["chaser_0"]["catches"] == 1
    assert rew["chaser_0"] == pytest.approx(1.0)  # catch bonus only: no progress, no jump
    assert not term["chaser_0"] and not trunc["chaser_0"] and env.agents
    # re-placed in the cone relative to the chaser's current pose
    e = env.escapee.pose
    lx, ly = planar_to_local(env.chaser.pose2d(), e.x, e.y)
    assert 2.0 <= math.hypot(lx, ly) <= 3.0
    assert abs(math.degrees(math.atan2(ly, lx))) <= 30.0
    _, rew2, _, _, info2 = env.step({"chaser_0": np.array([-1.0, 0.0]), **STILL})
    assert not info2["chaser_0"]["caught"]
    assert rew2["chaser_0"] == pytest.approx(0.0, abs=1e-12)  # standing still: no distance change


def test_d_min_per_episode_via_reset_options(make_env):
    env = make_env(chaser="unicycle", scenario="cone")
    _, info = env.reset(seed=0, options={"d_min": 0.8})
    assert info["chaser_0"]["d_min"] == 0.8
    env.escapee.pose = Pose2D(0.7, 0.0, 0.0)
    _, _, _, _, info = env.step({"chaser_0": np.array([-1.0, 0.0]), **STILL})
    assert info["chaser_0"]["caught"]
    _, info = env.reset(seed=0)
    assert info["chaser_0"]["d_min"] == 0.5  # back to the default


def test_pursuit_catches_static_targets(make_env):
    from chase_escape.policies.scripted import pursuit

    env = make_env(chaser="unicycle", scenario="cone")
    obs, _ = env.reset(seed=0)
    total = 0.0
    while env.agents:
        obs, rew, _, _, info = env.step(pursuit(obs))
        total += rew["chaser_0"]
    assert info["chaser_0"]["catches"] >= 2
    assert total > info["chaser_0"]["catches"] * 1.0  # bonuses plus positive progress


def test_fall_penalty_is_paid_once_at_the_first_fall(make_env):
    import pybullet as pb

    env = make_env(chaser="laikago", scenario="cone", mode="escape", max_steps=300, fall_penalty=2.5)
    env.reset(seed=0)
    robot = env.chaser
    pb.resetBasePositionAndOrientation(robot.body, (0, 0, 0.3), pb.getQuaternionFromEuler((1.6, 0, 0)),
                                       physicsClientId=robot.cid)  # fmt: skip
    paid = []
    while env.agents:
        _, rewards, _, _, infos = env.step({"chaser_0": np.zeros(12), "escapee_0": np.zeros(2)})
        term = infos["chaser_0"]["reward_fall"]
        if infos["chaser_0"]["fell"]:
            paid.append(term)
        else:
            assert term == 0.0
        parts = ("reward_progress", "reward_catch", "reward_pose", "reward_fall")
        assert rewards["chaser_0"] == pytest.approx(sum(infos["chaser_0"][k] for k in parts))
    assert len(paid) > 10 and paid[0] == -2.5 and all(t == 0.0 for t in paid[1:])  # escape mode runs on


@pytest.mark.parametrize("mode", ["chase", "escape"])
def test_fall_time_penalty_charges_the_episode_time_a_fall_cuts_short(make_env, mode):
    import pybullet as pb

    env = make_env(chaser="laikago", scenario="cone", mode=mode, max_steps=300, action_repeat=2, fall_penalty=1.0,
                   fall_time_penalty=2.0)  # fmt: skip
    env.reset(seed=0)
    robot = env.chaser
    pb.resetBasePositionAndOrientation(robot.body, (0, 0, 0.3), pb.getQuaternionFromEuler((1.6, 0, 0)),
                                       physicsClientId=robot.cid)  # fmt: skip
    while env.agents:
        _, _, _, _, infos = env.step({"chaser_0": np.zeros(12), "escapee_0": np.zeros(2)})
        if infos["chaser_0"]["fell"]:
            break
    step = infos["chaser_0"]["step"]
    rest = (300 - step) * 2 * 0.002 if mode == "chase" else 0.0  # seconds of episode lost (chase mode only)
    assert 0 < step < 300 and infos["chaser_0"]["reward_fall"] == pytest.approx(-(1.0 + 2.0 * rest), abs=1e-12)
    assert (not env.agents) == (mode == "chase")
    with pytest.raises(ValueError, match="fall_time_penalty"):
        make_env(chaser="unicycle", fall_time_penalty=-1)
