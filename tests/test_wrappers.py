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


def test_chaser_parallel_env_passes_pettingzoo_and_plays_the_chaser_env_episode():
    from pettingzoo.test import parallel_api_test

    from chase_escape import ChaserParallelEnv

    env = ChaserParallelEnv(escapee="flee", chaser="agile", max_steps=60)
    parallel_api_test(env, num_cycles=200)
    view = ChaserEnv(escapee="flee", chaser="agile", max_steps=60)
    rng = np.random.default_rng(3)
    obs, _ = env.reset(seed=11)
    ref, _ = view.reset(seed=11)
    np.testing.assert_array_equal(obs["chaser_0"], ref)
    while env.agents:
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, rew, term, trunc, info = env.step({"chaser_0": action})
        ref, ref_rew, ref_term, ref_trunc, ref_info = view.step(action)
        np.testing.assert_array_equal(obs["chaser_0"], ref)
        assert (rew["chaser_0"], term["chaser_0"], trunc["chaser_0"]) == (ref_rew, ref_term, ref_trunc)
        assert "escapee" not in info["chaser_0"] and info["chaser_0"]["caught"] == ref_info["caught"]
    assert env.state().shape == env.state_space.shape
    with pytest.raises(KeyError, match="expected a dict with the one agent 'chaser_0', got \\['escapee_0'\\]"):
        env.reset(seed=0)
        env.step({"escapee_0": np.zeros(2)})
    env.step({"chaser_0": np.zeros(2, np.float32)})  # still usable
    env.close()
    view.close()


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [("chase_escape/Chaser-v0", {"chaser": "agile", "escapee": "flee"}),
     ("chase_escape/Escapee-v0", {"chaser_policy": "pursuit", "chaser": "unicycle"})],
)  # fmt: skip
def test_gymnasium_ids_make_the_views_and_pass_gymnasiums_checker(env_id, kwargs):
    import subprocess
    import sys

    import gymnasium

    env = gymnasium.make(env_id, max_steps=50, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
    assert type(env.unwrapped) is {"chase_escape/Chaser-v0": ChaserEnv, "chase_escape/Escapee-v0": EscapeeEnv}[env_id]
    env.close()
    # as a CleanRL script names it: Gymnasium first, then the package, then the id
    code = f"import gymnasium, chase_escape; gymnasium.make({env_id!r}, **{kwargs!r}).reset(seed=0); print('made')"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "made\n"
