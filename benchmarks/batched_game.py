"""The batched kinematic game against the single env, per core, policy forward included.

One process, no executor: episodes of a kinematic chaser (``--chaser unicycle`` or ``agile``;
random 2x64 MLPs) against learned MLP escapees (``learned`` scenario) or still targets (``cone``),
with every episode's weights distinct (the worst case) or laid out as a CMA-ES population (n / 2
candidates x 2 rollouts against 2 escapees of an ensemble), stepped by ``rollout`` one episode at
a time and by ``rollout_batch`` N at a time, both as one batch of N and split as by default (at
most ``MAX_WEIGHT_SETS`` distinct weight sets per batch); then one CMA-ES chase iteration of the
demo preset (population 24 x 2 rollouts, 2000 steps) both ways on the serial executor, and the
projected time of one paper-size chase iteration (population 256 x 8 rollouts x 2000 steps) from
the measured rate. ``--paper-iteration`` also
runs one such iteration (the ``paper`` preset on this chaser) on the pool executor and reports
its measured wall-clock. Target: a population evaluation batched >= 10 x single at N = 256.

    python benchmarks/batched_game.py [--steps 500] [--sizes 64 256 1024] [--chaser agile] [--paper-iteration]
"""

from __future__ import annotations

import argparse
import copy
import os
import tempfile
import time

# per core: one BLAS thread (set before numpy loads), as each executor worker has one core
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from chase_escape import MLPPolicy, rollout  # noqa: E402
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv  # noqa: E402
from chase_escape.policies.escapees import MLPEscapee, NamedEscapee  # noqa: E402
from chase_escape.runtime.batched_rollout import rollout_batch  # noqa: E402

#: ``distinct``: every episode its own chaser and escapee weights (the worst case for the batch);
#: ``population``: a CMA-ES chase iteration's layout (``cmaes/trainer.py``, ``_chase_iteration``): n / 2
#: candidates x 2 rollouts, every candidate meeting the same 2 escapees of an ensemble of 8
LAYOUTS = ("distinct", "population")


def _population(n: int, rng: np.random.Generator, layout: str) -> tuple[list, list]:
    if layout == "distinct":
        chasers = [MLPPolicy.random(5, 2, rng, 0.1) for _ in range(n)]
        escapees = [NamedEscapee(f"e{i}", MLPEscapee(MLPPolicy.random(3, 2, rng, 0.1))) for i in range(n)]
        return chasers, escapees
    ensemble = [NamedEscapee(f"e{k}", MLPEscapee(MLPPolicy.random(3, 2, rng, 0.1))) for k in range(8)]
    met = rng.choice(8, size=2)
    chasers, escapees = [], []
    for _ in range(n // 2):
        candidate = MLPPolicy.random(5, 2, rng, 0.1)
        for k in met:  # separate but equal objects, as the trainer's tasks carry them
            chasers.append(copy.deepcopy(candidate))
            escapees.append(copy.deepcopy(ensemble[k]))
    return chasers, escapees


def single_rate(kw: dict, n: int, rng: np.random.Generator, layout: str) -> float:
    env = ChaseEscapeEnv(**kw)
    chasers, escapees = _population(n, rng, layout)
    t = time.perf_counter()
    steps = sum(rollout(env, c, e, seed=i).length for i, (c, e) in enumerate(zip(chasers, escapees)))
    return steps / (time.perf_counter() - t)


def batched_rate(kw: dict, n: int, rng: np.random.Generator, split: bool, layout: str) -> float:
    chasers, escapees = _population(n, rng, layout)
    limits = {} if split else {"max_batch": None, "max_weight_sets": None}
    t = time.perf_counter()
    steps = sum(e.length for e in rollout_batch(kw, chasers, escapees, list(range(n)), **limits))
    return steps / (time.perf_counter() - t)


def cma_iteration_seconds(batched: bool, chaser: str, name: str = "demo", **fields) -> float:
    from chase_escape_baselines.algorithms import make_algorithm
    from chase_escape_baselines.cmaes.presets import preset

    fields = {"executor": "serial", **fields}
    cfg = preset(name, chaser=chaser, batched=batched, eval_every=1000, **fields)
    trainer = make_algorithm("cmaes-adversarial", cfg, tempfile.mkdtemp() + "/run")
    try:
        t = time.perf_counter()
        trainer.train(max_iterations=1)
        return time.perf_counter() - t
    finally:
        trainer.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500, help="episode length")
    parser.add_argument("--single-episodes", type=int, default=16)
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 256, 1024])
    parser.add_argument("--chaser", choices=("unicycle", "agile"), default="unicycle")
    parser.add_argument("--paper-iteration", action="store_true", help="also time one paper-size chase iteration")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    heads = " | ".join(f"N={n} one batch | x | N={n} split | x" for n in args.sizes)
    print(f"chaser: {args.chaser}\n\n| scenario | weights | single steps/s | {heads} |")
    print("|---|---|---|" + "---|---|---|---|" * len(args.sizes))
    rate_256 = None
    for scenario in ("learned", "cone"):
        kw = {"chaser": args.chaser, "scenario": scenario, "max_steps": args.steps}
        for layout in LAYOUTS:
            single = single_rate(kw, args.single_episodes, rng, layout)
            cells = []
            for n in args.sizes:
                for split in (False, True):
                    rate = batched_rate(kw, n, rng, split, layout)
                    cells.append(f"{rate:,.0f} | {rate / single:.1f}")
                    if (scenario, layout, n, split) == ("learned", "population", 256, True):
                        rate_256 = rate
            print(f"| {scenario} | {layout} | {single:,.0f} | " + " | ".join(cells) + " |")
    loop, batch = cma_iteration_seconds(False, args.chaser), cma_iteration_seconds(True, args.chaser)
    print(f"\nCMA-ES chase iteration, demo preset (24 x 2 x 2000 steps, serial): single-env loop {loop:.2f} s, "
          f"batched {batch:.2f} s: {loop / batch:.1f} x")  # fmt: skip
    if rate_256:
        steps = 256 * 8 * 2000
        print(
            f"paper-size chase iteration (256 x 8 x 2000 = {steps / 1e6:.1f} M steps) at the batched N=256 rate, "
            f"one core: {steps / rate_256:.0f} s; 4000 chaser iterations: {4000 * steps / rate_256 / 3600:.1f} h"
        )
    if args.paper_iteration:
        seconds = cma_iteration_seconds(True, args.chaser, "paper", executor="pool", workers=2)
        print(f"paper-size chase iteration measured (paper preset, {args.chaser}, pool of 2): {seconds:.1f} s")


if __name__ == "__main__":
    main()
