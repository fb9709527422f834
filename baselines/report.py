"""The end of a run: evaluation summary, learning curve and a video of the chaser, from a run folder.

``evaluate_run`` reads only the folder (``run.json``, ``chaser.npz``, ``ensemble/``, ``heldout/``),
so ``chase-escape eval --run DIR`` works on any finished or partial run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from chase_escape import parallel_env, record_episode
from chase_escape.checkpoint import atomic_write_bytes
from chase_escape.evaluation import evaluate
from chase_escape.executors import make_executor
from chase_escape.metrics import format_summary

from .config import CMAESConfig
from .plots import learning_curve


def run_escapees(run_dir: Path, folder: str) -> list[str]:
    return [f"mlp:{p}" for p in sorted((run_dir / folder).glob("*.npz"))]


def evaluate_run(run_dir: str | Path, episodes: int = 20, executor: Any = None, seed: int = 0) -> dict[str, Any]:
    """Evaluate a run's chaser against its training ensemble and its held-out adversaries."""
    run_dir = Path(run_dir)
    run = json.loads((run_dir / "run.json").read_text())
    cfg = CMAESConfig.from_json(json.dumps(run["config"]))
    chaser = f"mlp:{run_dir / 'chaser.npz'}"
    sets = {"ensemble": ["static", *run_escapees(run_dir, "ensemble")], "heldout": run_escapees(run_dir, "heldout")}
    results: dict[str, Any] = {}
    own = executor is None
    executor = executor or make_executor(cfg.executor, workers=cfg.workers)
    try:
        for name, escapees in sets.items():
            if escapees:
                ev = evaluate(cfg.env_kwargs("learned", "chase"), chaser, escapees, episodes, seed, executor,
                              symmetry_weight=cfg.symmetry_weight)  # fmt: skip
                results[name] = ev.summary
        baseline = run["algo"].removeprefix("cmaes-")
        if baseline in ("cone", "circular", "zigzag"):
            ev = evaluate(cfg.env_kwargs(baseline, "chase"), chaser, None, episodes, seed, executor)
            results[baseline] = ev.summary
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
    from .plots import actor_critic_curves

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
