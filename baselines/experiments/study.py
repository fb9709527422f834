"""The seed study: does the adversary ensemble teach a chaser more than hand-designed
environments do? Every row of :mod:`.reproduce` on several seeds at equal chaser budget, tested
where no single run can tune to, aggregated with intervals (:mod:`.statistics`).

::

    out/
      seed<s>/                      a ``reproduce`` folder per seed (every row, resumable)
      evaluations/<row>_seed<s>.json    one per chaser, written once (a rerun skips it)
      aggregate.json, aggregate.md, aggregate.png   rebuilt from the folders alone

The rows train with the robot's preset and ``STUDY_OVERRIDES``; MADDPG / MATD3 with a budget in
env steps, ``ACTOR_CRITIC_STEPS``, on the batched game (``ACTOR_CRITIC_OVERRIDES``). Per chaser
(``pi_<row>`` of seed ``s``, and scripted pursuit):

- ``unseen_pooled``: catch rate (%) in the held-out test against the **pooled held-out adversaries
  of every seed** (each episode draws one), so a chaser meets the other seeds' adversaries as well
  as its own; ``unseen_own``: against its own seed's held-out set only (the paper's Table II);
- ``sine``: catch rate (%) on the paper's sine curves (Table II, top); ``sine_fast``: on the same
  curves run at 2.3 m/s (``FAST_SINE``), where the paper's set saturates;
- ``best_response_escape``: the rate (%) at which K fresh escapees trained against this chaser alone
  escape it (:mod:`.best_response`; lower is better), ``best_response_held`` = 100 minus it;
- ``unseen_scripted``: catch rate (%) in the held-out test against scripted escapees of other
  families than the LearnToEscape networks every row trains against (``SCRIPTED_UNSEEN``, written
  without reference to any training: fleeing straight, circling, random twists, breaking sideways
  at close range, fleeing on a zigzag), the mean over the families of ``episodes`` each.

The aggregate gives, per metric and row, the mean and IQM over seeds with 95 % bootstrap intervals
and the probability that pi_adversary beats the row, ``P(pi_adversary > row)`` with its interval.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from chase_escape.core.checkpoint import atomic_write_bytes
from chase_escape.core.scenarios import Sine

from . import paper_tables, reproduce, statistics
from .best_response import PRESETS, BestResponseConfig, entry_exploitability

#: the aggregate's metrics: higher is better for each (the probability of improvement reads so)
METRICS = {
    "unseen_pooled": "unseen catch, pooled held-out sets (%)",
    "unseen_own": "unseen catch, own held-out set (%)",
    "sine": "sine-curve catch (%)",
    "sine_fast": "sine-curve catch, targets at 2.3 m/s (%)",
    "best_response_held": "100 - best-response escape rate (%)",
    "unseen_scripted": "unseen catch, scripted escapees of other families (%)",
}
#: the scripted escapees of ``unseen_scripted`` (built-ins of :mod:`chase_escape.policies.escapees`)
SCRIPTED_UNSEEN = ("flee", "circle", "random", "sidestep", "weave")
REFERENCE = "pi_adversary"


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` or ``"0,2,5"`` (or a mix) as a sorted list of distinct seeds."""
    seeds: set[int] = set()
    try:
        for part in text.split(","):
            lo, sep, hi = part.strip().partition("-")
            seeds.update(range(int(lo), int(hi) + 1) if sep else [int(lo)])
    except ValueError:
        raise ValueError(f"--seeds: expected e.g. 0-4 or 0,2,5, got {text!r}") from None
    if not seeds:
        raise ValueError(f"--seeds: expected at least one seed, got {text!r}")
    return sorted(seeds)


def pooled_heldout(out: Path, seeds: list[int]) -> dict[int, list[str]]:
    """Each seed's held-out adversaries (``seed<s>/adversary/heldout/*.npz``) as escapee specs."""
    sets = {}
    for s in seeds:
        folder = out / f"seed{s}" / "adversary" / "heldout"
        if not folder.is_dir():
            raise ValueError(f"{folder}: no held-out adversaries (seed {s}'s pi_adversary has not finished)")
        sets[s] = paper_tables.escapee_set([str(folder)])
    return sets


