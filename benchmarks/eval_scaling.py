"""Evaluation throughput: 1 vs 2 pool workers, and Ray vs the pool with 2 workers, in one run.

The chaser is a 2x64 MLP with zero weights, which commands the reference pose: the Laikago stands
(a fallen robot simulates faster and would flatter the figures) and the MLP forward pass is paid
every step. Each executor is warmed up first (workers spawned, envs built), then times the same
tasks. Targets: 2 workers >= 1.9 x 1 worker; Ray overhead <= 5 % against the pool.

    python benchmarks/eval_scaling.py [--episodes 16] [--steps 1000]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from chase_escape import MLPPolicy
from chase_escape.runtime.evaluation import evaluation_tasks
from chase_escape.runtime.executors import ProcessExecutor, RayExecutor


def steps_per_second(executor, tasks) -> float:
    executor.map(tasks[: 4 * executor.workers])  # warm-up: spawn workers, build their envs
    t0 = time.perf_counter()
    episodes = executor.map(tasks)
    elapsed = time.perf_counter() - t0
    return sum(e.length for e in episodes) / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    env_kwargs = {"chaser": "laikago", "scenario": "learned", "max_steps": args.steps}
    tasks = evaluation_tasks(env_kwargs, MLPPolicy(27, 12), "flee", args.episodes)

    results = {}
    for name, make in (
        ("pool x1", lambda: ProcessExecutor(workers=1)),
        ("pool x2", lambda: ProcessExecutor(workers=2)),
        ("ray x2", lambda: RayExecutor(workers=2, temp_dir=tempfile.mkdtemp(prefix="ce-bench-"))),
    ):
        executor = make()
        try:
            results[name] = steps_per_second(executor, tasks)
        finally:
            executor.close()
        print(f"{name:8s} {results[name]:8.0f} env steps/s")
    print(f"pool x2 / pool x1: {results['pool x2'] / results['pool x1']:.2f} (target >= 1.9)")
    print(f"ray x2 / pool x2:  {results['ray x2'] / results['pool x2']:.3f} (target >= 0.95)")


if __name__ == "__main__":
    main()
