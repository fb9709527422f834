"""The step size a warm-started CMA-ES chaser should start with, measured: ``init_chaser`` with each
``--sigma`` for a few chase iterations on one row's task, then each run's mean chaser tested.

Every run shares the config (``--preset``, the row ``--algo``, ``--seed``): the same sequence of
training seeds, so the runs differ only in ``init_sigma0``. Printed per step size: the population's
mean fitness over the first and the last third of the iterations, the share of falling candidates
in those thirds, and the mean chaser's test (``--episodes`` seeded episodes of the row's scenario,
chase mode: catches per episode, falls, return) beside the prior's own test. A step size too large
throws the population off the prior's gait (falls at once); too small and it learns nothing in the
budget::

    python benchmarks/init_sigma.py --prior docs/results/laikago_prior/chaser.npz --out runs/init_sigma \\
        --sigmas 0.01,0.03,0.1 --iterations 15
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.gaits import load_policy
from chase_escape.runtime.rollouts import rollout
from chase_escape_baselines.algorithms import default_config, make_algorithm
from chase_escape_baselines.common.checkpoint_format import has_checkpoint

TEST_SEED = 20_000


def train(out: Path, algo: str, preset: str, prior: str, sigma: float, iterations: int, seed: int) -> Path:
    """One warm-started run of ``iterations`` chase iterations (resumed, or reused when done)."""
    cfg = dataclasses.replace(default_config(algo, preset), generations=1, chase_iterations=(iterations,), seed=seed,
                              init_chaser=prior, init_sigma0=sigma, eval_every=10_000)  # fmt: skip
    if not (out / "chaser.npz").exists() or has_checkpoint(out):
        trainer = make_algorithm(algo, cfg, out, resume=has_checkpoint(out))
        try:
            trainer.train()
        finally:
            trainer.close()
    return out / "chaser.npz"


def test(policy_path: str | Path, algo: str, preset: str, episodes: int) -> dict:
    """The chaser's mean test on the row's scenario: catches per episode, fall %, mean return."""
    cfg = default_config(algo, preset)
    policy = load_policy(str(policy_path), role="chaser")
    env = ChaseEscapeEnv(**cfg.env_kwargs(algo.removeprefix("cmaes-"), "chase"))
    try:
        eps = [rollout(env, policy, seed=TEST_SEED + i) for i in range(episodes)]
    finally:
        env.close()
    return {"catches": float(np.mean([e.catches for e in eps])),
            "fall_pct": 100.0 * float(np.mean([e.fall_step is not None for e in eps])),
            "return": float(np.mean([e.returns["chaser_0"] for e in eps]))}  # fmt: skip


def thirds(rows: list[dict], key: str) -> tuple[float, float]:
    k = max(1, len(rows) // 3)
    return float(np.mean([r[key] for r in rows[:k]])), float(np.mean([r[key] for r in rows[-k:]]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prior", required=True, help="the saved chaser every run starts from")
    ap.add_argument("--out", default="runs/init_sigma")
    ap.add_argument("--algo", default="cmaes-cone", help="the row whose task the runs train on")
    ap.add_argument("--preset", default="small")
    ap.add_argument("--sigmas", default="0.01,0.03,0.1")
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--episodes", type=int, default=10, help="test episodes per chaser")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = Path(args.out)
    results = {"prior": {"sigma": None, **test(args.prior, args.algo, args.preset, args.episodes)}}
    for sigma in (float(s) for s in args.sigmas.split(",")):
        run = out / f"sigma_{sigma:g}"
        chaser = train(run, args.algo, args.preset, args.prior, sigma, args.iterations, args.seed)
        rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
        rows = [r for r in rows if "charts/fitness_mean" in r]
        (f0, f1), (p0, p1) = thirds(rows, "charts/fitness_mean"), thirds(rows, "charts/fall_rate")
        tested = test(chaser, args.algo, args.preset, args.episodes)
        results[f"sigma {sigma:g}"] = {"sigma": sigma, "fitness_first": f0, "fitness_last": f1, "falls_first": p0,
                                       "falls_last": p1, **tested}  # fmt: skip
    (out / "init_sigma.json").write_text(json.dumps({"args": vars(args), "results": results}, indent=1))
    print(f"{args.algo}, {args.iterations} iterations from {args.prior}; test: {args.episodes} episodes")
    print(
        "| start | fitness (first / last third) | falling candidates % (first / last) | catches / ep | falls % "
        "| return |"
    )
    print("|---|---|---|---|---|---|")
    for name, r in results.items():
        fit = "" if r["sigma"] is None else f"{r['fitness_first']:.2f} / {r['fitness_last']:.2f}"
        falls = "" if r["sigma"] is None else f"{r['falls_first']:.0f} / {r['falls_last']:.0f}"
        print(f"| {name} | {fit} | {falls} | {r['catches']:.2f} | {r['fall_pct']:.0f} | {r['return']:.2f} |")


if __name__ == "__main__":
    main()