#: the study's preset: the robot's (``agile``) with these fields, each decided by a measurement on
#: two seeds (docs/experiments/study_preset.md); ``--set`` adds to them
STUDY_OVERRIDES = ("escapee_forward=true", "warm_sigma0=0.03", "escape_iterations=100")
#: the harder sine set: the paper's curves (same amplitudes, frequencies, start, escape distance and
#: seeds) run at 2.3 m/s instead of 2 (the agile chaser's top speed is 2.5), where the paper's set
#: saturates (pi_circular and pi_zigzag catch 100 %; at 2.3 m/s they catch 54 % and 50 %, pi_cone 26 %,
#: pursuit 4 %: docs/experiments/study_preset.md)
FAST_SINE = Sine(speed=2.3)
#: variants of a row beyond the paper, each ``name: (row, overrides)``: the
#: row trained again with the study's preset, budget and seed plus ``overrides``, in
#: ``out/variants/<name>/seed<s>/``, and tested as the study's rows are, as ``pi_<row>_<name>``.
#: ``pfsp``: Algorithm 1 meeting the adversaries its chaser catches least most often (prioritised
#: fictitious self-play, ``CMAESConfig.ensemble_sampling``)
#: ``escape_mode``: pi_circular trained under the actor-critics' fall rule (docs/marl.md): its chase
#: rollouts in escape mode without the preset's fall terms, to tell whether that rule changes a row
VARIANTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "pfsp": ("adversary", ("ensemble_sampling=pfsp",)),
    "escape_mode": ("circular", ("chase_mode=escape", "fall_penalty=0", "fall_time_penalty=0")),
}
#: MADDPG / MATD3 budgets in env steps (scaled by ``--budget-scale``): what each reached in
#: pi_adversary's 442.6 s of training (docs/results/agile_reproduction_360_seed1) with the settings
#: below, both agents learning, the two measured side by side on the 2-core machine (docs/marl.md);
#: fixed so that a busy machine changes the study's wall-clock, not its results, and so that falls,
#: which shorten episodes, cannot shorten the budget (measured on the agile chaser: on the Laikago
#: these rows keep pi_adversary's wall-clock, ``actor_critic_steps``)
ACTOR_CRITIC_STEPS = {"maddpg": 95_120, "matd3": 87_993}
#: the actor-critic rows' settings beyond reproduce's on the agile chaser: 16 games side by side in
#: the batched game (one actor forward for all, 16 transitions stored per step; updates per env step
#: unchanged), and an evaluation every 10th round of 16 episodes
ACTOR_CRITIC_OVERRIDES = ("num_envs=16", "eval_every=160")


def actor_critic_steps(robot: str) -> dict[str, int] | None:
    """``ACTOR_CRITIC_STEPS`` on the agile chaser, where they were measured; ``None`` (pi_adversary's
    wall-clock, as ``reproduce``) on a robot whose env steps cost another time."""
    return ACTOR_CRITIC_STEPS if robot == "agile" else None


def actor_critic_overrides(robot: str) -> tuple[str, ...]:
    """``ACTOR_CRITIC_OVERRIDES`` where the batched game has the robot (the kinematic chasers); none
    for the Laikago, whose actor-critics collect from the single env."""
    return ACTOR_CRITIC_OVERRIDES if robot == "agile" else ()


def fast_sine_test(entry: paper_tables.ChaserEntry, robot: str, episodes: int, executor: Any) -> dict[str, Any]:
    """The paper's sine test with the targets at ``FAST_SINE``'s speed (``chase-escape sine
    --target-speed 2.3``): the evaluation summary."""
    result = paper_tables.sine_test([entry], episodes, executor, robot, target_speed=FAST_SINE.speed)
    return result["rows"][entry.label]


def best_response_test(entry: paper_tables.ChaserEntry, robot: str, seed: int, br: BestResponseConfig,
                       executor: Any) -> dict[str, Any]:  # fmt: skip
    """``br``'s fresh escapees trained against this chaser alone (their seeds offset by ``seed``)
    and the rate at which they escape it (:func:`.best_response.exploitability`)."""
    return entry_exploitability(entry, robot, dataclasses.replace(br, seed=br.seed + seed), executor)


def evaluate_own(entry: paper_tables.ChaserEntry, robot: str, seed: int, heldout: list[str], episodes: int,
                 br: BestResponseConfig, executor: Any) -> dict[str, Any]:  # fmt: skip
    """The metrics of one chaser of seed ``seed`` that need only its own seed's folder."""
    unseen_own = paper_tables.unseen_test([entry], heldout, episodes, executor, robot)["rows"][entry.label]
    sine = paper_tables.sine_test([entry], episodes, executor, robot)["rows"][entry.label]
    fast = fast_sine_test(entry, robot, episodes, executor)
    br_result = best_response_test(entry, robot, seed, br, executor)
    return {"row": entry.label, "seed": seed, "robot": robot, "episodes": episodes, "spec": entry.spec,
            "unseen_own": unseen_own["catch_rate"], "sine": sine["catch_rate"], "sine_fast": fast["catch_rate"],
            "best_response_escape": br_result["escape_rate"], "best_response_held": 100.0 - br_result["escape_rate"],
            "best_response": br_result,
            "fall_rates": {"unseen_own": unseen_own["fall_rate"], "sine": sine["fall_rate"],
                           "sine_fast": fast["fall_rate"]}}  # fmt: skip


