"""MADDPG and MATD3: gradient updates per second at batch 1024, and env steps per second of data
collection (actors + exploration noise through ``play``, no updates), measured in one run.

    python benchmarks/marl_throughput.py [--updates 300] [--steps 2000]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from chase_escape.runtime.rollouts import play
from chase_escape_baselines.actor_critic.learner import NoisyActor
from chase_escape_baselines.actor_critic.trainer import MATD3Trainer, config_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    print(f"{'algo':7s} {'chaser':9s} {'updates/s (batch 1024)':>23s} {'env steps/s':>12s}")
    for chaser in ("unicycle", "laikago"):
        for algo in ("maddpg", "matd3"):
            cfg = config_for(algo, chaser=chaser, batch_size=1024, learning_starts=0, max_steps=args.steps)
            trainer = MATD3Trainer(algo, cfg, tempfile.mkdtemp(prefix="ce-marl-"))
            s = trainer.state
            chaser_actor = NoisyActor(s.learner.nets["chaser_0"].actor, cfg.exploration_noise, s.rng, False)
            t0 = time.perf_counter()
            n = 0
            for t in play(trainer.env, chaser_actor, trainer._escapee_for_play(noisy=True), seed=0, with_state=True):
                s.buffer.add_transition(t, first=n == 0)
                n += 1
            sps = n / (time.perf_counter() - t0)
            t0 = time.perf_counter()
            for _ in range(args.updates):
                s.learner.update(s.buffer.sample(1024, s.rng))
            ups = args.updates / (time.perf_counter() - t0)
            print(f"{algo:7s} {chaser:9s} {ups:23.1f} {sps:12.0f}")
            trainer.close()


if __name__ == "__main__":
    main()
