"""Which fall rule keeps MADDPG / MATD3 from learning to fall: each protocol trained on the agile
chaser against the registered ``flee`` escapee (the chaser alone learns), at one budget in env
steps, then tested under the tests' rule (a fall ends the episode) against ``flee``.

In ``chase`` mode a fall ends the episode, and with Eq. 1 and no fall penalty an early fall stops the
negative progress terms a chaser collects while a fleeing target pulls away: falling pays. The
protocols measured (``PROTOCOLS``):

- ``paper``: Eq. 1 as written, a fall ends the episode;
- ``time_penalty``: a fall ends the episode and costs ``fall_time_penalty`` = 2 per second it cuts
  short (the escapee's top speed in m/s: a fall never pays better than standing still);
- ``escape``: training episodes in ``escape`` mode, where a fallen chaser stays down until the time
  limit and collects Eq. 1's terms as it lies there; no term added to the reward.

    python benchmarks/marl_fall_protocol.py --out runs/marl_fall_protocol [--seeds 0,1] \\
        [--total-steps 60000] [--workers 2]

Re-running the command reads finished runs back and resumes unfinished ones. It writes
``results.json`` and ``results.md`` (one row per algo x protocol: mean over seeds, and each seed).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.policies.mlp import MLPPolicy
from chase_escape.runtime.evaluation import evaluate
from chase_escape_baselines.matd3 import MATD3Trainer, config_for

PROTOCOLS: dict[str, dict[str, Any]] = {
    "paper": {"mode": "chase", "fall_penalty": 0.0, "fall_time_penalty": 0.0},
    "time_penalty": {"mode": "chase", "fall_penalty": 0.0, "fall_time_penalty": 2.0},
    "escape": {"mode": "escape", "fall_penalty": 0.0, "fall_time_penalty": 0.0},
}
TASK = {"chaser": "agile", "escapee_learns": False, "escapee": "flee", "eval_every": 10**6}
#: the test: the training scenario under the tests' rule (a fall ends the episode)
TEST_ENV = {"chaser": "agile", "scenario": "learned", "mode": "chase", "max_steps": 200, "action_repeat": 10}
TEST_EPISODES, TEST_SEED = 50, 123_456


def test_chaser(chaser: Any) -> dict[str, float]:
    """Catch / fall figures of a chaser against ``flee`` under the tests' rule."""
    s = evaluate(TEST_ENV, chaser, "flee", TEST_EPISODES, TEST_SEED).summary
    return {k: float(s[k]) for k in ("catch_rate", "mean_catches", "fall_rate", "mean_length")}


def train_one(job: tuple[str, str, int, int, str]) -> dict[str, Any]:
    algo, protocol, seed, total_steps, out = job
    run_dir = Path(out) / f"{algo}_{protocol}_seed{seed}"
    done = run_dir / "protocol_result.json"
    if done.exists():
        return json.loads(done.read_text())
    cfg = config_for(algo, **TASK, **PROTOCOLS[protocol], seed=seed, total_steps=total_steps)
    trainer = MATD3Trainer(algo, cfg, run_dir, resume=(run_dir / "checkpoint.npz").exists())
    try:
        trainer.train()
        s = trainer.state
        row = {"algo": algo, "protocol": protocol, "seed": seed, "env_steps": s.steps, "episodes": s.episode,
               "updates": s.learner.updates, "seconds": round(s.seconds, 1),
               **test_chaser(trainer.policies()["chaser"])}  # fmt: skip
    finally:
        trainer.close()
    tmp = done.with_suffix(".tmp")
    tmp.write_text(json.dumps(row, indent=1))
    tmp.replace(done)
    return row


def random_init_row(seed: int) -> dict[str, Any]:
    """The untrained actor's figures: what a learned row must beat."""
    policy = MLPPolicy.random(5, 2, np.random.default_rng(seed), 0.1)
    return {"algo": "random-init", "protocol": "-", "seed": seed, **test_chaser(policy)}


def table(rows: list[dict[str, Any]]) -> str:
    keys = ("catch_rate", "mean_catches", "fall_rate", "mean_length")
    lines = ["| algo | protocol | catch % | catches / ep | fall % | length | env steps | updates | s | per seed "
             "(catch % / fall %) |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["algo"], r["protocol"]), []).append(r)
    for (algo, protocol), rs in groups.items():
        mean = {k: float(np.mean([r[k] for r in rs])) for k in keys}
        budget = [f"{np.mean([r[k] for r in rs]):.0f}" if k in rs[0] else "-" for k in ("env_steps", "updates",
                                                                                           "seconds")]  # fmt: skip
        seeds = ", ".join(f"{r['catch_rate']:.0f} / {r['fall_rate']:.0f}" for r in sorted(rs, key=lambda r: r["seed"]))
        lines.append(
            f"| {algo} | {protocol} | {mean['catch_rate']:.1f} | {mean['mean_catches']:.2f} | "
            f"{mean['fall_rate']:.1f} | {mean['mean_length']:.0f} | {' | '.join(budget)} | {seeds} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/marl_fall_protocol")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--algos", default="maddpg,matd3")
    parser.add_argument("--protocols", default=",".join(PROTOCOLS))
    parser.add_argument("--total-steps", type=int, default=60_000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(a, p, s, args.total_steps, args.out) for a in args.algos.split(",") for p in args.protocols.split(",")
            for s in seeds]  # fmt: skip
    Path(args.out).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        rows = []
        for row in pool.imap(train_one, jobs):
            rows.append(row)
            print(json.dumps(row), flush=True)
    rows += [random_init_row(s) for s in seeds]
    text = (f"Agile chaser against `flee` (the chaser alone learns), {args.total_steps} env steps per run, "
            f"tested over {TEST_EPISODES} episodes of the training scenario with a fall ending the episode.\n\n"
            f"{table(rows)}\n")  # fmt: skip
    (Path(args.out) / "results.json").write_text(json.dumps(rows, indent=1))
    (Path(args.out) / "results.md").write_text(text)
    print(text)
    print(f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
