"""Malformed input raises a clear error naming the agent, and the env stays usable."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import chase_escape

GOOD = {"chaser_0": np.zeros(2), "escapee_0": np.zeros(2)}

BAD_ACTIONS = [
    ({"chaser_0": np.array([np.nan, 0.0])}, ValueError, r"chaser_0: expected finite"),
    ({"escapee_0": np.array([np.inf, 0.0])}, ValueError, r"escapee_0: expected finite"),
    # a NaN after an in-range value, which min / max alone would pass over
    ({"chaser_0": np.array([0.5, np.nan], dtype=np.float32)}, ValueError, r"chaser_0: expected finite"),
    ({"escapee_0": np.array([0.0, -np.inf])}, ValueError, r"escapee_0: expected finite"),
    (
        {"chaser_0": np.zeros(3)},
        ValueError,
        r"chaser_0: expected an action of shape \(2,\), got shape \(3,\)",
    ),
    ({"escapee_0": np.zeros((1, 2))}, ValueError, r"escapee_0: expected an action of shape"),
    ({"chaser_0": np.array(["a", "b"])}, TypeError, r"chaser_0: expected a real-valued action"),
    ({"escapee_0": np.array([1 + 1j, 0])}, TypeError, r"escapee_0: expected a real-valued action"),
    ({"escapee_0": None}, TypeError, r"escapee_0: expected a real-valued action"),
]


@pytest.fixture
def env(make_env):
    env = make_env(chaser="unicycle", scenario="cone", max_steps=20)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("patch,error,message", BAD_ACTIONS)
def test_bad_action_raises_and_leaves_env_usable(env, patch, error, message):
    before = (env.steps, env.chaser.pose, env.escapee.pose)
    with pytest.raises(error, match=message):
        env.step({**GOOD, **patch})
    assert (env.steps, env.chaser.pose, env.escapee.pose) == before
    obs, *_ = env.step(GOOD)
    assert env.steps == 1 and np.isfinite(obs["chaser_0"]).all()


def test_missing_and_unknown_agents(env):
    with pytest.raises(KeyError, match=r"missing \['escapee_0'\]"):
        env.step({"chaser_0": np.zeros(2)})
    with pytest.raises(KeyError, match=r"unknown \['chaser_1'\]"):
        env.step({**GOOD, "chaser_1": np.zeros(2)})
    with pytest.raises(TypeError, match="expected a dict"):
        env.step([np.zeros(2), np.zeros(2)])
    env.step(GOOD)


def test_out_of_range_actions_are_clipped(env):
    env.step({"chaser_0": np.array([7.0, -9.0]), "escapee_0": np.zeros(2)})
    assert (env.chaser.v, env.chaser.omega) == (3.0, -1.5)


def test_step_before_reset_and_after_the_end(make_env):
    env = make_env(chaser="unicycle", max_steps=3)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(GOOD)
    env.reset(seed=0)
    for _ in range(3):
        env.step(GOOD)
    with pytest.raises(RuntimeError, match="episode is over \\(time limit at step 3\\)"):
        env.step(GOOD)
    env.reset(seed=0)
    env.step(GOOD)


def test_bad_constructor_and_reset_arguments(make_env):
    with pytest.raises(ValueError, match="chaser: expected one of"):
        chase_escape.parallel_env(chaser="spot")
    with pytest.raises(ValueError, match="mode: expected one of"):
        chase_escape.parallel_env(chaser="unicycle", mode="flee")
    env = make_env(chaser="unicycle")
    with pytest.raises(ValueError, match="d_min: expected a positive finite"):
        env.reset(options={"d_min": -1})
    with pytest.raises(TypeError, match="d_min: expected a positive number"):
        env.reset(options={"d_min": "far"})
    with warnings.catch_warnings():  # other keys are ignored, as Gymnasium envs do (PettingZoo's tests pass one)
        warnings.simplefilter("error")
        env.reset(options={"options": 1})
    assert env.d_min == env.default_d_min
    env.step(GOOD)


BAD_KEYWORDS = [({"d_min": -1.0}, "d_min: expected a positive finite"),
                ({"d_min": "far"}, "d_min: expected a positive"),
                ({"fall_penalty": -5}, "fall_penalty: expected a finite number >= 0"),
                ({"fall_time_penalty": float("nan")}, "fall_time_penalty: expected"),
                ({"max_steps": 2.5}, "max_steps: expected an integer >= 1"), ({"max_steps": 0}, "max_steps: expected"),
                ({"action_repeat": 0}, "action_repeat: expected an integer >= 1"),
                ({"action_repeat": 2.5}, "action_repeat: expected an integer >= 1"),
                ({"mode": "flee"}, "mode: expected one of")]  # fmt: skip


BAD_GAME_ONLY = [({"catch_bonus": float("inf")}, "catch_bonus: expected a finite number"),
                 ({"num_solver_iterations": 0}, "num_solver_iterations: expected an integer >= 1"),
                 ({"progress_discount": "all"}, "progress_discount: expected one of"),
                 ({"scenario": "maze"}, "scenario: expected one of")]  # fmt: skip


def _apis(chaser):
    """Every API of the game that takes its keywords, built with ``chaser`` and ``bad``."""
    from chase_escape.single_agent.vector import ChaserVectorEnv
    from chase_escape.single_agent.wrappers import ChaserEnv, EscapeeEnv

    return {
        "parallel_env": lambda **bad: chase_escape.parallel_env(chaser=chaser, **bad),
        "env": lambda **bad: chase_escape.env(chaser=chaser, **bad),
        "BatchedParallelEnv": lambda **bad: chase_escape.BatchedParallelEnv(2, chaser=chaser, **bad),
        "ChaserEnv": lambda **bad: ChaserEnv(chaser=chaser, **bad),
        "EscapeeEnv": lambda **bad: EscapeeEnv("pursuit", chaser=chaser, **bad),
        "ChaserVectorEnv": lambda **bad: ChaserVectorEnv(2, chaser=chaser, **bad),
    }


@pytest.mark.parametrize("chaser", ["unicycle", "agile"])
@pytest.mark.parametrize("bad, message", BAD_KEYWORDS + BAD_GAME_ONLY)
def test_every_api_of_the_game_refuses_what_parallel_env_refuses_with_the_same_message(chaser, bad, message):
    with pytest.raises((ValueError, TypeError), match=message) as single:
        chase_escape.parallel_env(chaser=chaser, **bad)
    for name, build in _apis(chaser).items():
        with pytest.raises((ValueError, TypeError), match=message) as other:
            build(**bad)
        assert (str(other.value), type(other.value)) == (str(single.value), type(single.value)), name


def test_the_dotbot_keyword_is_refused_alike_where_escapee_names_the_dotbot():
    """``escapee`` is the dot-bot's config for the game; ``ChaserEnv`` / ``ChaserVectorEnv`` take
    ``escapee`` as the opponent policy instead (docs/env.md), so they are left out here."""
    message = "escapee: expected a DotBotConfig or None, got 'fast'"
    for name, build in _apis("agile").items():
        if name.startswith("Chaser"):
            continue
        with pytest.raises(TypeError, match=message):
            build(escapee="fast")


@pytest.mark.parametrize("bad, message", BAD_KEYWORDS[:-1])  # the trainer picks the mode itself
def test_the_trainer_configs_refuse_the_env_keywords_the_env_refuses_with_the_same_message(bad, message):
    from chase_escape_baselines.actor_critic.trainer import MATD3Config
    from chase_escape_baselines.cmaes.config import CMAESConfig
    from chase_escape_baselines.sb3.trainer import SB3Config

    with pytest.raises((ValueError, TypeError), match=message) as single:
        chase_escape.parallel_env(chaser="unicycle", **bad)
    for config in (CMAESConfig, MATD3Config, SB3Config):
        with pytest.raises((ValueError, TypeError), match=message) as other:
            config(chaser="unicycle", **bad)
        assert str(other.value) == str(single.value), config.__name__


def test_an_unknown_game_keyword_names_the_api_and_the_keywords_it_takes():
    with pytest.raises(TypeError, match=r"ChaseEscapeEnv: unexpected keyword 'dmin'; expected some of \['chaser'"):
        chase_escape.parallel_env(chaser="unicycle", dmin=0.6)
    with pytest.raises(TypeError, match=r"BatchedGame: unexpected keyword 'dmin'"):
        chase_escape.BatchedParallelEnv(2, dmin=0.6)


def test_physics_blow_up_never_yields_nan(make_env):
    import pybullet as p

    env = make_env(chaser="laikago", scenario="cone")
    env.reset(seed=0)
    cid = env.world.client
    p.resetBaseVelocity(env.chaser.body, (1e300, 1e300, 1e300), (1e300, 0, 0), physicsClientId=cid)
    env.chaser.read_state()
    act = {"chaser_0": np.zeros(12), "escapee_0": np.zeros(2)}
    obs, rew, term, _, info = env.step(act)
    assert info["chaser_0"]["physics_error"] and term["chaser_0"] and env.agents == []
    assert np.isfinite(obs["chaser_0"]).all() and rew == {"chaser_0": 0.0, "escapee_0": 0.0}
    env.reset(seed=0)  # a reset recovers the world
    obs, _, _, _, info = env.step(act)
    assert np.isfinite(obs["chaser_0"]).all() and not info["chaser_0"]["physics_error"]
    assert 0.45 < env.chaser.position[2] < 0.53
