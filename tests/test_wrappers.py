"""The single-agent Gymnasium views pass Gymnasium's checker and draw escapees / d_min per episode."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from chase_escape import ChaserEnv, EscapeeEnv


@pytest.mark.parametrize("chaser", ["unicycle", "laikago"])
def test_chaser_env_passes_check_env(chaser):
    env = ChaserEnv(escapee=["flee", "circle"], chaser=chaser, max_steps=100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # check_env warns about the unbounded observation box
        check_env(env, skip_render_check=True)
    env.close()


def test_escapee_env_passes_check_env():
    env = EscapeeEnv(chaser_policy="pursuit", chaser="unicycle", max_steps=100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.close()


def test_ensemble_draws_escapees_per_episode_reproducibly():
    env = ChaserEnv(escapee=["static", "flee", "circle", "random"], chaser="unicycle", max_steps=5)
    names = [env.reset(seed=s)[1]["escapee"] for s in range(20)]
    assert set(names) == {"static", "flee", "circle", "random"}
    assert names == [env.reset(seed=s)[1]["escapee"] for s in range(20)]
    env.close()


def test_chaser_env_reward_is_the_chaser_reward():
    env = ChaserEnv(escapee="flee", chaser="unicycle")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([1.0, 0.0]))
    assert reward == pytest.approx(info["reward_progress"] + info["reward_catch"] + info["reward_pose"])
    env.close()


def test_escapee_env_draws_d_min_in_the_papers_range():
    env = EscapeeEnv(chaser_policy="pursuit", chaser="unicycle", max_steps=5)
    d_mins = [env.reset(seed=s)[1]["d_min"] for s in range(50)]
    assert min(d_mins) > 0.5 and max(d_mins) <= 1.0 and len(set(d_mins)) == 50
    assert env.game.mode == "escape"
    env.close()


def test_still_scenario_with_a_moving_escapee_is_refused():
    with pytest.raises(ValueError, match="keeps the escapee still"):
        ChaserEnv(escapee="flee", chaser="unicycle", scenario="cone")
