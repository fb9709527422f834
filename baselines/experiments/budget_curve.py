"""The budget curve of the seed study: does pi_adversary's advantage appear or grow with
the chaser's compute, as the paper's 3 days of training might suggest?

Some rows of the study (pi_adversary and its strongest baselines) train again at multiples of the
study's chase budget (``scales`` x its ``--budget-scale``, with its preset and overrides, read from
its folders), on a few of its seeds, and each chaser is tested as the study tests its own:

- ``unseen_pooled``: catch rate (%) against the study's **pooled held-out adversaries** (every
  study seed's), the same fixed set at every budget, so the points differ in the chaser only;
- ``best_response_held``: 100 minus the rate (%) at which the study's best responses escape it;
- ``sine_fast``: catch rate (%) on the sine curves at 2.3 m/s.

The 1x points are the study's own results (its ``evaluations/``, pooled test included). ::

    out/scale<x>/seed<s>/                     a ``reproduce`` folder with just these rows
    out/evaluations/<row>_scale<x>_seed<s>.json   one per chaser, written once (a rerun skips it, or
                                              redoes its pooled test if the pool has grown since)
    out/budget_curve.json, .md, .png          rebuilt from the folders alone

x: the chaser's env steps (mean over seeds, the chase iterations' steps from the row's
``metrics.jsonl``, so equal budgets line up; the tables also give the run's env steps, which for
pi_adversary include its escapees' training); y: the mean over seeds with its 95 % stratified
bootstrap interval; and at each budget ``P(pi_adversary > row)`` with its interval (:mod:`.statistics`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.core.checkpoint import atomic_write_bytes

from ..common.run_folder import read_metrics
from . import paper_tables, reproduce, statistics, study
from .best_response import BestResponseConfig

#: the budgets besides the study's own (1x), as multiples of it
SCALES = (0.5, 2.0)
#: the curve's metrics (higher is better for each), a subset of ``study.METRICS``
METRICS = ("unseen_pooled", "best_response_held", "sine_fast")


def _scale_name(scale: float) -> str:
    return f"scale{scale:g}"


def study_setup(study_out: Path) -> dict[str, Any]:
    """The study's robot, budget scale, overrides (its preset's included) and seeds, from its folders."""
    seeds = sorted(int(p.name.removeprefix("seed")) for p in study_out.glob("seed*") if (p / "reproduce.json").exists())
    if not seeds:
        raise ValueError(f"{study_out}: no seed<s>/reproduce.json: run `chase-escape study` first")
    status = json.loads((study_out / f"seed{seeds[0]}" / "reproduce.json").read_text())
    return {"robot": status["robot"], "budget_scale": status["budget_scale"], "overrides": status["overrides"],
            "seeds": seeds}  # fmt: skip


def run_budget_curve(out: str | Path, study_out: str | Path, rows: Sequence[str] = ("adversary", "circular", "cone"),
                     scales: Sequence[float] = SCALES, seeds: Sequence[int] = (0, 1), episodes: int = 100,
                     best_response: str | BestResponseConfig = "study", workers: int = 2,
                     train_only: bool = False) -> str:  # fmt: skip
    """Train ``rows`` (``reproduce.CMAES_ROWS`` names) at each of ``scales`` x the study's budget on
    each of ``seeds`` (resuming), test each chaser (module docstring), then write the curve; its
    markdown. The tests need the study's pooled held-out set: every study seed whose pi_adversary has
    finished. ``train_only``: train and stop, so that training can start while the study still runs;
    a point tested before the pool was complete gets its pooled test again once it has grown."""
    from chase_escape.runtime.executors import make_executor

    out, study_out = Path(out), Path(study_out)
    unknown = sorted(set(rows) - set(reproduce.CMAES_ROWS))
    if unknown:
        raise ValueError(f"rows: expected some of {list(reproduce.CMAES_ROWS)}, got {unknown}")
    setup = study_setup(study_out)
    robot, overrides = setup["robot"], setup["overrides"]
    if not train_only:
        heldout = study.pooled_heldout(study_out, setup["seeds"])
        br = study.study_best_response(best_response, robot, setup["budget_scale"], overrides)
    executor = None
    try:
        for scale in scales:
            for seed in seeds:
                folder = out / _scale_name(scale) / f"seed{seed}"
                print(f"=== {_scale_name(scale)} seed {seed}", flush=True)
                reproduce.train_all(folder, robot, scale * setup["budget_scale"], overrides, seed, rows=list(rows))
                if train_only:
                    continue
                for entry in reproduce.chaser_rows(folder, robot):
                    path = out / "evaluations" / f"{entry.label}_{_scale_name(scale)}_seed{seed}.json"
                    if entry.label == "pursuit":
                        continue
                    if path.exists():
                        result = json.loads(path.read_text())
                        if result.get("pooled_seeds") == sorted(heldout):
                            continue
                        print(f"== pooled unseen test of {entry.label} ({_scale_name(scale)}, seed {seed})", flush=True)
                        executor = executor or make_executor("pool", workers=workers)
                        pooled = study.evaluate_pooled(entry, robot, heldout, episodes, executor)
                        result = study.record_pooled(result, pooled, heldout)
                    else:
                        print(f"== testing {entry.label} ({_scale_name(scale)}, seed {seed})", flush=True)
                        executor = executor or make_executor("pool", workers=workers)
                        result = {**evaluate_point(entry, robot, seed, heldout, episodes, br, executor), "scale": scale}
                    atomic_write_bytes(path, json.dumps(result, indent=1).encode())
    finally:
        if executor is not None:
            executor.close()
    if train_only:
        return (
            f"trained {', '.join(rows)} at {', '.join(f'{x:g}x' for x in scales)} on seeds {list(seeds)}; "
            "rerun without --train-only to test them once every study seed's pi_adversary has finished"
        )
    return aggregate(out, study_out, rows, seeds)


def evaluate_point(entry: paper_tables.ChaserEntry, robot: str, seed: int, heldout: dict[int, list[str]],
                   episodes: int, br: Any, executor: Any) -> dict[str, Any]:  # fmt: skip
    """One chaser's point of the curve: the study's pooled unseen, best-response and fast-sine tests."""
    pooled = study.evaluate_pooled(entry, robot, heldout, episodes, executor)
    fast = study.fast_sine_test(entry, robot, episodes, executor)
    br_result = study.best_response_test(entry, robot, seed, br, executor)
    result = {"row": entry.label, "seed": seed, "robot": robot, "episodes": episodes, "spec": entry.spec,
              "sine_fast": fast["catch_rate"], "best_response_escape": br_result["escape_rate"],
              "best_response_held": 100.0 - br_result["escape_rate"], "best_response": br_result,
              "fall_rates": {"sine_fast": fast["fall_rate"]}}  # fmt: skip
    return study.record_pooled(result, pooled, heldout)


def _points(out: Path, study_out: Path, rows: Sequence[str], seeds: Sequence[int]) -> list[dict[str, Any]]:
    """Every (row, scale, seed) result with its run's and its chaser's env steps: the curve's own
    files and, at scale 1, the study's."""
    points = []
    for path in sorted((out / "evaluations").glob("*_scale*_seed*.json")):
        result = json.loads(path.read_text())
        folder = out / _scale_name(result["scale"]) / f"seed{result['seed']}"
        points.append({**result, **_steps(folder, result["row"])})
    for seed in seeds:
        for row in rows:
            path = study_out / "evaluations" / f"pi_{row}_seed{seed}.json"
            if path.exists():
                result = json.loads(path.read_text())
                points.append({**result, "scale": 1.0, **_steps(study_out / f"seed{seed}", f"pi_{row}")})
    return [p for p in points if p["row"].removeprefix("pi_") in rows and p["seed"] in seeds]


