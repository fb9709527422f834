"""PettingZoo's own checkers on every scenario x chaser robot, and the AEC view."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import chase_escape
from chase_escape.robots import CHASERS
from chase_escape.scenarios import SCENARIOS

CASES = [(c, s) for c in sorted(CHASERS) for s in sorted(SCENARIOS)]


@pytest.mark.parametrize("chaser,scenario", CASES)
def test_parallel_api(make_env, chaser, scenario):
    env = make_env(chaser=chaser, scenario=scenario, max_steps=300)
    parallel_api_test(env, num_cycles=400)


@pytest.mark.parametrize("chaser,scenario", CASES)
def test_parallel_seed(chaser, scenario):
    envs = []

    def env_fn():
        envs.append(chase_escape.parallel_env(chaser=chaser, scenario=scenario, max_steps=200))
        return envs[-1]

    parallel_seed_test(env_fn, num_cycles=200)
    for env in envs:
        env.close()


def test_aec_view_passes_api_test():
    aec = chase_escape.env(chaser="unicycle", scenario="learned", max_steps=100)
    api_test(aec, num_cycles=150)
    aec.close()


def test_agents_and_spaces(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    assert env.possible_agents == ["chaser_0", "escapee_0"]
    assert env.observation_space("chaser_0").shape == (27,)
    assert env.action_space("chaser_0").shape == (12,)
    assert env.observation_space("escapee_0").shape == (3,)
    assert env.action_space("escapee_0").shape == (2,)
    for agent in env.possible_agents:
        space = env.action_space(agent)
        assert np.all(space.low == -1) and np.all(space.high == 1)
    obs, _ = env.reset(seed=0)
    assert env.state().shape == env.state_space.shape == (41,)
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())


def test_unicycle_spaces(make_env):
    env = make_env(chaser="unicycle")
    assert env.observation_space("chaser_0").shape == (5,)
    assert env.action_space("chaser_0").shape == (2,)
    env.reset(seed=0)
    assert env.state().shape == (9,)