def evaluate_pooled(entry: paper_tables.ChaserEntry, robot: str, heldout: dict[int, list[str]], episodes: int,
                    executor: Any) -> dict[str, Any]:  # fmt: skip
    """Unseen catch against the pooled held-out adversaries of every seed in ``heldout``."""
    pooled = [spec for s in sorted(heldout) for spec in heldout[s]]
    return paper_tables.unseen_test([entry], pooled, episodes, executor, robot)["rows"][entry.label]


def evaluate_scripted(entry: paper_tables.ChaserEntry, robot: str, episodes: int, executor: Any) -> dict[str, Any]:
    """Unseen catch against each of ``SCRIPTED_UNSEEN``: ``{"catch_rate", "fall_rate", "per_family"}``,
    the rates the mean over the families."""
    per_family = {}
    for name in SCRIPTED_UNSEEN:
        row = paper_tables.unseen_test([entry], [name], episodes, executor, robot)["rows"][entry.label]
        per_family[name] = {"catch_rate": row["catch_rate"], "fall_rate": row["fall_rate"]}
    mean = {k: sum(f[k] for f in per_family.values()) / len(per_family) for k in ("catch_rate", "fall_rate")}
    return {**mean, "per_family": per_family}


def record_scripted(result: dict[str, Any], scripted: dict[str, Any]) -> dict[str, Any]:
    """``result`` with ``evaluate_scripted``'s outcome (and which families it covers)."""
    fall_rates = {**result.get("fall_rates", {}), "unseen_scripted": scripted["fall_rate"]}
    return {**result, "unseen_scripted": scripted["catch_rate"], "scripted_families": list(SCRIPTED_UNSEEN),
            "unseen_scripted_per_family": scripted["per_family"], "fall_rates": fall_rates}  # fmt: skip


def record_pooled(result: dict[str, Any], pooled: dict[str, Any], heldout: dict[int, list[str]]) -> dict[str, Any]:
    """``result`` with ``evaluate_pooled``'s outcome on ``heldout``: its catch rate, fall rate and
    the pool it was tested on (which seeds, how many adversaries), so that a grown pool is seen."""
    return {**result, "unseen_pooled": pooled["catch_rate"], "pooled_seeds": sorted(heldout),
            "pooled_adversaries": sum(len(v) for v in heldout.values()),
            "fall_rates": {**result.get("fall_rates", {}), "unseen_pooled": pooled["fall_rate"]}}  # fmt: skip


def study_best_response(best_response: str | BestResponseConfig, robot: str, budget_scale: float,
                        overrides: Sequence[str]) -> BestResponseConfig:  # fmt: skip
    """The best-response budget (a ``best_response.PRESETS`` name or a config), reading the dot-bot
    as the study's escapees do (``escapee_forward`` of the rows' config)."""
    br = PRESETS[best_response] if isinstance(best_response, str) else best_response
    return dataclasses.replace(br, forward=reproduce.cmaes_config(robot, budget_scale, overrides).escapee_forward)


def variant_folder(out: Path, name: str, seed: int) -> Path:
    """Where variant ``name`` (of ``VARIANTS``) of seed ``seed`` trains: a ``reproduce`` folder."""
    return out / "variants" / name / f"seed{seed}"


def chasers_of_seed(out: Path, robot: str, seed: int, variants: Sequence[str] = ()) -> list[paper_tables.ChaserEntry]:
    """The chasers the study tests for ``seed``: its rows (``reproduce.chaser_rows``) and each
    trained variant of ``variants`` (labelled ``pi_<row>_<name>``)."""
    entries = reproduce.chaser_rows(out / f"seed{seed}", robot)
    for name in variants:
        row = VARIANTS[name][0]
        path = variant_folder(out, name, seed) / row / "chaser.npz"
        if path.exists():
            entries.append(paper_tables.chaser_entry(f"pi_{row}_{name}={path}"))
    return entries


