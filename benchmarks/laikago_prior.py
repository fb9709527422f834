"""The Laikago's locomotion prior: the ceiling's straight-line runner (``docs/results/laikago_ceiling``)
trained further to turn, in stages of CMA-ES on the ``turn`` scenario (``cmaes-turn``: still
targets 5-8 m away at bearings within +-90 deg, re-placed on every catch), each stage warm-started
(``init_chaser``) from the one before with the ``small`` preset's levers, then measured.

Stage ``k`` trains ``--iterations`` chase iterations with seed ``k - 1`` in ``OUT/stage<k>``
(resumable; a finished stage is reused). The last stage's chaser is the prior
(``OUT/chaser.npz``). Then its envelope, and the start's for comparison: top speed on the
``straight`` scenario (``laikago_ceiling.measure``: mean and best 1-s forward speed, falls), and
speed, turn rate, lateral acceleration and falls over the chase scenarios
(``laikago_envelope.py``'s tracks), written to ``OUT/prior.json``::

    python benchmarks/laikago_prior.py --out runs/laikago_prior --stages 3 --iterations 80
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the sibling benchmarks

import laikago_ceiling  # noqa: E402
import laikago_envelope  # noqa: E402

from chase_escape.core.scenarios import Turn  # noqa: E402
from chase_escape_baselines.algorithms import default_config, make_algorithm  # noqa: E402
from chase_escape_baselines.common.checkpoint_format import has_checkpoint  # noqa: E402

START = "docs/results/laikago_ceiling/chaser.npz"
#: the top-speed test at the prior's distances: still targets 5-8 m dead ahead, re-placed ahead on
#: each catch (``straight``'s 50-m target lies far outside what the prior observed in training)
AHEAD = Turn(half_angle_deg=0.0)


def train_stage(out: Path, init: str, iterations: int, seed: int) -> dict:
    """One warm-started ``cmaes-turn`` stage (resumed, or reused when done): its env steps and seconds."""
    cfg = default_config("cmaes-turn", "small").override(
        ["generations=1", f"chase_iterations={iterations}", f"init_chaser={init}", f"seed={seed}"]
    )
    metrics = out / "metrics.jsonl"
    done = (out / "chaser.npz").exists() and json.loads(metrics.read_text().splitlines()[-1])["iteration"] >= iterations
    if not done:
        trainer = make_algorithm("cmaes-turn", cfg, out, resume=has_checkpoint(out))
        try:
            trainer.train()
        finally:
            trainer.close()
    last = json.loads(metrics.read_text().splitlines()[-1])
    return {"stage": out.name, "init_chaser": init, "seed": seed, "iterations": iterations,
            "env_steps": int(last["total_steps"]), "seconds": float(last["total_seconds"]),
            "final_sigma": float(last["sigma"])}  # fmt: skip


def chase_envelope(chaser: str, episodes: int, workers: int) -> dict:
    """Speed, turn rate, lateral acceleration and falls over the envelope benchmark's scenarios
    (8-s episodes, its smoothing window and fall look-back)."""
    jobs = [(chaser, s, laikago_envelope.SEED + i, 8.0) for s in laikago_envelope.SCENARIOS for i in range(episodes)]
    with ProcessPoolExecutor(workers) as pool:
        tracks = list(pool.map(laikago_envelope.track, *zip(*jobs)))
    return laikago_envelope.envelope(tracks, window=0.1, before=0.5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/laikago_prior"))
    ap.add_argument("--start", default=START, help="the chaser stage 1 starts from")
    ap.add_argument("--stages", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=80, help="chase iterations per stage")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per measurement and scenario")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    stages, init = [], args.start
    for k in range(1, args.stages + 1):
        stages.append(train_stage(args.out / f"stage{k}", init, args.iterations, k - 1))
        init = str(args.out / f"stage{k}" / "chaser.npz")
    shutil.copyfile(init, args.out / "chaser.npz")
    cfg = dataclasses.replace(default_config("cmaes-turn", "small"), generations=1)
    measured: dict[str, dict[str, Any]] = {}
    for name, path in (("start", args.start), ("prior", str(args.out / "chaser.npz"))):
        straight = laikago_ceiling.measure(cfg, Path(path), args.episodes)
        ahead = laikago_ceiling.measure(cfg, Path(path), args.episodes, scenario=AHEAD)
        turns = chase_envelope(path, args.episodes, args.workers)
        measured[name] = {"path": path, "straight": straight, "ahead": ahead, "envelope": turns}
    result = {"command": f"python benchmarks/laikago_prior.py --out {args.out} --stages {args.stages} "
                         f"--iterations {args.iterations} --episodes {args.episodes}",
              "stages": stages, "env_steps": sum(s["env_steps"] for s in stages),
              "seconds": sum(s["seconds"] for s in stages), "measured": measured}  # fmt: skip
    (args.out / "prior.json").write_text(json.dumps(result, indent=1))
    for s in stages:
        print(f"{s['stage']}: {s['env_steps']} env steps, {s['seconds']:.0f} s, final sigma {s['final_sigma']:.4f}")
    for name, m in measured.items():
        st, ah, env = m["straight"], m["ahead"], m["envelope"]
        print(f"{name}: straight {st['mean_speed_upright']:.2f} m/s upright, {st['mean_speed_all']:.2f} m/s all "
              f"(best 1 s {st['best_1s_speed_upright']:.2f}), falls {100 * st['fall_rate']:.0f} %; 5-8 m ahead "
              f"{ah['mean_speed_upright']:.2f} m/s upright, {ah['mean_speed_all']:.2f} m/s all (best 1 s "
              f"{ah['best_1s_speed_upright']:.2f}), falls {100 * ah['fall_rate']:.0f} %; chase scenarios "
              f"({env['episodes']} episodes): speed p50 / p95 {env['speed_p50']:.2f} / {env['speed_p95']:.2f} m/s, "
              f"turn rate p95 {env['turn_rate_p95']:.2f} rad/s, falls {env['falls']}")  # fmt: skip


if __name__ == "__main__":
    main()
