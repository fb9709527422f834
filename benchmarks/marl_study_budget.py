"""The study's actor-critic budget: how many env steps MADDPG and MATD3 (both agents learning, the
study's settings) reach in pi_adversary's wall-clock, and how their chasers behave meanwhile.

Each algorithm trains on the agile chaser for ``--seconds`` of training wall-clock (default
pi_adversary's 442.6 s, docs/results/agile_reproduction_360_seed1) with the config the study's rows
get from ``reproduce.train_all`` (``study.ACTOR_CRITIC_OVERRIDES``: 16 batched games, an evaluation
every 10th round), but a budget in seconds; ``--mode`` sets the training episodes' fall rule
(``chase``: the paper's; ``escape``: the rows'). Run the algorithms side by side, one per core, on an
otherwise idle machine: the env steps reached are ``study.ACTOR_CRITIC_STEPS``.

    python benchmarks/marl_study_budget.py --out runs/marl_study_budget [--mode chase] [--seconds 442.6]

A rerun with the same ``--out`` resumes each run. Writes ``results.json`` (env steps, updates,
episodes, mean episode length, and every evaluation's catch and fall rates) and each run's folder.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from pathlib import Path
from typing import Any

from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.common.checkpoint_format import has_checkpoint
from chase_escape_baselines.experiments import reproduce, study


def train_for_seconds(job: tuple[str, str, float, str]) -> dict[str, Any]:
    algo, mode, seconds, out = job
    cmaes = reproduce.cmaes_config("agile", 1.0, study.STUDY_OVERRIDES, 0)
    limit = {"episodes": 0, "total_steps": 0, "max_seconds": seconds}
    cfg = reproduce.actor_critic_config(algo, "agile", cmaes, 0, limit,
                                        [*study.actor_critic_overrides("agile"), f"mode={mode}"])  # fmt: skip
    run_dir = Path(out) / f"{algo}_{mode}"
    trainer = make_algorithm(algo, cfg, run_dir, resume=has_checkpoint(run_dir))
    try:
        trainer.train()
        s = trainer.state
        evaluations = [{k: r[k] for k in ("total_steps", "eval/catch_rate", "eval/fall_rate")}
                       for r in s.log if "eval/catch_rate" in r]  # fmt: skip
        return {"algo": algo, "mode": mode, "seconds": round(s.seconds, 1), "env_steps": s.steps,
                "updates": s.learner.updates, "episodes": s.episode, "mean_episode_steps": s.steps / s.episode,
                "evaluations": evaluations}  # fmt: skip
    finally:
        trainer.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/marl_study_budget")
    parser.add_argument("--algos", default="maddpg,matd3")
    parser.add_argument("--mode", default="chase", choices=("chase", "escape"))
    parser.add_argument("--seconds", type=float, default=442.6)
    args = parser.parse_args()
    algos = args.algos.split(",")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    with mp.get_context("spawn").Pool(len(algos)) as pool:
        rows = pool.map(train_for_seconds, [(a, args.mode, args.seconds, args.out) for a in algos])
    (Path(args.out) / "results.json").write_text(json.dumps(rows, indent=1))
    for r in rows:
        falls = [e["eval/fall_rate"] for e in r["evaluations"]] or [float("nan")]
        print(
            f"{r['algo']} ({r['mode']}): {r['env_steps']} env steps, {r['updates']} updates in {r['seconds']} s; "
            f"{r['mean_episode_steps']:.0f} steps per episode; evaluations' falls "
            f"{min(falls):.0f}-{max(falls):.0f} %"
        )


if __name__ == "__main__":
    main()