def run_study(out: str | Path, robot: str = "agile", seeds: Sequence[int] = (0, 1, 2, 3, 4), budget_scale: float = 1.0,
              overrides: Sequence[str] = (), episodes: int = 100, best_response: str | BestResponseConfig = "study",
              workers: int = 2, variants: Sequence[str] = (),
              variant_seeds: Sequence[int] | None = None) -> str:  # fmt: skip
    """Per seed: train every row (resuming) and each of ``variants`` (``VARIANTS`` names), then test
    each chaser on what its own seed gives (a variant's own-seed unseen test uses the seed's
    pi_adversary's held-out set, as every row's does); then unseen catch on the pooled held-out sets
    of ``seeds``, and against the scripted escapees; then the aggregate. Every result is a file
    under ``out/evaluations`` written once, so a rerun continues where it stopped and a partial
    study already aggregates the seeds it has. ``variant_seeds``: train the variants on these seeds
    only (``None``: on every seed); the pooled test still pools the held-out sets of ``seeds``."""
    from chase_escape.runtime.executors import make_executor

    out = Path(out)
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown:
        raise ValueError(f"variants: expected some of {sorted(VARIANTS)}, got {unknown}")
    overrides = [*STUDY_OVERRIDES, *overrides]
    br = study_best_response(best_response, robot, budget_scale, overrides)
    evaluations = out / "evaluations"
    executor = None
    try:
        for seed in seeds:
            print(f"=== seed {seed}", flush=True)
            reproduce.train_all(out / f"seed{seed}", robot, budget_scale, overrides, seed, actor_critic_steps(robot),
                                actor_critic_overrides=actor_critic_overrides(robot))  # fmt: skip
            for name in variants if variant_seeds is None or seed in variant_seeds else ():
                row, extra = VARIANTS[name]
                print(f"=== variant {name} of seed {seed}", flush=True)
                reproduce.train_all(variant_folder(out, name, seed), robot, budget_scale, [*overrides, *extra], seed,
                                    rows=[row])  # fmt: skip
            own_heldout = pooled_heldout(out, [seed])[seed]
            for entry in chasers_of_seed(out, robot, seed, variants):
                path = evaluations / f"{entry.label}_seed{seed}.json"
                if path.exists():
                    continue
                print(f"== testing {entry.label} of seed {seed}", flush=True)
                executor = executor or make_executor("pool", workers=workers)
                result = evaluate_own(entry, robot, seed, own_heldout, episodes, br, executor)
                atomic_write_bytes(path, json.dumps(result, indent=1).encode())
        heldout = pooled_heldout(out, list(seeds))
        for seed in seeds:  # the tests that need every seed's rows, or came after the first ones
            for entry in chasers_of_seed(out, robot, seed, variants):
                path = evaluations / f"{entry.label}_seed{seed}.json"
                result = json.loads(path.read_text())
                pooled_due = result.get("pooled_seeds") != sorted(heldout)
                scripted_due = result.get("scripted_families") != list(SCRIPTED_UNSEEN)
                if not (pooled_due or scripted_due):
                    continue
                executor = executor or make_executor("pool", workers=workers)
                if pooled_due:
                    print(f"== pooled unseen test of {entry.label} of seed {seed}", flush=True)
                    result = record_pooled(result, evaluate_pooled(entry, robot, heldout, episodes, executor), heldout)
                if scripted_due:
                    print(f"== scripted unseen test of {entry.label} of seed {seed}", flush=True)
                    result = record_scripted(result, evaluate_scripted(entry, robot, episodes, executor))
                atomic_write_bytes(path, json.dumps(result, indent=1).encode())
    finally:
        if executor is not None:
            executor.close()
    return aggregate(out)


def aggregate(out: str | Path, reps: int = statistics.REPS) -> str:
    """``aggregate.json`` / ``.md`` / ``.png`` from ``out/evaluations`` alone; the markdown."""
    out = Path(out)
    results = [json.loads(p.read_text()) for p in sorted((out / "evaluations").glob("*_seed*.json"))]
    if not results:
        raise ValueError(f"{out}: no evaluations/ yet: run the study first")
    rows = sorted({r["row"] for r in results}, key=lambda r: (r != REFERENCE, r))
    seeds = sorted({r["seed"] for r in results})
    variants = [f"pi_{row}_{name}" for name, (row, _) in VARIANTS.items() if f"pi_{row}_{name}" in rows]
    tables: dict[str, list[dict]] = {}
    variant_tables: dict[str, dict[str, list[dict]]] = {}
    for metric in METRICS:
        scores = {row: [[r[metric]] for r in results if r["row"] == row and metric in r] for row in rows}
        usable = {row: s for row, s in scores.items() if len(s) >= 2}
        if REFERENCE in usable:
            tables[metric] = statistics.summary_table(usable, REFERENCE, reps=reps)
        for variant in variants:  # the same comparison with the variant in pi_adversary's place
            if variant in usable:
                variant_tables.setdefault(variant, {})[metric] = statistics.summary_table(usable, variant, reps=reps)
    summary = {"seeds": seeds, "rows": rows, "metrics": METRICS, "tables": tables, "reference": REFERENCE,
               "per_run": [{k: r[k] for k in ("row", "seed", *METRICS) if k in r} for r in results]}  # fmt: skip
    if variant_tables:
        summary["variant_tables"] = variant_tables
    atomic_write_bytes(out / "aggregate.json", json.dumps(summary, indent=1).encode())
    text = _markdown(summary)
    atomic_write_bytes(out / "aggregate.md", text.encode())
    _plot(summary, out / "aggregate.png")
    return text


