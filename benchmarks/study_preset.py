"""The seed study's preset decisions, each measured on 2 seeds against committed agile chasers.

``escapees``: the dot-bot's reading (reverse allowed, ``v`` in [-2, 2], or forward only, ``v`` in
[0, 2]) and the escapee budget (LearnToEscape iterations). Fresh escapees are trained against a
fixed committed chaser (best-response machinery, ``baselines.best_response``), then chased in the
held-out test; printed: their escape rate and the share of their test steps spent reversing.

``restart``: the chase stage's restart step size. A committed final agile pi_adversary is restarted
with CMA-ES at ``sigma0`` (0.1, the paper's restart) or ``warm_sigma0`` (0.03) against its own
ensemble, with the agile preset's population, rollouts and episodes; printed: the CMA mean's
catch rate against both seeds' held-out adversaries before and every few iterations after.

    python benchmarks/study_preset.py escapees --out docs/experiments/study_preset
    python benchmarks/study_preset.py escapees --readings forward --snapshots 60 100 --out docs/experiments/study_preset
    python benchmarks/study_preset.py restart --out docs/experiments/study_preset
    python benchmarks/study_preset.py sine --out docs/experiments/study_preset

``sine``: the paper's sine curves and two harder variants (faster targets, tighter curves) on the
committed seed-0 chasers: where the paper's set saturates, which variant spreads the rows.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from chase_escape.core.records import EpisodeSpec
from chase_escape.core.scenarios import Sine
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.escapees import MLPEscapee, NamedEscapee, make_escapee
from chase_escape.policies.mlp import MLPPolicy
from chase_escape.runtime.evaluation import evaluate
from chase_escape.runtime.executors import EpisodeTask, make_executor
from chase_escape.runtime.rollouts import rollout
from chase_escape_baselines.cmaes.cma import CMAES
from chase_escape_baselines.cmaes.presets import preset
from chase_escape_baselines.experiments.best_response import BestResponseConfig, escape_rate, train_best_responses
from chase_escape_baselines.experiments.paper_tables import escapee_set

RESULTS = Path("docs/results")
CHASERS = {
    "pi_adversary_s0": RESULTS / "agile_reproduction_360/adversary/chaser.npz",
    "pi_adversary_s1": RESULTS / "agile_reproduction_360_seed1/adversary/chaser.npz",
    "pi_circular_s0": RESULTS / "agile_reproduction_360/circular/chaser.npz",
}
HELDOUT = [
    RESULTS / "agile_reproduction_360/adversary/heldout",
    RESULTS / "agile_reproduction_360_seed1/adversary/heldout",
]
ROBOT = {"chaser": "agile", "action_repeat": 1}


def reversing_share(chaser: str, escapees: list[MLPPolicy], episodes: int = 2) -> float:
    """Share (%) of held-out-test steps in which the escapees command a negative speed."""
    env = ChaseEscapeEnv(**ROBOT, scenario="unseen", max_steps=10_000)
    back = total = 0

    def count(t) -> None:
        nonlocal back, total
        back += int(t.actions["escapee_0"][0] < 0)
        total += 1

    for k, e in enumerate(escapees):
        for i in range(episodes):
            rollout(env, chaser, NamedEscapee(f"br{k}", MLPEscapee(e)), seed=7000 + 10 * k + i, on_step=count)
    env.close()
    return 100.0 * back / max(total, 1)


def escapees(args, executor) -> list[dict]:
    rows = []
    for name in ("pi_adversary_s0", "pi_adversary_s1"):
        chaser = f"mlp:{CHASERS[name]}"
        for forward in args.readings:
            cfg = BestResponseConfig(escapees=4, iterations=max(args.snapshots), forward=forward)
            t0 = time.time()

            def test(iteration: int, trained: list[MLPPolicy], chaser=chaser, cfg=cfg, name=name, forward=forward,
                     t0=t0) -> None:  # fmt: skip
                if iteration not in args.snapshots:
                    return
                result = escape_rate(chaser, ROBOT, trained, cfg.test_episodes, executor)
                row = {
                    "chaser": name,
                    "forward": forward,
                    "iterations": iteration,
                    "escape_rate": result["escape_rate"],
                    "per_escapee": [p["not_caught"] for p in result["per_escapee"]],
                    "reversing": reversing_share(chaser, trained),
                    "seconds": round(time.time() - t0, 1),
                }
                print(json.dumps(row), flush=True)
                rows.append(row)

            train_best_responses(chaser, ROBOT, cfg, executor, on_iteration=test)
    return rows


def restart(args, executor) -> list[dict]:
    cfg = preset("agile")
    train_kw = cfg.env_kwargs("learned", "chase")
    heldout = escapee_set([str(h) for h in HELDOUT])
    test_kw = {**ROBOT, "scenario": "unseen", "max_steps": 10_000}
    rows = []
    for seed in (0, 1):
        path = CHASERS[f"pi_adversary_s{seed}"]
        start = MLPPolicy.load(path)
        ensemble = ["static"] + escapee_set([str(path.parent / "ensemble")])
        pool = [make_escapee(e) for e in ensemble]

        def catch(policy: MLPPolicy) -> float:
            return evaluate(test_kw, policy, heldout, 5 * len(heldout), 9000, executor).summary["catch_rate"]

        before = catch(start)
        for sigma in (cfg.sigma0, 0.03):
            rng = np.random.default_rng(seed)
            es = CMAES(start.get_params(), sigma, cfg.chaser_popsize, int(rng.integers(2**31)), cfg.diagonal)
            curve = [(0, before)]
            t0 = time.time()
            for it in range(1, args.iterations + 1):
                xs = es.ask()
                picks = rng.integers(len(pool), size=cfg.chase_rollouts)
                seeds = rng.integers(2**31, size=cfg.chase_rollouts)
                tasks = [
                    EpisodeTask(train_kw, EpisodeSpec(_with(start, x), NamedEscapee(ensemble[j], pool[j]), int(s)))
                    for x in xs
                    for j, s in zip(picks, seeds)
                ]
                ret = np.array([e.returns["chaser_0"] for e in executor.map(tasks)]).reshape(len(xs), -1).mean(axis=1)
                es.tell(ret)
                if it % args.every == 0:
                    curve.append((it, catch(_with(start, es.mean))))
            row = {"seed": seed, "sigma0": sigma, "curve": curve, "seconds": round(time.time() - t0, 1)}
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def sine_sets(args, executor) -> list[dict]:
    """The paper's sine curves and two harder variants, on the committed seed-0 chasers."""
    folder = RESULTS / "agile_reproduction_360"
    chasers = {f"pi_{n}": f"mlp:{folder / n / 'chaser.npz'}" for n in ("circular", "zigzag", "adversary", "cone")}
    chasers["pursuit"] = "pursuit"
    variants = {"paper": Sine(), "fast 2.3 m/s": Sine(speed=2.3),
                "tight 0.5-1.5 pi": Sine(frequency=(0.5 * math.pi, 1.5 * math.pi))}  # fmt: skip
    rows = []
    for variant, scenario in variants.items():
        for name, spec in chasers.items():
            kw = {**ROBOT, "scenario": scenario, "max_steps": scenario.max_steps}
            summary = evaluate(kw, spec, None, args.curves, 0, executor).summary
            row = {
                "sine": variant,
                "chaser": name,
                "catch_rate": summary["catch_rate"],
                "fall_rate": summary["fall_rate"],
            }
            print(json.dumps(row), flush=True)
            rows.append(row)
    return rows


