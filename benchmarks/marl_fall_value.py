"""Does the paper's reward pay an actor-critic chaser to fall? The discounted return that a chaser
(scripted pursuit, or an untrained actor) goes on to earn from each state it visits, against the
return of falling there.

In ``chase`` mode a fall ends the episode, so falling at step ``t`` is worth that step's reward and
nothing after it (minus any fall term). Continuing with scripted pursuit is worth its discounted
return-to-go ``G_t = sum_k gamma^k r_{t+k}`` (its own later falls included, a fall ending the sum).
Where pursuit's ``G_t`` is above what a fall there pays, falling is not the best action at that
state for a learner with that ``gamma``: pursuit is one of the policies it could follow, so the
optimal value is at least ``G_t``. Where an untrained actor's ``G_t`` is below it, a learner that
compares falling with going on as it is (what its critic estimates early in training) is paid to
fall. The states are those the chaser visits in the first ``--horizon-steps`` of its episodes
(the actor-critics' 4-s training episodes), on the agile chaser against ``flee`` in the training
scenario; each return is summed over a 20-s episode, far past gamma's horizon (0.99^800 <
0.001), so the 4-s time limit, which the trainers bootstrap through, does not cut it.

    python benchmarks/marl_fall_value.py [--chaser pursuit|untrained] [--episodes 100] \\
        [--gammas 0.99,0.995,0.998] [--fall-penalty 0]

Prints, per ``gamma``, the share of states where falling pays at least as much as going on,
the smallest margin ``G_t - (falling's return)`` over every state and over the episodes' first
states, and its 1 % and 10 % quantiles.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from chase_escape.core.records import CHASER
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.mlp import MLPPolicy
from chase_escape.runtime.rollouts import play

#: the actor-critics' training env (their defaults on the agile chaser), with 20-s episodes
ENV = {"chaser": "agile", "scenario": "learned", "mode": "chase", "max_steps": 1000, "action_repeat": 10}


def discounted_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = r_t + gamma G_{t+1}`` for every step of one episode (0 after its end)."""
    out = np.empty(len(rewards))
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


def chaser_policy(name: str) -> Any:
    """``pursuit`` (scripted) or ``untrained`` (the actor-critics' random-init actor of seed 0, as
    benchmarks/marl_fall_protocol.py's reference row)."""
    if name == "pursuit":
        return "pursuit"
    if name == "untrained":
        return MLPPolicy.random(5, 2, np.random.default_rng(0), 0.1)
    raise SystemExit(f"--chaser: expected pursuit or untrained, got {name!r}")


def chaser_episodes(chaser: Any, episodes: int, seed: int = 0) -> list[np.ndarray]:
    """The chaser's rewards in each of ``episodes`` episodes against ``flee``."""
    env = ChaseEscapeEnv(**ENV)
    try:
        return [np.array([t.rewards[CHASER] for t in play(env, chaser, "flee", seed=seed + i)])
                for i in range(episodes)]  # fmt: skip
    finally:
        env.close()


def fall_margins(rewards: list[np.ndarray], gamma: float, fall_penalty: float, horizon_steps: int) -> dict:
    """Margins ``G_t - (r_t - fall_penalty)`` of pursuing on over falling at each visited state of
    the first ``horizon_steps`` of every episode (falling at ``t`` still collects ``r_t``'s progress;
    the margin is then ``gamma G_{t+1} + fall_penalty``)."""
    margins, first = [], []
    for r in rewards:
        g = discounted_to_go(r, gamma)
        n = min(horizon_steps, len(r))
        m = g[:n] - (r[:n] - fall_penalty)
        margins.append(m)
        first.append(m[0])
    m_all, m_first = np.concatenate(margins), np.array(first)
    return {"states": int(m_all.size), "falling_pays_share": float((m_all <= 0).mean()),
            "min_margin": float(m_all.min()), "q01_margin": float(np.quantile(m_all, 0.01)),
            "q10_margin": float(np.quantile(m_all, 0.1)), "median_margin": float(np.median(m_all)),
            "min_margin_first_state": float(m_first.min()),
            "median_margin_first_state": float(np.median(m_first))}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chaser", default="pursuit", help="pursuit (scripted) or untrained (a random-init actor)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--gammas", default="0.99,0.995,0.998")
    parser.add_argument("--fall-penalty", type=float, default=0.0)
    parser.add_argument("--horizon-steps", type=int, default=200, help="states of the first this many steps")
    args = parser.parse_args()
    rewards = chaser_episodes(chaser_policy(args.chaser), args.episodes)
    result = {"env": ENV, "chaser": args.chaser, "episodes": args.episodes, "fall_penalty": args.fall_penalty,
              "mean_length": float(np.mean([len(r) for r in rewards])),
              "by_gamma": {g: fall_margins(rewards, float(g), args.fall_penalty, args.horizon_steps)
                           for g in args.gammas.split(",")}}  # fmt: skip
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