def _steps(folder: Path, label: str) -> dict[str, int]:
    """A row's ``env_steps`` (its run's, from ``reproduce.json``) and ``chase_env_steps`` (its chase
    iterations' alone, from its ``metrics.jsonl``; the run's where that file is missing)."""
    row = label.removeprefix("pi_")
    env_steps = int(json.loads((folder / "reproduce.json").read_text())["runs"][row]["env_steps"])
    if not (folder / row / "metrics.jsonl").exists():
        return {"env_steps": env_steps, "chase_env_steps": env_steps}
    chase_steps = sum(int(r.get("steps", 0)) for r in read_metrics(folder / row) if r.get("kind") == "chase")
    return {"env_steps": env_steps, "chase_env_steps": chase_steps}


def aggregate(out: str | Path, study_out: str | Path, rows: Sequence[str] = ("adversary", "circular", "cone"),
              seeds: Sequence[int] = (0, 1), reps: int = statistics.REPS) -> str:  # fmt: skip
    """``budget_curve.json`` / ``.md`` / ``.png`` from the curve's and the study's folders alone; the
    markdown. A (row, scale) point needs at least 2 seeds with the metric."""
    out, study_out = Path(out), Path(study_out)
    points = _points(out, study_out, rows, seeds)
    curve: dict[str, list[dict[str, Any]]] = {}
    for metric in METRICS:
        by_scale: dict[float, dict[str, list[float]]] = {}
        steps: dict[tuple[float, str], list[tuple[int, int]]] = {}
        for p in points:
            if metric in p:
                by_scale.setdefault(p["scale"], {}).setdefault(p["row"], []).append(p[metric])
                steps.setdefault((p["scale"], p["row"]), []).append((p["env_steps"], p["chase_env_steps"]))
        entries = []
        for scale in sorted(by_scale):
            scores = {row: [[v] for v in values] for row, values in by_scale[scale].items() if len(values) >= 2}
            if not scores:
                continue
            reference = study.REFERENCE if study.REFERENCE in scores else None
            for r in statistics.summary_table(scores, reference or next(iter(scores)), reps=reps):
                if reference is None:  # no pi_adversary at this budget: no comparison
                    r = {k: v for k, v in r.items() if not k.startswith("p_")}
                run_steps, chase_steps = np.mean(steps[(scale, r["row"])], axis=0)
                entries.append({**r, "scale": scale, "env_steps": float(run_steps),
                                "chase_env_steps": float(chase_steps)})  # fmt: skip
        curve[metric] = entries
    per_run_keys = ("row", "scale", "seed", "env_steps", "chase_env_steps", *METRICS)
    summary = {"rows": [f"pi_{r}" for r in rows], "seeds": list(seeds), "metrics": list(METRICS), "curve": curve,
               "reference": study.REFERENCE,
               "per_run": [{k: p[k] for k in per_run_keys if k in p} for p in points]}  # fmt: skip
    if not any(curve.values()):
        raise ValueError(f"{out}: no budget with 2 seeds of a row yet: run the budget curve first")
    atomic_write_bytes(out / "budget_curve.json", json.dumps(summary, indent=1).encode())
    text = _markdown(summary)
    atomic_write_bytes(out / "budget_curve.md", text.encode())
    _plot(summary, out / "budget_curve.png")
    return text


