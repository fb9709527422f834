"""Which fall rule keeps MADDPG / MATD3 from learning to fall: each protocol trained on the agile
chaser against the registered ``flee`` escapee (the chaser alone learns; ``--task both``: both
agents learn), at one budget in env steps, then tested under the tests' rule (a fall ends the
episode) against ``flee`` in episodes of 20 s (the sine test's length): in the 4-s training
episodes a 2.5 m/s chaser rarely closes the 2-4 m gap to a 2 m/s target that flees (scripted
pursuit catches in 20 % of them, and in 98 % of 20-s ones).

In ``chase`` mode a fall ends the episode, and with Eq. 1 and no fall penalty an early fall stops the
negative progress terms a chaser collects while a fleeing target pulls away: falling pays. The
protocols measured (``PROTOCOLS``):

- ``paper``: Eq. 1 as written, a fall ends the episode;
- ``fall_terms``: a fall ends the episode and costs the agile CMA-ES preset's fall terms,
  ``fall_penalty`` 2 plus ``fall_time_penalty`` 2 per second it cuts short (the escapee's top speed
  in m/s: a fall never pays better than standing still), so that the actor-critics and the CMA-ES
  rows they are compared with learn from one reward;
- ``escape``: training episodes in ``escape`` mode, where a fallen chaser stays down until the time
  limit and collects Eq. 1's terms as it lies there; no term added to the reward;
- ``long_episodes``: Eq. 1 as written, a fall ends the episode, but the training episodes are as
  long as the test's (20 s): a chaser trained on 4-s episodes never meets what its policy does
  after 4 s, nor pays for a fall that a time limit would have cut off.

    python benchmarks/marl_fall_protocol.py --out runs/marl_fall_protocol [--seeds 0,1] \\
        [--total-steps 200000] [--num-envs 8] [--workers 2]

Re-running the command reads finished runs back and resumes unfinished ones. ``--export DEST``
(after a run, for a commit) copies each run's ``chaser.npz``, ``metrics.csv`` and the results into
``DEST`` and adds the chasers to ``docs/results/manifest.json``. It writes
``results.json`` and ``results.md`` (``results_both.*`` for ``--task both``): one row per algo x
protocol, the mean over seeds and each seed.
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
from chase_escape_baselines.actor_critic.trainer import MATD3Trainer, config_for

PROTOCOLS: dict[str, dict[str, Any]] = {
    "paper": {"mode": "chase", "fall_penalty": 0.0, "fall_time_penalty": 0.0},
    "fall_terms": {"mode": "chase", "fall_penalty": 2.0, "fall_time_penalty": 2.0},
    "escape": {"mode": "escape", "fall_penalty": 0.0, "fall_time_penalty": 0.0},
    "long_episodes": {"mode": "chase", "fall_penalty": 0.0, "fall_time_penalty": 0.0, "max_steps": 1000},
}
#: the learners: ``name: (trainer, settings beyond its defaults)``; ``matd3_one_critic`` is MATD3
#: without its twin critics' minimum (target smoothing and delayed actor updates kept), to tell
#: which of MATD3's three settings makes it fall where MADDPG does not
ALGOS: dict[str, tuple[str, dict[str, Any]]] = {
    "maddpg": ("maddpg", {}),
    "matd3": ("matd3", {}),
    "matd3_one_critic": ("matd3", {"n_critics": 1}),
}
#: ``chaser``: the chaser alone learns, against ``flee``; ``both``: both agents learn (MARL)
TASKS = {"chaser": {"escapee_learns": False, "escapee": "flee"}, "both": {"escapee_learns": True}}
COMMON = {"chaser": "agile", "eval_every": 10**6}
#: the test: the training scenario under the tests' rule (a fall ends the episode), 20-s episodes
TEST_ENV = {"chaser": "agile", "scenario": "learned", "mode": "chase", "max_steps": 1000, "action_repeat": 10}
TEST_EPISODES, TEST_SEED = 50, 123_456


def test_chaser(chaser: Any) -> dict[str, float]:
    """Catch / fall figures of a chaser against ``flee`` under the tests' rule, in 20-s episodes and
    (``*_4s``) in episodes as long as the training ones."""
    s = evaluate(TEST_ENV, chaser, "flee", TEST_EPISODES, TEST_SEED).summary
    short = evaluate({**TEST_ENV, "max_steps": 200}, chaser, "flee", TEST_EPISODES, TEST_SEED).summary
    return {**{k: float(s[k]) for k in ("catch_rate", "mean_catches", "fall_rate", "mean_length")},
            "catch_rate_4s": float(short["catch_rate"]), "fall_rate_4s": float(short["fall_rate"]),
            "chaser_return_4s": float(short["chaser_return_mean"])}  # fmt: skip


def run_name(algo: str, protocol: str, seed: int, task: str) -> str:
    return f"{algo}_{protocol}_seed{seed}" + ("" if task == "chaser" else f"_{task}")


def train_one(job: tuple[str, str, int, int, str, str, int]) -> dict[str, Any]:
    """Train one run (or resume it, or read it back when finished): its budget figures."""
    algo, protocol, seed, total_steps, out, task, num_envs = job
    run_dir = Path(out) / run_name(algo, protocol, seed, task)
    done = run_dir / "protocol_result.json"
    if done.exists():
        return json.loads(done.read_text())
    trainer_name, settings = ALGOS[algo]
    cfg = config_for(trainer_name, **COMMON, **TASKS[task], **PROTOCOLS[protocol], **settings, seed=seed,
                     total_steps=total_steps, num_envs=num_envs)  # fmt: skip
    trainer = MATD3Trainer(trainer_name, cfg, run_dir, resume=(run_dir / "checkpoint.npz").exists())
    try:
        trainer.train()
        s = trainer.state
        row = {"algo": algo, "protocol": protocol, "seed": seed, "task": task, "num_envs": num_envs,
               "env_steps": s.steps, "episodes": s.episode,
               "updates": s.learner.updates, "seconds": round(s.seconds, 1)}  # fmt: skip
    finally:
        trainer.close()
    tmp = done.with_suffix(".tmp")
    tmp.write_text(json.dumps(row, indent=1))
    tmp.replace(done)
    return row


def tested(row: dict[str, Any], out: str) -> dict[str, Any]:
    """A run's budget figures with its saved chaser's test figures."""
    task = row.get("task", "chaser")
    chaser = MLPPolicy.load(Path(out) / run_name(row["algo"], row["protocol"], row["seed"], task) / "chaser.npz")
    keep = ("algo", "protocol", "seed", "env_steps", "episodes", "updates", "seconds")
    return {**{k: row[k] for k in keep}, "task": task, "num_envs": row.get("num_envs", 0), **test_chaser(chaser)}


def reference_rows(seeds: list[int]) -> list[dict[str, Any]]:
    """Scripted pursuit, and the untrained actor of each seed: what a learned row must beat."""
    rows = [{"algo": "pursuit (scripted)", "protocol": "-", "seed": 0, **test_chaser("pursuit")}]
    for seed in seeds:
        policy = MLPPolicy.random(5, 2, np.random.default_rng(seed), 0.1)
        rows.append({"algo": "random-init", "protocol": "-", "seed": seed, **test_chaser(policy)})
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    keys = ("catch_rate", "mean_catches", "fall_rate", "mean_length", "catch_rate_4s", "fall_rate_4s",
            "chaser_return_4s")  # fmt: skip
    lines = ["| algo | protocol | catch % | catches / ep | fall % | length | 4 s: catch % | 4 s: fall % | 4 s: return "
             "| env steps | updates | s | per seed (catch % / fall %) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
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
            f"{mean['fall_rate']:.1f} | {mean['mean_length']:.0f} | {mean['catch_rate_4s']:.1f} | "
            f"{mean['fall_rate_4s']:.1f} | {mean['chaser_return_4s']:.2f} | {' | '.join(budget)} | {seeds} |"
        )
    return "\n".join(lines)


def export(out: str, dest: str, command: str, machine: str, manifest: str = "docs/results/manifest.json") -> None:
    """Copy the runs' chasers, their metrics and the results tables into ``dest``; list the chasers
    in ``manifest`` (``tools/export_results.py``'s update: an entry per path, replaced if present)."""
    import shutil
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from export_results import add_to_manifest

    src, target = Path(out), Path(dest)
    target.mkdir(parents=True, exist_ok=True)
    for path in sorted(src.glob("results*.json")) + sorted(src.glob("results*.md")):
        shutil.copy2(path, target / path.name)
    entries = []
    for done in sorted(src.glob("*/protocol_result.json")):
        row, run = json.loads(done.read_text()), done.parent
        (target / run.name).mkdir(exist_ok=True)
        for name in ("chaser.npz", "metrics.csv"):
            shutil.copy2(run / name, target / run.name / name)
        path = str(target / run.name / "chaser.npz")
        who = "the chaser alone, against flee" if row.get("task", "chaser") == "chaser" else "both agents learning"
        entries.append({"name": f"fall protocol {row['protocol']}, {row['algo']}, seed {row['seed']} ({who})",
                        "path": path, "role": "chaser", "robot": "agile", "trainer": ALGOS[row["algo"]][0],
                        "preset": f"defaults + benchmarks/marl_fall_protocol.py PROTOCOLS[{row['protocol']!r}]"
                                  f" and ALGOS[{row['algo']!r}]",
                        "command": command, "env_steps": row["env_steps"], "updates": row["updates"],
                        "wall_clock_s": row["seconds"], "machine": machine})  # fmt: skip
    add_to_manifest(entries, manifest)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/marl_fall_protocol")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--algos", default="maddpg,matd3")
    parser.add_argument("--protocols", default=",".join(PROTOCOLS))
    parser.add_argument("--total-steps", type=int, default=200_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--task", default="chaser", choices=list(TASKS), help="chaser: it alone learns; both: MARL")
    parser.add_argument("--num-envs", type=int, default=0, help="0: the single env; N: N batched games")
    parser.add_argument("--results", default="", help="name of the results files (default: results, results_both)")
    parser.add_argument("--export", metavar="DEST", help="copy the finished runs into DEST and list them")
    parser.add_argument("--command", default="", help="with --export: the command that made the runs")
    parser.add_argument("--machine", default="2-core development machine, no GPU", help="with --export")
    args = parser.parse_args()
    if args.export:
        export(args.out, args.export, args.command, args.machine)
        return
    seeds = [int(s) for s in args.seeds.split(",")]
    algos, protocols = args.algos.split(","), args.protocols.split(",")
    unknown = [a for a in algos if a not in ALGOS] + [p for p in protocols if p not in PROTOCOLS]
    if unknown:
        raise SystemExit(f"--algos / --protocols: expected some of {sorted(ALGOS)} / {sorted(PROTOCOLS)}, "
                         f"got {unknown}")  # fmt: skip
    jobs = [(a, p, s, args.total_steps, args.out, args.task, args.num_envs) for a in algos for p in protocols
            for s in seeds]  # fmt: skip
    Path(args.out).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        trained = list(pool.imap(train_one, jobs))
    rows = [tested(row, args.out) for row in trained] + reference_rows(seeds)
    who = "the chaser alone learns, against `flee`" if args.task == "chaser" else "both agents learn"
    text = (f"Agile chaser ({who}), {args.total_steps} env steps per run, num_envs={args.num_envs}; chasers "
            f"tested against `flee` over {TEST_EPISODES} episodes of 20 s in the training scenario, a fall "
            f"ending the episode (per seed: catch % / fall % of these), and over {TEST_EPISODES} of 4 s, the "
            f"training episodes' length (`4 s`: catch %, fall %, mean Eq. 1 return).\n\n"
            f"{table(rows)}\n")  # fmt: skip
    name = args.results or ("results" if args.task == "chaser" else f"results_{args.task}")
    (Path(args.out) / f"{name}.json").write_text(json.dumps(rows, indent=1))
    (Path(args.out) / f"{name}.md").write_text(text)
    print(text)
    print(f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
