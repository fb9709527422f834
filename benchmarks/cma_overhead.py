"""CMA-ES ask + tell as a share of one LearnToChase iteration's wall time at population 256.

Times pycma (diagonal, as the trainers use it; full CMA too with ``--full``) at the Laikago MLP's
6732 dimensions and population 256, and one iteration's rollouts: 256 episodes of a standing
Laikago on the process pool. ``--steps`` shortens the episodes (the paper's are 2000 steps); the
share is then reported for the measured episodes and scaled to 2000-step ones. Target: <= 3 %.

    python benchmarks/cma_overhead.py [--steps 500] [--workers 2] [--full]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from chase_escape import MLPPolicy
from chase_escape.runtime.evaluation import evaluation_tasks
from chase_escape.runtime.executors import ProcessExecutor
from chase_escape_baselines.cmaes.cma import CMAES

POPSIZE = 256


def ask_tell_seconds(diagonal: bool, repeats: int) -> float:
    dim = MLPPolicy(27, 12).num_params
    es = CMAES(np.zeros(dim), 0.1, POPSIZE, seed=0, diagonal=diagonal)
    rng = np.random.default_rng(0)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        es.ask()
        es.tell(rng.normal(size=POPSIZE))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--full", action="store_true", help="also time full-covariance CMA")
    args = parser.parse_args()
    cma_s = ask_tell_seconds(True, 20)
    print(f"ask + tell, diagonal, dim 6732, popsize 256: {cma_s * 1000:.1f} ms")
    if args.full:
        print(f"ask + tell, full CMA:                      {ask_tell_seconds(False, 3) * 1000:.0f} ms")
    env = {"chaser": "laikago", "scenario": "static_zigzag", "max_steps": args.steps}
    tasks = evaluation_tasks(env, MLPPolicy(27, 12), None, POPSIZE)
    with ProcessExecutor(workers=args.workers) as pool:
        pool.map(tasks[: 4 * args.workers])  # warm-up
        t0 = time.perf_counter()
        pool.map(tasks)
        rollout_s = time.perf_counter() - t0
    print(f"rollouts, 256 x {args.steps} steps on {args.workers} workers: {rollout_s:.1f} s")
    print(f"CMA share of the iteration: {cma_s / (cma_s + rollout_s):.2%} at {args.steps} steps; "
          f"{cma_s / (cma_s + rollout_s * 2000 / args.steps):.2%} scaled to 2000 steps (target <= 3 %)")  # fmt: skip


if __name__ == "__main__":
    main()
