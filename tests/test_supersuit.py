"""SuperSuit's wrappers on the env, as PettingZoo users prepare envs (docs/marl.md)."""

from __future__ import annotations

import numpy as np
import supersuit as ss

import chase_escape


def _env(**kw):
    return chase_escape.parallel_env(chaser="unicycle", scenario="learned", max_steps=40, **kw)


def test_frame_stack_dtype_and_clip_actions():
    env = ss.clip_actions_v0(ss.dtype_v0(ss.frame_stack_v1(_env(), 3), np.float64))
    obs, _ = env.reset(seed=0)
    assert obs["chaser_0"].shape == (15,) and obs["escapee_0"].shape == (9,) and obs["chaser_0"].dtype == np.float64
    plain = _env()
    first, _ = plain.reset(seed=0)
    np.testing.assert_array_equal(obs["chaser_0"][-5:], first["chaser_0"])  # the newest frame last
    assert not obs["chaser_0"][:10].any()  # the two older frames start empty
    steps = 0
    while env.agents:  # actions far outside the box: clipped by the wrapper, not refused
        obs, *_ = env.step({a: np.full(2, 5.0) for a in env.agents})
        steps += 1
    assert steps == 40 and obs["chaser_0"].shape == (15,)


def test_pad_and_vectorise_into_sb3_ppo():
    from stable_baselines3 import PPO

    env = ss.pad_action_space_v0(ss.pad_observations_v0(_env()))
    assert env.observation_space("escapee_0").shape == env.observation_space("chaser_0").shape == (5,)
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0, base_class="stable_baselines3")
    assert vec.num_envs == 4  # 2 copies x 2 agents, one shared policy
    model = PPO(
        "MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=1, verbose=0
    )  # seed=: SuperSuit's VecEnv has no seed()
    model.learn(128)
    assert model.num_timesteps >= 128
    vec.close()


def test_normalize_obs_maps_the_finite_boxes_into_the_unit_interval():
    env = ss.normalize_obs_v0(_env())
    obs, _ = env.reset(seed=0)
    plain = _env()
    raw, _ = plain.reset(seed=0)
    box = plain.observation_space("chaser_0")
    expected = (raw["chaser_0"] - box.low) / (box.high - box.low)
    np.testing.assert_allclose(obs["chaser_0"], expected, rtol=1e-6)
    while env.agents:
        obs, *_ = env.step({a: np.array([1.0, 0.3]) for a in env.agents})
        assert all(((o >= 0.0) & (o <= 1.0)).all() for o in obs.values())