def _with(policy: MLPPolicy, params: np.ndarray) -> MLPPolicy:
    clone = MLPPolicy(policy.obs_dim, policy.act_dim, policy.hidden, params, policy.metadata, policy.output)
    if policy.obs_mean is not None:
        clone.set_normalizer(policy.obs_mean, policy.obs_std)
    return clone


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=("escapees", "restart", "sine"))
    parser.add_argument("--out", default="docs/experiments/study_preset")
    parser.add_argument("--iterations", type=int, default=30, help="restart: CMA-ES iterations")
    parser.add_argument("--snapshots", type=int, nargs="+", default=[20, 60], help="escapees: test after these")
    parser.add_argument("--readings", nargs="+", default=["reverse", "forward"], choices=("reverse", "forward"),
                        help="escapees: the dot-bot readings to train")  # fmt: skip
    parser.add_argument("--every", type=int, default=5, help="restart: evaluate the mean this often")
    parser.add_argument("--curves", type=int, default=50, help="sine: curves per chaser and set")
    args = parser.parse_args()
    args.readings = [r == "forward" for r in args.readings]
    executor = make_executor("pool", workers=2)
    try:
        rows = {"escapees": escapees, "restart": restart, "sine": sine_sets}[args.what](args, executor)
    finally:
        executor.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = args.what if args.what != "escapees" or args.snapshots == [20, 60] else f"escapees_{max(args.snapshots)}"
    (out / f"{name}.json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
