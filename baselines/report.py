"""The end of a run: evaluation summary, learning curve and a video of the chaser, from a run folder.

``evaluate_run`` reads only the folder (``run.json``, ``chaser.npz``, ``ensemble/``, ``heldout/``),
so ``chase-escape eval --run DIR`` works on any finished or partial run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from chase_escape import parallel_env, record_episode
from chase_escape.core.checkpoint import atomic_write_bytes
from chase_escape.core.metrics import format_summary
from chase_escape.runtime.evaluation import evaluate
from chase_escape.runtime.executors import make_executor

from .algorithms import read_run
from .common.base import RunError
from .common.plots import learning_curve


def run_escapees(run_dir: Path, folder: str) -> list[str]:
    return [f"mlp:{p}" for p in sorted((run_dir / folder).glob("*.npz"))]


def run_chaser(run_dir: str | Path) -> Path:
    """The chaser a run folder holds: ``chaser.npz``, or for a CMA-ES run stopped before its first
    chase stage ended, ``chaser_current.npz`` (its CMA mean at the stop)."""
    run_dir = Path(run_dir)
    for name in ("chaser.npz", "chaser_current.npz"):
        if (run_dir / name).exists():
            return run_dir / name
    raise RunError(f"{run_dir}: no chaser.npz or chaser_current.npz yet (a run writes chaser.npz when it ends, and "
                   f"a CMA-ES run when each chase stage ends; a CMA-ES run stopped before that writes "
                   f"chaser_current.npz)")  # fmt: skip


def evaluate_run(run_dir: str | Path, episodes: int = 20, executor: Any = None, seed: int = 0) -> dict[str, Any]:
    """Evaluate a run's chaser, reading only its folder, for every algorithm: a CMA-ES run against its
    training ensemble and its held-out adversaries (and a hand-designed run in its own scenario), a
    MADDPG / MATD3 run against its learned escapee (or the escapee it trained against), an SB3 run
    against its training escapees."""
    run_dir = Path(run_dir)
    spec, cfg = read_run(run_dir)
    chaser_spec = f"mlp:{run_chaser(run_dir)}"
    jobs: list[tuple[str, dict[str, Any], str | list[str] | None, float]]  # (name, env, escapees, symmetry)
    if spec.family == "cmaes":
        # the ensemble the run trained with: pi_a^0, the registered extra_escapees, the learned ones
        ensemble = ["static", *cfg.extra_escapees, *run_escapees(run_dir, "ensemble")]
        sets = {"ensemble": ensemble, "heldout": run_escapees(run_dir, "heldout")}
        jobs = [(name, cfg.env_kwargs("learned", "chase"), escapees, cfg.symmetry_weight)
                for name, escapees in sets.items() if escapees]  # fmt: skip
        baseline = spec.name.removeprefix("cmaes-")
        if baseline in ("cone", "circular", "zigzag"):
            jobs.append((baseline, cfg.env_kwargs(baseline, "chase"), None, 0.0))
    elif spec.family == "actor-critic":
        learned = run_dir / "escapee.npz"
        escapee = f"mlp:{learned}" if cfg.escapee_learns and learned.exists() else cfg.escapee
        jobs = [("escapee", cfg.env_kwargs(), escapee, 0.0)]
    else:
        jobs = [("escapees", cfg.env_kwargs(), list(cfg.escapees), 0.0)]
    results: dict[str, Any] = {}
    own = executor is None
    executor = executor or make_executor(getattr(cfg, "executor", "pool"), workers=getattr(cfg, "workers", 2))
    try:
        for name, env_kwargs, escapees, symmetry_weight in jobs:
            ev = evaluate(env_kwargs, chaser_spec, escapees, episodes, seed, executor, symmetry_weight=symmetry_weight)
            results[name] = ev.summary
    finally:
        if own:
            executor.close()
    return results


def final_report(trainer: Any, episodes: int = 20, video: bool = True) -> str:
    """Evaluate, plot and film a finished run; write ``summary.json``; return the printed summary."""
    if trainer.algo in ("maddpg", "matd3"):
        return actor_critic_report(trainer, episodes, video)
    if trainer.algo.startswith("sb3-"):
        return sb3_report(trainer, episodes)
    run_dir = trainer.run_dir
    results = evaluate_run(run_dir, episodes, trainer.executor)
    atomic_write_bytes(run_dir / "summary.json", json.dumps(results, indent=1).encode())
    learning_curve(trainer.state.log, run_dir / "learning_curve.png")
    lines = [f"run {run_dir} ({trainer.algo}, {trainer.cfg.chaser}): "
             f"{trainer.state.steps:,} env steps in {trainer.state.seconds / 60:.1f} min"]  # fmt: skip
    for name, summary in results.items():
        label = {"ensemble": "vs the training ensemble", "heldout": "vs held-out (unseen) adversaries"}.get(name, name)
        lines += [f"-- {label}", format_summary(summary)]
    if video:
        lines.append(f"video: {film(run_dir, trainer.cfg)}")
    lines.append(f"learning curve: {run_dir / 'learning_curve.png'}")
    return "\n".join(lines)


def film(run_dir: Path, cfg: Any, seed: int = 0) -> Path:
    """``chaser.gif``: the trained chaser against a held-out adversary (or the static one)."""
    held = run_escapees(run_dir, "heldout")
    env = parallel_env(**cfg.env_kwargs("learned", "chase"), render_mode="rgb_array")
    try:
        return record_episode(env, f"mlp:{run_dir / 'chaser.npz'}", run_dir / "chaser.gif",
                              escapee=held[0] if held else "static", seed=seed, frame_every=20)  # fmt: skip
    finally:
        env.close()


def actor_critic_report(trainer: Any, episodes: int = 20, video: bool = True) -> str:
    """MADDPG / MATD3: evaluation of both actors, per-episode learning curves (paper Fig. 5 right)."""
    from .common.plots import actor_critic_curves

    run_dir, cfg, pols = trainer.run_dir, trainer.cfg, trainer.policies()
    summary = evaluate(cfg.env_kwargs(), pols["chaser"], pols.get("escapee", cfg.escapee), episodes, 0).summary
    atomic_write_bytes(run_dir / "summary.json", json.dumps(summary, indent=1).encode())
    actor_critic_curves(trainer.state.log, run_dir / "learning_curve.png")
    lines = [f"run {run_dir} ({trainer.algo}, {cfg.chaser}): {trainer.state.steps:,} env steps in "
             f"{trainer.state.seconds / 60:.1f} min", format_summary(summary)]  # fmt: skip
    if video:
        env = parallel_env(**cfg.env_kwargs(), render_mode="rgb_array")
        try:
            path = record_episode(env, pols["chaser"], run_dir / "chaser.gif", escapee=pols.get("escapee", cfg.escapee),
                                  seed=0, frame_every=2)  # fmt: skip
        finally:
            env.close()
        lines.append(f"video: {path}")
    lines.append(f"learning curve: {run_dir / 'learning_curve.png'}")
    return "\n".join(lines)


def sb3_report(trainer: Any, episodes: int = 20) -> str:
    """SB3 chasers: the exported policy evaluated against the training escapees."""
    cfg = trainer.cfg
    summary = evaluate(cfg.env_kwargs(), trainer.policies()["chaser"], list(cfg.escapees), episodes, 0).summary
    atomic_write_bytes(trainer.run_dir / "summary.json", json.dumps(summary, indent=1).encode())
    return (
        f"run {trainer.run_dir} ({trainer.algo}, {cfg.chaser}): {trainer.steps:,} env steps\n{format_summary(summary)}"
    )
