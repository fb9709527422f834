"""RLlib: PPO with one policy per agent on chase_escape, through RLlib's PettingZoo wrapper.

Shows RLlib's documented way of taking a PettingZoo ``ParallelEnv``: register a creator that wraps
``chase_escape.parallel_env(...)`` in ``ray.rllib.env.wrappers.pettingzoo_env.ParallelPettingZooEnv``,
then map each agent to a policy (RLModule) of its own: the chaser (5-D observation) and the
escapee (3-D) have different spaces, so they cannot share one. RLlib 2.61's default new API stack
(RLModule, Learner, EnvRunner) is used; sampling runs in the driver (``num_env_runners=0``).

Install::

    pip install torch==2.13.0 && pip install -e ".[clients]"

Tested with ray[rllib] 2.61.0, torch 2.13.0 (CPU), pettingzoo 1.28.0, gymnasium 1.2.2.

Needed for a small, self-contained run:

* ``RAY_AUTH_MODE=disabled`` in the environment before ``import ray`` (Ray 2.61 reads it at import
  and otherwise wants an auth token, which a fresh HOME has none of);
* ``ray.init(num_cpus=2, include_dashboard=False, _temp_dir=...)`` with a short temporary
  directory (Ray's socket paths must stay under the OS limit of ~107 characters), removed after
  ``ray.shutdown()``. Never ``ray stop``: it would end other users' Ray sessions.

Run: ``python docs/examples/clients/rllib_ppo.py``
"""

from __future__ import annotations

import os

os.environ.setdefault("RAY_AUTH_MODE", "disabled")  # before importing ray: read at import time

import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import ray  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig  # noqa: E402
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv  # noqa: E402
from ray.tune.registry import register_env  # noqa: E402

import chase_escape  # noqa: E402

ENV_KWARGS = {"chaser": "unicycle", "scenario": "learned", "max_steps": 100, "action_repeat": 10}
AGENTS = ("chaser_0", "escapee_0")


def make_config() -> PPOConfig:
    """PPO on the registered "chase" env, one RLModule per agent, tiny batches."""
    return (
        PPOConfig()
        .environment("chase")
        .env_runners(num_env_runners=0, rollout_fragment_length=200)
        .learners(num_learners=0)
        .multi_agent(policies=set(AGENTS), policy_mapping_fn=lambda agent_id, episode, **kwargs: agent_id)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64]))
        .training(train_batch_size_per_learner=200, minibatch_size=100, num_epochs=2, lr=3e-4)
        .debugging(seed=0)
    )


def main(tmp_dir: str | None = None, iterations: int = 2) -> dict:
    """Train for ``iterations``; Ray's session files go in a new directory under ``tmp_dir``
    (default: the system's temporary directory), removed at the end."""
    ray_dir = tempfile.mkdtemp(prefix="ce-rl-", dir=tmp_dir)
    register_env("chase", lambda cfg: ParallelPettingZooEnv(chase_escape.parallel_env(**ENV_KWARGS)))
    ray.init(num_cpus=2, include_dashboard=False, _temp_dir=ray_dir, log_to_driver=False)
    try:
        algo = make_config().build_algo()
        for _ in range(iterations):
            result = algo.train()
        runners = result["env_runners"]
        out = {
            "iterations": result["training_iteration"],
            "env_steps": runners["num_env_steps_sampled_lifetime"],
            "episode_return_mean": runners.get("episode_return_mean", float("nan")),
        }
        for agent, value in runners.get("agent_episode_returns_mean", {}).items():
            out[f"{agent}_return_mean"] = value
        algo.stop()
    finally:
        ray.shutdown()
        shutil.rmtree(ray_dir, ignore_errors=True)
    return out


if __name__ == "__main__":
    t0 = time.perf_counter()
    res = main()
    numbers = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in res.items())
    print(f"rllib_ppo: {numbers} in {time.perf_counter() - t0:.1f} s OK")
