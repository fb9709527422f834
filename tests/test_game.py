"""The game on plain arrays (chase_escape.envs.game), driven through its public surface, and the
PettingZoo adapter over it: the same episode either way."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from chase_escape import rollout
from chase_escape.core.geometry import Pose2D
from chase_escape.core.keywords import GameKeywords
from chase_escape.envs.game import ChaseEscapeGame
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.scripted import pursuit_action
from chase_escape.robots import chaser_config

STILL = np.zeros(2)


def _game(scenario="cone", **kw):
    return ChaseEscapeGame(chaser_config("unicycle"), GameKeywords(chaser="unicycle", scenario=scenario, **kw))


def test_the_adapter_plays_the_games_episode_step_for_step():
    env = ChaseEscapeEnv(chaser="unicycle", scenario="cone", max_steps=1000)
    game = _game("cone", max_steps=1000)
    obs, _ = env.reset(seed=4)
    first = game.reset(np.random.default_rng(4))
    np.testing.assert_array_equal(obs["chaser_0"], first.chaser_obs)
    while env.agents:
        action = pursuit_action(obs["chaser_0"])
        obs, rew, term, trunc, info = env.step({"chaser_0": action, "escapee_0": STILL})
        out = game.step(action, STILL)
        assert (rew["chaser_0"], info["chaser_0"]["distance"]) == (out.chaser_reward, out.distance)
        assert (term["chaser_0"], trunc["chaser_0"], info["chaser_0"]["caught"]) == (out.terminated, out.truncated,
                                                                                     out.caught)  # fmt: skip
    assert out.end_reason is not None and env.end_reason == f"{out.end_reason} at step {out.step}"
    assert game.catches == env.catches >= 1


def test_a_catch_re_places_the_escapee_and_the_next_progress_starts_there():
    game = _game("cone", d_min=0.5)
    game.reset(np.random.default_rng(0))
    game.place_escapee(Pose2D(0.3, 0.0, 0.0))
    assert game.previous_distance == pytest.approx(0.3)
    out = game.step(np.array([-1.0, 0.0]), STILL)  # standing still
    assert out.caught and out.replaced and out.end_reason is None and out.catches == 1
    assert out.distance == pytest.approx(0.3) and out.chaser_terms["reward_catch"] == 1.0
    assert 2.0 <= game.distance() <= 3.0 == pytest.approx(3.0)  # the cone's 2-3 m
    assert game.previous_distance == game.distance()  # the jump is never rewarded
    assert out.escapee_pose == game.escapee.pose


def _play(game, act, seed=1):
    out = game.reset(np.random.default_rng(seed))
    while out.end_reason is None:
        out = game.step(act(out.chaser_obs), STILL)
    return out


def test_sine_ends_at_a_catch_and_when_the_target_gets_away():
    game = _game("sine")  # the target runs at 2 m/s along its curve, starting 2 m ahead
    caught = _play(game, pursuit_action)  # 3 m/s straight at it
    assert caught.caught and not caught.replaced and caught.end_reason == "escapee caught" and caught.terminated
    assert caught.distance <= 0.5 and caught.catches == 1
    away = _play(game, lambda obs: np.array([-1.0, 0.0]))  # standing still
    assert away.escaped and away.end_reason == "escapee escaped" and away.distance > 3.0 and away.catches == 0


def test_time_limit_truncates():
    game = _game("cone", max_steps=3)
    game.reset(np.random.default_rng(0))
    reasons = [game.step(np.array([-1.0, 0.0]), STILL).end_reason for _ in range(3)]
    assert reasons == [None, None, "time limit"]
    assert game.state()[-1] == pytest.approx(1.0)  # step / max_steps


def test_headless_laikago_loads_no_visual_meshes_and_plays_the_same_episode():
    rng = np.random.default_rng(2)
    policy_weights = rng.normal(0, 0.3, (12, 27))

    def policy(obs):
        return np.tanh(policy_weights @ obs)

    headless = ChaseEscapeEnv(chaser="laikago", scenario="cone", max_steps=300)
    drawn = ChaseEscapeEnv(chaser="laikago", scenario="cone", max_steps=300, render_mode="rgb_array")

    def meshes(env):  # PyBullet shows the collision meshes where the visual ones were not loaded
        data = p.getVisualShapeData(env.chaser.body, physicsClientId=env.world.client)
        return {row[4].decode().rsplit("/", 1)[-1] for row in data} - {""}

    assert "chassis_zup.obj" in meshes(drawn) and meshes(headless).isdisjoint(meshes(drawn))
    a, b = (rollout(e, policy, seed=3, record=True) for e in (headless, drawn))
    assert a.returns == b.returns and a.length == b.length and a.fall_step == b.fall_step
    np.testing.assert_array_equal(a.trajectory["distance"], b.trajectory["distance"])
    assert not math.isnan(a.returns["chaser_0"])