def _markdown(summary: dict[str, Any]) -> str:
    ref = summary["reference"]
    parts = [f"Seeds {summary['seeds']}; per row and budget (x the study's chase budget), the mean over seeds with "
             f"its 95 % stratified bootstrap interval, and P = P({ref} > row) at that budget.\n"]  # fmt: skip
    for metric, entries in summary["curve"].items():
        parts.append(f"\n### {study.METRICS[metric]}\n\n| row | budget | chaser's env steps | run's env steps | seeds "
                     "| mean [95 % CI] | P [95 % CI] |\n|---|---|---|---|---|---|---|")  # fmt: skip
        for e in sorted(entries, key=lambda e: (e["row"] != ref, e["row"], e["scale"])):
            p = e.get(f"p_{ref}_better")
            lo, hi = e.get(f"p_{ref}_better_ci", (0.0, 0.0))
            p_text = "" if p is None else f"{p:.2f} [{lo:.2f}, {hi:.2f}]"
            parts.append(f"| {e['row']} | {e['scale']:g}x | {e['chase_env_steps'] / 1e6:.1f} M "
                         f"| {e['env_steps'] / 1e6:.1f} M | {e['runs']} "
                         f"| {e['mean']:.1f} [{e['mean_ci'][0]:.1f}, {e['mean_ci'][1]:.1f}] | {p_text} |")  # fmt: skip
    return "\n".join(parts) + "\n"


def _plot(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    metrics = [m for m in summary["metrics"] if summary["curve"].get(m)]
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.4 * len(metrics), 3.6), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for k, row in enumerate(summary["rows"]):
            entries = sorted((e for e in summary["curve"][metric] if e["row"] == row), key=lambda e: e["scale"])
            if not entries:
                continue
            # equal budgets share an x: each row moved sideways by a few % so that its bars stay apart
            dodge = 1.0 + 0.04 * (k - (len(summary["rows"]) - 1) / 2)
            x = [e["chase_env_steps"] * dodge for e in entries]
            y = [e["mean"] for e in entries]
            err = [[e["mean"] - e["mean_ci"][0] for e in entries], [e["mean_ci"][1] - e["mean"] for e in entries]]
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=row.removeprefix("pi_"),
                        color="C3" if row == summary["reference"] else f"C{k}")  # fmt: skip
        ax.set_xscale("log")
        # ticks at 1, 2, 5 x 10^k in millions: matplotlib's default log labels overlap on this span
        ax.xaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v / 1e6:g} M"))
        ax.xaxis.set_minor_formatter(ticker.NullFormatter())
        ax.set_xlabel("chaser's env steps (rows dodged sideways)")
        ax.set_title(study.METRICS[metric], fontsize=9)
        ax.set_ylim(-5, 105)
    axes[0][0].set_ylabel("mean over seeds, 95 % CI")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


__all__ = ["METRICS", "SCALES", "aggregate", "evaluate_point", "run_budget_curve", "study_setup"]