def _markdown(summary: dict[str, Any]) -> str:
    parts = [f"Seeds {summary['seeds']}; mean and IQM over seeds with 95 % stratified bootstrap intervals; "
             f"P = P({REFERENCE} > row) with its interval (scipy.stats.bootstrap, percentile); n = seeds per row "
             "that a two-sided test of the two means (5 %) needs to show the measured difference with 80 % "
             "power, from the measured spread (statistics.seeds_needed; - where the means are equal).\n"]  # fmt: skip
    for metric, table in summary["tables"].items():
        parts.append(f"\n### {METRICS[metric]}\n\n| row | seeds | mean [95 % CI] | IQM [95 % CI] | P [95 % CI] | n |\n"
                     "|---|---|---|---|---|---|")  # fmt: skip
        for r in table:
            p = r.get(f"p_{REFERENCE}_better")
            p_text = "" if p is None else f"{p:.2f} [{r[f'p_{REFERENCE}_better_ci'][0]:.2f}, " \
                                          f"{r[f'p_{REFERENCE}_better_ci'][1]:.2f}]"  # fmt: skip
            n_text = "" if r["row"] == REFERENCE else str(r.get("seeds_needed") or "-")
            parts.append(f"| {r['row']} | {r['runs']} | {r['mean']:.1f} [{r['mean_ci'][0]:.1f}, {r['mean_ci'][1]:.1f}] "
                         f"| {r['iqm']:.1f} [{r['iqm_ci'][0]:.1f}, {r['iqm_ci'][1]:.1f}] | {p_text} "
                         f"| {n_text} |")  # fmt: skip
    for variant, by_metric in summary.get("variant_tables", {}).items():
        parts.append(f"\n### {variant} in {REFERENCE}'s place\n\nP = P({variant} > row) with its interval, n as "
                     "above.\n\n| metric | row | P [95 % CI] | n |\n|---|---|---|---|")  # fmt: skip
        for metric, table in by_metric.items():
            for r in table:
                if r["row"] != variant:
                    lo, hi = r[f"p_{variant}_better_ci"]
                    parts.append(f"| {metric} | {r['row']} | {r[f'p_{variant}_better']:.2f} [{lo:.2f}, {hi:.2f}] "
                                 f"| {r.get('seeds_needed') or '-'} |")  # fmt: skip
    return "\n".join(parts) + "\n"


def _plot(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = list(summary["tables"])
    fig, axes = plt.subplots(1, max(1, len(metrics)), figsize=(4.2 * max(1, len(metrics)), 3.6), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        table = summary["tables"][metric]
        for i, r in enumerate(table):
            per_seed = [p[metric] for p in summary["per_run"] if p["row"] == r["row"] and metric in p]
            ax.plot([i] * len(per_seed), per_seed, "o", color="0.7", ms=4)
            ax.errorbar(i, r["iqm"], yerr=[[r["iqm"] - r["iqm_ci"][0]], [r["iqm_ci"][1] - r["iqm"]]], fmt="s",
                        color="C3" if r["row"] == REFERENCE else "C0", capsize=3)  # fmt: skip
        ax.set_xticks(range(len(table)), [r["row"].removeprefix("pi_") for r in table], rotation=45, ha="right")
        ax.set_title(METRICS[metric], fontsize=9)
        ax.set_ylim(-5, 105)
    axes[0][0].set_ylabel("IQM over seeds, 95 % CI (grey: seeds)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


__all__ = [
    "ACTOR_CRITIC_OVERRIDES",
    "ACTOR_CRITIC_STEPS",
    "METRICS",
    "SCRIPTED_UNSEEN",
    "STUDY_OVERRIDES",
    "VARIANTS",
    "aggregate",
    "chasers_of_seed",
    "evaluate_own",
    "evaluate_pooled",
    "evaluate_scripted",
    "parse_seeds",
    "pooled_heldout",
    "run_study",
    "variant_folder",
]
