"""MADDPG / MATD3 data collection, one episode at a time in the single env (``num_envs=0``) against
N episodes side by side in the batched game (``num_envs=N``), and gradient updates per second, in
one run: env steps per second of collection alone (the noisy actors through ``play`` /
``play_batch``, the transitions stored in the replay buffer, no updates), with the ratio to the
single env.

    python benchmarks/marl_collection.py [--steps 20000] [--num-envs 64,256] [--updates 300]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from chase_escape.runtime.batched_rollout import Batched, play_batch
from chase_escape.runtime.rollouts import play
from chase_escape_baselines.actor_critic.learner import NoisyActor
from chase_escape_baselines.actor_critic.trainer import MATD3Trainer, config_for


def single_env_sps(trainer: MATD3Trainer, steps: int) -> float:
    s, cfg = trainer.state, trainer.cfg
    n, t0 = 0, time.perf_counter()
    while n < steps:
        chaser = NoisyActor(s.learner.nets["chaser_0"].actor, cfg.exploration_noise, s.rng, False)
        for i, t in enumerate(play(trainer.env, chaser, trainer._escapee_for_play(noisy=True), seed=n,
                                   with_state=True)):  # fmt: skip
            s.buffer.add_transition(t, first=i == 0)
            n += 1
    return n / (time.perf_counter() - t0)


def batched_sps(trainer: MATD3Trainer, steps: int) -> float:
    s, cfg = trainer.state, trainer.cfg
    assert trainer.game is not None
    n, t0 = 0, time.perf_counter()
    while n < steps:
        chaser = Batched(NoisyActor(s.learner.nets["chaser_0"].actor, cfg.exploration_noise, s.rng, False))
        seeds = list(range(n, n + cfg.num_envs))
        for i, t in enumerate(play_batch(trainer.game, chaser, trainer._escapee_for_batch(False), seeds,
                                         with_state=True)):  # fmt: skip
            n += s.buffer.add_batch(t, first=i == 0)
    return n / (time.perf_counter() - t0)


def updates_per_second(trainer: MATD3Trainer, updates: int, batch: int) -> float:
    s = trainer.state
    t0 = time.perf_counter()
    for _ in range(updates):
        s.learner.update(s.buffer.sample(batch, s.rng))
    return updates / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="env steps collected per measurement")
    parser.add_argument("--num-envs", default="64,256")
    parser.add_argument("--updates", type=int, default=300)
    args = parser.parse_args()
    sizes = [int(n) for n in args.num_envs.split(",")]
    print(f"{'algo':7s} {'chaser':9s} {'escapee':8s} {'collection':>16s} {'env steps/s':>12s} {'x single':>9s} "
          f"{'updates/s (batch 256)':>22s}")  # fmt: skip
    for chaser in ("unicycle", "agile"):
        for algo, learns in (("maddpg", True), ("matd3", False)):
            escapee = "actor" if learns else "flee"
            task = {"chaser": chaser, "escapee_learns": learns, "escapee": "flee", "buffer_size": 2 * args.steps}
            single = MATD3Trainer(algo, config_for(algo, **task), tempfile.mkdtemp(prefix="ce-marl-"))
            base = single_env_sps(single, args.steps)
            ups = updates_per_second(single, args.updates, 256)
            single.close()
            print(f"{algo:7s} {chaser:9s} {escapee:8s} {'single env':>16s} {base:12.0f} {1.0:9.1f} {ups:22.1f}")
            for n in sizes:
                tr = MATD3Trainer(algo, config_for(algo, **task, num_envs=n), tempfile.mkdtemp(prefix="ce-marl-"))
                sps = batched_sps(tr, args.steps)
                tr.close()
                print(f"{algo:7s} {chaser:9s} {escapee:8s} {f'batched N={n}':>16s} {sps:12.0f} {sps / base:9.1f}")


if __name__ == "__main__":
    main()
