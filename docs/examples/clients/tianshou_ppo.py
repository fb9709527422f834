"""Tianshou: PPO with one policy per agent on chase_escape, through ``tianshou.env.PettingZooEnv``.

Shows Tianshou 2.1's documented PettingZoo route: the AEC view ``chase_escape.env(...)`` wrapped in
``tianshou.env.PettingZooEnv``, a ``MultiAgentOnPolicyAlgorithm`` holding one ``PPO`` per agent,
trained by ``run_training(OnPolicyTrainerParams(...))`` for a few short epochs, then one test
collection.

Workaround: Tianshou's ``PettingZooEnv`` requires identical observation (and action) spaces for all
agents, but the chaser sees 5 numbers and the escapee 3. ``supersuit.pad_observations_v0`` pads the
escapee's observation with zeros to 5-D (both policies then take a 5-D input). The action spaces
already agree for the kinematic chasers (``Box(-1, 1, (2,))``); the Laikago chaser (12-D actions)
would also need ``supersuit.pad_action_space_v0``.

Caveat (Tianshou's AEC design, not chase_escape): Tianshou stores one transition per AEC step and
credits the acting agent with ``env.rewards`` right after its step. chase_escape is a simultaneous
game, and PettingZoo's ``parallel_to_aec`` pays both rewards when the *last* agent (the escapee)
acts, clearing them at the first agent's step; so the chaser's PPO trains on zero rewards, and the
``obs_next`` of a transition is the other agent's observation. The returns reported here (from
the collector, summed over the whole episode) are right; for actually training the chaser on a
simultaneous game use a parallel-API client (RLlib, BenchMARL/TorchRL).

Install::

    pip install torch==2.13.0 && pip install -e ".[clients]"

Tested with tianshou 2.1.0, supersuit 3.11.0, torch 2.13.0 (CPU), pettingzoo 1.28.0.

Run: ``python docs/examples/clients/tianshou_ppo.py``
"""

from __future__ import annotations

import time

import numpy as np
import supersuit
import torch
from tianshou.algorithm import PPO
from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy
from tianshou.algorithm.multiagent.marl import MultiAgentOnPolicyAlgorithm
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Collector, CollectStats, VectorReplayBuffer
from tianshou.env import DummyVectorEnv, PettingZooEnv
from tianshou.trainer import OnPolicyTrainerParams
from tianshou.utils.net.common import Net
from tianshou.utils.net.continuous import ContinuousActorProbabilistic, ContinuousCritic
from torch.distributions import Independent, Normal

import chase_escape

ENV_KWARGS = {"chaser": "unicycle", "scenario": "learned", "max_steps": 100, "action_repeat": 10}


def make_env() -> PettingZooEnv:
    """The AEC view, observations zero-padded to a common 5-D box, as Tianshou's PettingZoo env."""
    return PettingZooEnv(supersuit.pad_observations_v0(chase_escape.env(**ENV_KWARGS)))


def make_ppo(env: PettingZooEnv) -> PPO:
    """One agent's PPO: Gaussian actor and critic, two 64-unit layers each."""
    obs_dim, act_shape = env.observation_space.shape, env.action_space.shape
    actor = ContinuousActorProbabilistic(
        preprocess_net=Net(state_shape=obs_dim, hidden_sizes=[64, 64], activation=torch.nn.Tanh),
        action_shape=act_shape, unbounded=True,  # the policy clips its Gaussian samples into [-1, 1]
    )  # fmt: skip
    critic = ContinuousCritic(preprocess_net=Net(state_shape=obs_dim, hidden_sizes=[64, 64], activation=torch.nn.Tanh))

    def dist(loc_scale: tuple[torch.Tensor, torch.Tensor]) -> Independent:
        loc, scale = loc_scale
        return Independent(Normal(loc, scale), 1)

    policy = ProbabilisticActorPolicy(
        actor=actor, dist_fn=dist, action_space=env.action_space, action_scaling=True, action_bound_method="clip"
    )
    return PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=3e-4), gamma=0.99)


def main(tmp_dir: str | None = None, epochs: int = 2) -> dict:
    """Train for ``epochs`` of 400 AEC steps (200 joint steps); ``tmp_dir`` is unused (no logger,
    nothing is written). Returns the epochs, AEC steps (two per joint step), updates, and each
    agent's mean test return (over 2 episodes)."""
    np.random.seed(0)
    torch.manual_seed(0)
    env = make_env()  # for the spaces and the agent order
    algorithm = MultiAgentOnPolicyAlgorithm(algorithms=[make_ppo(env) for _ in env.agents], env=env)
    train_envs = DummyVectorEnv([make_env, make_env])
    train_envs.seed(0)
    train_collector = Collector[CollectStats](algorithm, train_envs, VectorReplayBuffer(1000, len(train_envs)))
    stats = algorithm.run_training(
        OnPolicyTrainerParams(
            training_collector=train_collector, max_epochs=epochs, epoch_num_steps=400,
            collection_step_num_env_steps=400, batch_size=100, update_step_num_repetitions=2,
            multi_agent_return_reduction=lambda returns: returns.sum(axis=1), show_progress=False, verbose=False,
        )
    )  # fmt: skip
    test_envs = DummyVectorEnv([make_env])
    test_envs.seed(1)
    test = Collector[CollectStats](algorithm, test_envs).collect(n_episode=2, reset_before_collect=True)
    returns = test.returns.mean(axis=0)  # (agents,): each agent's return, in env.agents order
    train_envs.close()
    test_envs.close()
    result = {"epochs": epochs, "aec_steps": stats.train_step, "updates": stats.update_step}
    result.update({f"{agent}_test_return": float(r) for agent, r in zip(env.agents, returns)})
    env.close()
    return result


if __name__ == "__main__":
    t0 = time.perf_counter()
    out = main()
    numbers = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in out.items())
    print(f"tianshou_ppo: {numbers} in {time.perf_counter() - t0:.1f} s OK")
