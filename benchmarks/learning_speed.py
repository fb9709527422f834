"""How fast the Laikago learns to run, turn and catch: LearnToChase (Algorithm 1, generation 1)
for several trainer configurations side by side, the same seeds and the same wall-clock budget.

Each configuration trains against the static zigzag targets of generation 1 for
``--budget-minutes`` of training wall-clock (evaluations not counted; or ``--budget-sim-steps``
simulation steps, which do not depend on how busy the machine is) and, every ``--eval-minutes``
(``--eval-sim-steps``), the CMA mean is tested on seeds the training never draws:

- M1: 6 s (3000 simulation steps) without a fall on 10 of 10 static-zigzag seeds, reaching at
  least the first target in each (a robot that stands still never falls: the bare rule is met by
  the zero policy, so M1 asks for locomotion too);
- M2: at least 4 catches in 6 s with no fall on 10 of 10 static-zigzag seeds;
- M3 (turning): catch and fall rates on 20 sine-curve episodes (the paper's test: a target
  moving at 2 m/s along a random sine curve; the episode ends at a catch, fall or escape).

The tests always run PyBullet's default physics (50 solver iterations), whatever
``solver_iterations`` the configuration trains with: a gait learned with fewer iterations counts
only if it transfers unchanged.

It prints one table (milestone times in training minutes and env steps, the last and best
sine rates), writes ``learning_speed.json`` and ``learning_speed.png`` (zigzag catches and sine
catch rate against wall-clock) under ``--out``. A configuration is a name and ``FIELD=VALUE``
overrides of the preset (``--preset``, default ``small``); ``max_steps`` counts policy steps,
so with ``action_repeat=4`` a 6-s episode is ``max_steps=750``. ``--from A.json B.json`` prints
one table and plot of earlier runs without training::

    python benchmarks/learning_speed.py --budget-minutes 10 \\
        --config paper-net \\
        --config gait policy=gait action_repeat=4 max_steps=750 \\
        --seeds 0 1 --out runs/learning_speed
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.core.metrics import summarize
from chase_escape.robots.world import SIM_TIMESTEP
from chase_escape.runtime.evaluation import evaluation_tasks
from chase_escape_baselines.cmaes.config import CMAESConfig
from chase_escape_baselines.cmaes.presets import preset
from chase_escape_baselines.cmaes.trainer import CMAESTrainer
from chase_escape_baselines.common.config import EnvConfig

ZIGZAG_SEED = 7_000_000  # evaluation seeds; training draws its seeds from the run's generator
SINE_SEED = 8_000_000
EPISODE_SIM_STEPS = 3000  # 6 s
DEFAULT_PHYSICS = {"num_solver_iterations": EnvConfig().solver_iterations}  # the transfer check


def milestone_eval(trainer: CMAESTrainer, zigzag_episodes: int, sine_episodes: int) -> dict[str, Any]:
    """M1 / M2 on static-zigzag seeds and the M3 rates on sine curves, for the CMA mean."""
    return milestone_tests(trainer.cfg, trainer.chaser_policy(), trainer.executor, zigzag_episodes, sine_episodes)


def milestone_tests(cfg: CMAESConfig, chaser: Any, executor: Any, zigzag_episodes: int, sine_episodes: int,
                    trained_physics: bool = False) -> dict:  # fmt: skip
    """The milestone tests of ``chaser`` (trained with ``cfg``) on the held-out seeds, in the default
    physics (``trained_physics``: in the solver iterations it trained with)."""
    physics = {} if trained_physics else DEFAULT_PHYSICS
    zig_kw = dict(cfg.env_kwargs("static_zigzag", "chase"), max_steps=EPISODE_SIM_STEPS // cfg.action_repeat,
                  **physics)  # fmt: skip
    sine_kw = dict(cfg.env_kwargs("sine", "chase"), max_steps=10_000 // cfg.action_repeat, **physics)
    zig = executor.map(evaluation_tasks(zig_kw, chaser, None, zigzag_episodes, ZIGZAG_SEED))
    sine = executor.map(evaluation_tasks(sine_kw, chaser, None, sine_episodes, SINE_SEED))
    no_fall = [e.fall_step is None for e in zig]
    sine_summary = summarize(sine)
    return {
        "zigzag_catches": float(np.mean([e.catches for e in zig])),
        "zigzag_min_catches": int(min(e.catches for e in zig)),
        "zigzag_fall_rate": 100.0 * (1.0 - float(np.mean(no_fall))),
        "sine_catch_rate": sine_summary["catch_rate"],
        "sine_fall_rate": sine_summary["fall_rate"],
        "sine_speed": sine_summary["mean_speed"],
        "zigzag_catches_se": float(np.std([e.catches for e in zig]) / math.sqrt(len(zig))),
    }


def run_config(name: str, overrides: list[str], args: argparse.Namespace, seed: int) -> dict[str, Any]:
    cfg = preset(args.preset).override(overrides)
    cfg = dataclasses.replace(cfg, seed=seed, generations=1, chase_iterations=(10**9,), eval_every=10**9,
                              workers=args.workers)  # fmt: skip
    run_dir = Path(args.out) / f"{name}_seed{seed}"
    if run_dir.exists():
        shutil.rmtree(run_dir)
    trainer = CMAESTrainer("cmaes-adversarial", cfg, run_dir)
    budget = 60.0 * args.budget_minutes
    points: list[dict[str, Any]] = []
    next_eval = 0.0

    def evaluate_now() -> None:
        t0 = time.perf_counter()
        point = milestone_eval(trainer, args.zigzag_episodes, args.sine_episodes)
        s = trainer.state
        point.update(minutes=s.seconds / 60.0, steps=s.steps, iteration=s.iteration,
                     eval_seconds=time.perf_counter() - t0)  # fmt: skip
        points.append(point)
        print(f"  {name} seed {seed}: {point['minutes']:5.1f} min it {s.iteration:4d}  "
              f"zigzag {point['zigzag_catches']:.1f} catches, {point['zigzag_fall_rate']:.0f} % fell  "
              f"sine {point['sine_catch_rate']:.0f} % caught, {point['sine_fall_rate']:.0f} % fell",
              flush=True)  # fmt: skip

    # a budget in simulation steps (the same physics for every configuration, whatever its
    # population, rollouts or control rate) does not depend on how busy the machine is; the
    # default, in training minutes, does
    by_steps = args.budget_sim_steps is not None

    def progress() -> float:
        return trainer.state.steps * cfg.action_repeat if by_steps else trainer.state.seconds

    step = args.eval_sim_steps if by_steps else 60.0 * args.eval_minutes
    limit = args.budget_sim_steps if by_steps else budget

    def callback(row: dict[str, Any]) -> bool:
        nonlocal next_eval
        if progress() >= next_eval:
            evaluate_now()
            next_eval = progress() + step
        return progress() < limit

    try:
        evaluate_now()  # the zero policy: the starting point
        next_eval = step
        trainer.train(callback=callback)
        if points[-1]["iteration"] != trainer.state.iteration:
            evaluate_now()
    finally:
        trainer.close()
    return {"name": name, "seed": seed, "overrides": overrides, "config": dataclasses.asdict(cfg),
            "points": points, **_milestones(points)}  # fmt: skip


def reached(point: dict[str, Any], milestone: str) -> bool:
    """M1 / M2 from an evaluation point: no fall on any seed, and at least 1 / 4 catches on each."""
    need = {"m1": 1, "m2": 4}[milestone]
    return point["zigzag_fall_rate"] == 0 and point["zigzag_min_catches"] >= need


def _milestones(points: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for m in ("m1", "m2"):
        hit = next((p for p in points if reached(p, m)), None)
        out[f"{m}_minutes"] = None if hit is None else hit["minutes"]
        out[f"{m}_steps"] = None if hit is None else hit["steps"]
    last = points[-1]
    out.update(final_zigzag_catches=last["zigzag_catches"], final_zigzag_fall_rate=last["zigzag_fall_rate"],
               final_sine_catch_rate=last["sine_catch_rate"], final_sine_fall_rate=last["sine_fall_rate"],
               best_sine_catch_rate=max(p["sine_catch_rate"] for p in points),
               minutes=last["minutes"], steps=last["steps"], iterations=last["iteration"])  # fmt: skip
    return out


def table(results: list[dict[str, Any]]) -> str:
    def when(r: dict[str, Any], m: str) -> str:
        t = r[f"{m}_minutes"]
        return "-" if t is None else f"{t:.1f} min / {r[f'{m}_steps'] / 1e6:.1f} M"

    head = ("| config | seed | M1 (no fall, >= 1 catch) | M2 (no fall, >= 4 catches) | zigzag catches | zigzag fell % "
            "| sine catch % | sine fell % | best sine catch % | iterations | M steps |")  # fmt: skip
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in results:
        lines.append(f"| {r['name']} | {r['seed']} | {when(r, 'm1')} | {when(r, 'm2')} "
                     f"| {r['final_zigzag_catches']:.1f} | {r['final_zigzag_fall_rate']:.0f} "
                     f"| {r['final_sine_catch_rate']:.0f} | {r['final_sine_fall_rate']:.0f} "
                     f"| {r['best_sine_catch_rate']:.0f} | {r['iterations']} | {r['steps'] / 1e6:.1f} |")  # fmt: skip
    return "\n".join(lines)


def plot(results: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax3, ax2) = plt.subplots(1, 3, figsize=(17, 4.5))
    names = sorted({r["name"] for r in results}, key=[r["name"] for r in results].index)
    colours = dict(zip(names, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 3))
    for r in results:
        t = [p["minutes"] for p in r["points"]]
        label = f"{r['name']} (seed {r['seed']})"
        ax1.plot(t, [p["zigzag_catches"] for p in r["points"]], color=colours[r["name"]], label=label,
                 linestyle="-" if r["seed"] == results[0]["seed"] else "--")  # fmt: skip
        ax3.plot(t, [p["zigzag_fall_rate"] for p in r["points"]], color=colours[r["name"]], label=label,
                 linestyle="-" if r["seed"] == results[0]["seed"] else "--")  # fmt: skip
        ax2.plot(t, [p["sine_catch_rate"] for p in r["points"]], color=colours[r["name"]], label=label,
                 linestyle="-" if r["seed"] == results[0]["seed"] else "--")  # fmt: skip
        for m, marker in (("m1", "s"), ("m2", "*")):
            if r[f"{m}_minutes"] is not None:
                hit = next(p for p in r["points"] if reached(p, m))
                ax1.plot(hit["minutes"], hit["zigzag_catches"], marker, color=colours[r["name"]], markersize=10,
                         markeredgecolor="black")  # fmt: skip
    ax1.axhline(4, color="grey", linewidth=0.8)
    ax1.set(xlabel="training wall-clock (min, 2 cores)", ylabel="static-zigzag catches in 6 s (mean of 10)",
            title="M1 (square) and M2 (star) on held-out seeds")  # fmt: skip
    ax3.set(xlabel="training wall-clock (min, 2 cores)", ylabel="static-zigzag episodes that fell (%)",
            title="falls (10 held-out seeds)")  # fmt: skip
    ax2.set(xlabel="training wall-clock (min, 2 cores)", ylabel="sine-curve catch rate (%)",
            title="M3: turning (20 sine curves)")  # fmt: skip
    ax2.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", nargs="+", action="append", metavar=("NAME", "FIELD=VALUE"),
                        help="a configuration: a name, then overrides of the preset (repeatable)")  # fmt: skip
    parser.add_argument("--preset", default="small")
    parser.add_argument("--budget-minutes", type=float, default=10.0, help="training wall-clock per run")
    parser.add_argument("--eval-minutes", type=float, default=1.0, help="training minutes between evaluations")
    parser.add_argument("--budget-sim-steps", type=float, default=None,
                        help="a budget of simulation steps (policy steps x action_repeat) instead of minutes, "
                             "independent of the machine's load")  # fmt: skip
    parser.add_argument("--eval-sim-steps", type=float, default=1e6,
                        help="with --budget-sim-steps: simulation steps between evaluations")  # fmt: skip
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--zigzag-episodes", type=int, default=10)
    parser.add_argument("--sine-episodes", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/learning_speed")
    parser.add_argument("--from", dest="saved", nargs="+", metavar="JSON",
                        help="train nothing: one table and plot of these saved learning_speed.json files")  # fmt: skip
    parser.add_argument("--retest", nargs="+", metavar="RUN_DIR",
                        help="train nothing: test the last CMA mean of these runs' folders (chaser_current.npz, "
                             "or a policy file in the folder) again, with --zigzag-episodes / --sine-episodes "
                             "episodes")  # fmt: skip
    parser.add_argument("--trained-physics", action="store_true",
                        help="with --retest: test in each run's own solver iterations, not the default")  # fmt: skip
    args = parser.parse_args()
    if args.retest:
        retest(args.retest, args.zigzag_episodes, args.sine_episodes, args.workers, args.trained_physics)
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.saved:
        results = [
            dict(r, **_milestones(r["points"])) for f in args.saved for r in json.loads(Path(f).read_text())["results"]
        ]
        plot(results, out / "learning_speed.png")
        print(table(results))
        return
    configs = args.config or [["preset"]]
    results = []
    t0 = time.perf_counter()
    for seed in args.seeds:
        for name, *overrides in configs:
            results.append(run_config(name, overrides, args, seed))
            summary = {"preset": args.preset, "budget_minutes": args.budget_minutes,
                       "budget_sim_steps": args.budget_sim_steps, "workers": args.workers,
                       "sim_timestep": SIM_TIMESTEP, "wall_minutes": (time.perf_counter() - t0) / 60,
                       "results": results}  # fmt: skip
            (out / "learning_speed.json").write_text(json.dumps(summary, indent=1, default=_json))
            plot(results, out / "learning_speed.png")
    budget_text = (f"{args.budget_sim_steps:,.0f} simulation steps" if args.budget_sim_steps is not None
                   else f"{args.budget_minutes:g} training minutes")  # fmt: skip
    print(f"\nLearnToChase (generation 1), preset {args.preset}, {budget_text} per run, "
          f"{args.workers} workers; milestones as training minutes / env steps")  # fmt: skip
    print(table(results))
    print(f"\n{out / 'learning_speed.json'}, {out / 'learning_speed.png'}")


def retest(run_dirs: list[str], zigzag_episodes: int, sine_episodes: int, workers: int,
           trained_physics: bool = False) -> None:  # fmt: skip
    """One row per run folder: its last CMA mean (``chaser_current.npz``; or a policy file of the
    folder, e.g. ``RUN/chaser_gen1.npz``) on more held-out seeds than the runs' own tests (10 zigzag
    episodes per point, where one fall is 10 points)."""
    from chase_escape.policies.gaits import load_policy
    from chase_escape.runtime.executors import make_executor
    from chase_escape_baselines.algorithms import read_run

    print(f"| run | zigzag catches / 6 s (+- s.e., {zigzag_episodes} seeds) | zigzag fell % "
          f"| sine catch % / fell % ({sine_episodes} curves) | sine speed m/s |")  # fmt: skip
    print("|---|---|---|---|---|")
    with make_executor("pool", workers=workers) as executor:
        for d in map(Path, run_dirs):
            policy_file, d = (d, d.parent) if d.suffix == ".npz" else (d / "chaser_current.npz", d)
            _, cfg = read_run(d)
            chaser = load_policy(policy_file)
            p = milestone_tests(cfg, chaser, executor, zigzag_episodes, sine_episodes, trained_physics)
            solver = cfg.solver_iterations if trained_physics else DEFAULT_PHYSICS["num_solver_iterations"]
            name = d.name if policy_file.name == "chaser_current.npz" else f"{d.name}/{policy_file.name}"
            print(f"| {name} (solver {solver}) | {p['zigzag_catches']:.2f} +- {p['zigzag_catches_se']:.2f} "
                  f"| {p['zigzag_fall_rate']:.0f} | {p['sine_catch_rate']:.0f} / {p['sine_fall_rate']:.0f} "
                  f"| {p['sine_speed']:.2f} |", flush=True)  # fmt: skip


def _json(x: Any) -> Any:
    if isinstance(x, (np.integer, np.floating)):
        return x.item()
    if isinstance(x, float) and math.isnan(x):
        return None
    raise TypeError(type(x))


if __name__ == "__main__":
    main()
