"""The paper's comparison end to end (Sec. V): train its five chasers with equal chaser budgets,
MADDPG and MATD3 for the wall-clock of pi_adversary, then Table I, Table II and Fig. 6.

=================  ======================  ====================================================
row                trainer                 what it trains against
=================  ======================  ====================================================
``cone``           ``cmaes-cone``          still targets in the cone (one chase stage)
``circular``       ``cmaes-circular``      still targets on the full ring
``zigzag``         ``cmaes-zigzag``        still targets on zigzag vertices
``single``         ``cmaes-single``        Algorithm 1, each generation against its newest adversary
``adversary``      ``cmaes-adversarial``   Algorithm 1 against the adversary ensemble
``maddpg``         ``maddpg``              both agents learning, for pi_adversary's wall-clock,
                                           control at 50 Hz, episodes as long as the CMA-ES rows,
                                           trained in escape mode (``ACTOR_CRITIC_MODE``)
``matd3``          ``matd3``               the same with MATD3
``pursuit``        none (scripted)         pure pursuit at full speed (kinematic chasers only)
=================  ======================  ====================================================

The five CMA-ES chasers share one config (the robot's preset: ``agile`` or ``small``), so each
gets the same chaser budget: ``sum(chase_iterations)`` CMA iterations of ``chaser_popsize`` x
``chase_rollouts`` episodes of ``max_steps`` steps (Algorithm 1 spends its escapee training on
top). The tables test every row against pi_adversary's trained ensemble (Table I's Adversary
column) and its held-out adversaries (Table II, bottom).

Every run lives in its own folder under ``out`` and resumes from its checkpoint; a finished run
is not touched again, so ``chase-escape reproduce`` run again after a stop continues where it was.
``reproduce.json`` says which runs have finished, their env steps and wall-clock.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from chase_escape.core.checkpoint import atomic_write_bytes

from ..algorithms import default_config, make_algorithm
from ..common.checkpoint_format import has_checkpoint
from . import paper_tables

CMAES_ROWS = {"cone": "cmaes-cone", "circular": "cmaes-circular", "zigzag": "cmaes-zigzag",
              "single": "cmaes-single", "adversary": "cmaes-adversarial"}  # fmt: skip
ACTOR_CRITIC_ROWS = ("maddpg", "matd3")
ROBOT_PRESETS = {"agile": "agile", "laikago": "small"}
#: simulation steps per actor-critic step (MATD3's default: control at 50 Hz)
ACTOR_CRITIC_REPEAT = 10
#: the actor-critic rows' training episodes: a fallen chaser lies there until the time limit and
#: keeps collecting Eq. 1's terms. Under the paper's rule (``chase``: a fall ends the episode) both
#: agents' learners teach the chaser to fall at once, which ends the progress losses an untrained
#: chaser collects (docs/marl.md). Their evaluations, and every table, use the tests' rule.
ACTOR_CRITIC_MODE = "escape"


def cmaes_config(robot: str, budget_scale: float = 1.0, overrides: Sequence[str] = (), seed: int = 0) -> Any:
    """The config every CMA-ES row trains with: the robot's preset with ``overrides``, then its chase
    and escape iterations scaled by ``budget_scale`` (an overridden budget is scaled too)."""
    if robot not in ROBOT_PRESETS:
        raise ValueError(f"--robot: expected one of {sorted(ROBOT_PRESETS)}, got {robot!r}")
    cfg = default_config("cmaes-adversarial", ROBOT_PRESETS[robot]).override(list(overrides))
    if budget_scale != 1.0:
        if not budget_scale > 0:
            raise ValueError(f"--budget-scale: expected a positive number, got {budget_scale!r}")
        cfg = dataclasses.replace(
            cfg,
            chase_iterations=tuple(max(1, round(n * budget_scale)) for n in cfg.chase_iterations),
            escape_iterations=max(1, round(cfg.escape_iterations * budget_scale)),
        )
    return dataclasses.replace(cfg, seed=seed)


def _status(out: Path) -> dict[str, Any]:
    path = out / "reproduce.json"
    return json.loads(path.read_text()) if path.exists() else {"runs": {}}


def _save_status(out: Path, status: dict[str, Any]) -> None:
    atomic_write_bytes(out / "reproduce.json", json.dumps(status, indent=1).encode())


#: config fields a resumed reproduction may change: where its episodes run, not what they are
RUN_PLACE_FIELDS = ("executor", "workers")


def _check_same_config(out: Path, status: dict[str, Any], config: dict[str, Any]) -> None:
    """Refuse to continue a folder whose runs were trained with another CMA-ES config: its rows
    would no longer share one budget and one preset, and ``reproduce.json`` would misreport them
    (a preset changed since, a ``--set`` forgotten). A ``ValueError`` naming every differing field."""
    before = status.get("cmaes_config")
    if not status.get("runs") or before is None:
        return
    # a field the folder's record lacks is a lever added since, which its runs did not use
    differ = [f"{k}: {before[k]!r} there, {v!r} now" for k, v in config.items()
              if k in before and k not in RUN_PLACE_FIELDS and before[k] != v]  # fmt: skip
    if differ:
        raise ValueError(f"reproduce: {out} holds runs trained with another config ({'; '.join(differ)}); "
                         "repeat its --set / --budget-scale / --seed, or use a new --out")  # fmt: skip


def _train(algo: str, cfg: Any, run_dir: Path) -> dict[str, Any]:
    """Train one run to its end (resuming it if it has a checkpoint); its steps and wall-clock."""
    resume = has_checkpoint(run_dir)
    trainer = make_algorithm(algo, cfg, run_dir, resume=resume)
    try:
        finished = trainer.train()  # every trainer saves its policies as it stops
        state = trainer.state
        record = {"algo": algo, "finished": bool(finished), "env_steps": int(state.steps),
                  "wall_clock_s": round(float(state.seconds), 1), "folder": str(run_dir)}  # fmt: skip
        if hasattr(state, "learner"):  # the actor-critics: their gradient updates too
            record["updates"] = int(state.learner.updates)
        return record
    finally:
        trainer.close()


def train_all(out: str | Path, robot: str = "agile", budget_scale: float = 1.0, overrides: Sequence[str] = (),
              seed: int = 0, actor_critic_steps: dict[str, int] | None = None, rows: Sequence[str] | None = None,
              actor_critic_overrides: Sequence[str] = ()) -> dict[str, Any]:  # fmt: skip
    """Train every row that has not finished yet (module docstring); returns ``reproduce.json``.
    ``actor_critic_steps`` (``{"maddpg": n, ...}``) gives those rows a budget in env steps (scaled by
    ``budget_scale``) instead of pi_adversary's wall-clock (a row it does not name keeps that), so
    that a busy machine changes how long they take, not what they learn, and falls that shorten
    episodes do not shorten it;
    ``actor_critic_overrides`` (``FIELD=VALUE``) are further settings of those rows (``num_envs=16``:
    the batched game). ``rows``: only these (names of ``CMAES_ROWS`` / ``ACTOR_CRITIC_ROWS``;
    ``None``: every row)."""
    known = (*CMAES_ROWS, *ACTOR_CRITIC_ROWS)
    wanted = set(known if rows is None else rows)
    if wanted - set(known) or not wanted:
        raise ValueError(f"rows: expected some of {list(known)}, got {list(rows or [])}")
    if set(actor_critic_steps or ()) - set(ACTOR_CRITIC_ROWS):
        raise ValueError(f"actor_critic_steps: expected budgets of some of {list(ACTOR_CRITIC_ROWS)}, "
                         f"got {actor_critic_steps}")  # fmt: skip
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    status = _status(out)
    cfg = cmaes_config(robot, budget_scale, overrides, seed)
    recorded = json.loads(cfg.to_json())
    _check_same_config(out, status, recorded)
    status.update(robot=robot, budget_scale=budget_scale, overrides=list(overrides), seed=seed,
                  cmaes_config=recorded)  # fmt: skip
    if actor_critic_steps:
        status["actor_critic_steps"] = dict(actor_critic_steps)
    if actor_critic_overrides:
        status["actor_critic_overrides"] = list(actor_critic_overrides)
    # pi_adversary first: the actor-critic runs get its wall-clock
    for row in ("adversary", "cone", "circular", "zigzag", "single"):
        if row not in wanted or status["runs"].get(row, {}).get("finished"):
            continue
        print(f"== {row}: {CMAES_ROWS[row]} ({robot})", flush=True)
        status["runs"][row] = _train(CMAES_ROWS[row], cfg, out / row)
        _save_status(out, status)
    for row in ACTOR_CRITIC_ROWS:
        if row not in wanted or status["runs"].get(row, {}).get("finished"):
            continue
        if actor_critic_steps and row in actor_critic_steps:
            limit = {
                "total_steps": max(1, round(actor_critic_steps[row] * budget_scale)),
                "max_seconds": 0.0,
                "episodes": 0,
            }
            print(f"== {row}: {limit['total_steps']} env steps ({robot})", flush=True)
        else:
            if "adversary" not in status["runs"]:
                raise ValueError(f"{row}: trains for pi_adversary's wall-clock; train the adversary row first")
            budget = status["runs"]["adversary"]["wall_clock_s"]
            limit = {"episodes": 0, "max_seconds": budget, "total_steps": 0}
            print(f"== {row}: {budget:.0f} s of training, as pi_adversary ({robot})", flush=True)
        ac = actor_critic_config(row, robot, cfg, seed, limit, actor_critic_overrides)
        status["runs"][row] = _train(row, ac, out / row)
        _save_status(out, status)
    return status


def actor_critic_config(row: str, robot: str, cmaes: Any, seed: int, limit: dict[str, Any],
                        overrides: Sequence[str] = ()) -> Any:  # fmt: skip
    """The config an actor-critic row trains with: its defaults on ``robot``, control at 50 Hz,
    episodes as long in simulated time as the CMA-ES rows' (``cmaes``: their config),
    ``ACTOR_CRITIC_MODE``, the budget fields ``limit``, then ``overrides`` (``FIELD=VALUE``)."""
    steps = max(1, round(cmaes.max_steps * cmaes.action_repeat / ACTOR_CRITIC_REPEAT))
    ac = dataclasses.replace(default_config(row), chaser=robot, seed=seed, action_repeat=ACTOR_CRITIC_REPEAT,
                             max_steps=steps, mode=ACTOR_CRITIC_MODE, **limit)  # fmt: skip
    return ac.override(list(overrides))


def chaser_rows(out: str | Path, robot: str) -> list[paper_tables.ChaserEntry]:
    """The tables' rows: every trained chaser under ``out`` (``pi_<row>``), and scripted pursuit
    where the robot takes its commands (the kinematic chasers; the Laikago has no scripted row)."""
    out = Path(out)
    rows = [paper_tables.chaser_entry(f"pi_{row}={out / row / 'chaser.npz'}")
            for row in (*CMAES_ROWS, *ACTOR_CRITIC_ROWS) if (out / row / "chaser.npz").exists()]  # fmt: skip
    if robot in paper_tables.SCRIPTED_PURSUIT_ROBOTS:
        rows.append(paper_tables.chaser_entry("pursuit"))
    return rows


def run_tables(out: str | Path, robot: str, episodes: int = 100, executor: Any = None,
               plot_seeds: tuple[int, ...] = (0, 1, 2, 3)) -> str:  # fmt: skip
    """Table I, Table II (both halves) and Fig. 6 for the rows under ``out``, in ``out/tables``."""
    out = Path(out)
    tables = out / "tables"
    chasers = chaser_rows(out, robot)
    adversary = out / "adversary"
    cross = paper_tables.cross_eval(chasers, paper_tables.escapee_set([str(adversary / "ensemble")]), episodes,
                                    executor, robot)  # fmt: skip
    sine = paper_tables.sine_test(chasers, episodes, executor, robot)
    unseen = paper_tables.unseen_test(chasers, paper_tables.escapee_set([str(adversary / "heldout")]), episodes,
                                      executor, robot)  # fmt: skip
    png = paper_tables.plot_sine_trajectories(chasers, plot_seeds, tables / "sine_trajectories.png", robot, executor)
    parts = [paper_tables.save_table(name, result, tables)[0]
             for name, result in (("cross_eval", cross), ("sine", sine), ("unseen", unseen))]  # fmt: skip
    text = (f"## Table I: cross evaluation\n\n{parts[0]}\n\n## Table II (top): sine curves\n\n{parts[1]}\n\n"
            f"## Table II (bottom): unseen adversaries\n\n{parts[2]}\n\nFig. 6: {png}\n")  # fmt: skip
    atomic_write_bytes(tables / "tables.md", text.encode())
    return text


def reproduce(out: str | Path, robot: str = "agile", episodes: int = 100, budget_scale: float = 1.0,
              overrides: Sequence[str] = (), seed: int = 0, rows: Sequence[str] | None = None,
              actor_critic_steps: dict[str, int] | None = None) -> str:  # fmt: skip
    """:func:`train_all` (``rows``: only these; ``actor_critic_steps``: as there), then
    :func:`run_tables` on the pool executor for every row trained under ``out``; the printed report.
    The tables test against pi_adversary's escapees, so ``rows`` without ``adversary`` is refused
    before any training unless ``out`` holds a trained pi_adversary."""
    from chase_escape.runtime.executors import make_executor

    if rows is not None and "adversary" not in rows and not (Path(out) / "adversary" / "chaser.npz").exists():
        raise ValueError(f"rows: the tables test every row against pi_adversary's ensemble and held-out escapees, "
                         f"and {out} has no trained adversary row; add 'adversary' to {list(rows)}")  # fmt: skip
    t0 = time.perf_counter()
    status = train_all(out, robot, budget_scale, overrides, seed, actor_critic_steps, rows=rows)
    executor = make_executor("pool", workers=status["cmaes_config"]["workers"])
    try:
        text = run_tables(out, robot, episodes, executor)
    finally:
        executor.close()
    runs = "\n".join(f"- {row}: {r['algo']}, {r['env_steps']:,} env steps, {r['wall_clock_s'] / 60:.1f} min"
                     for row, r in status["runs"].items())  # fmt: skip
    return (
        f"{text}\n## Runs\n\n{runs}\n\nthis invocation: {(time.perf_counter() - t0) / 60:.1f} min; tables: {out}/tables"
    )
