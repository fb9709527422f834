"""The Laikago's top speed (issue 23, the Laikago's ceiling): how fast a chaser trained only to run
straight gets without falling, against the paper's chasers' 2.40-2.46 m/s (Table II, speed column).

A CMA-ES chaser is trained with the ``small`` preset's levers on the ``straight`` scenario (a still
target 50 m ahead, farther than any chaser runs in an episode, so Eq. 1's progress term is the
forward speed; ``cmaes-straight``), resumable; then its mean (the CMA mean's policy, as every
trainer saves) runs ``--episodes`` seeded episodes of ``straight`` with poses recorded. Printed per
episode and in total: forward speed over the episode (displacement along the start heading / time
to the episode's end or fall), the best 1-s window, the fall rate. Also printed: the Laikago model's
numbers that bound its speed, beside the paper's where the paper gives them.

    python benchmarks/laikago_ceiling.py --out runs/laikago_ceiling --iterations 150 \
        --json docs/experiments/laikago_ceiling/result.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.gaits import load_policy
from chase_escape.robots.laikago import LaikagoConfig
from chase_escape.runtime.rollouts import rollout
from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.checkpoint_format import has_checkpoint
from chase_escape_baselines.presets import PRESETS

PAPER_SPEEDS = {"pi_single": 2.45, "pi_adversary": 2.40, "pi_cone (unseen test)": 2.46}  # Table II, m/s


def train(out: Path, iterations: int, seed: int, workers: int) -> tuple[object, float]:
    """Train (or resume, or reuse) the straight-run chaser; its config and training seconds."""
    cfg = dataclasses.replace(PRESETS["small"], chaser="laikago", generations=1, chase_iterations=(iterations,),
                              seed=seed, workers=workers)  # fmt: skip
    if (out / "chaser.npz").exists() and not has_checkpoint(out):
        return cfg, json.loads((out / "run.json").read_text()).get("state", {}).get("seconds", math.nan)
    trainer = make_algorithm("cmaes-straight", cfg, out, resume=has_checkpoint(out))
    try:
        trainer.train()
        return cfg, float(trainer.state.seconds)
    finally:
        trainer.close()


def measure(cfg, policy_path: Path, episodes: int) -> dict:
    """Forward speed, best 1-s window and falls over ``episodes`` seeded ``straight`` episodes."""
    env = ChaseEscapeEnv(**cfg.env_kwargs("straight", "chase"))
    policy = load_policy(policy_path)
    window = max(1, round(1.0 / env.dt))
    rows = []
    try:
        for seed in range(10_000, 10_000 + episodes):
            ep = rollout(env, policy, seed=seed, record=True)
            poses = ep.trajectory["chaser_pose"]  # (steps, 3): x, y, yaw after each step
            heading = poses[0, 2]
            forward = (poses[:, 0] - poses[0, 0]) * math.cos(heading) + (poses[:, 1] - poses[0, 1]) * math.sin(heading)
            end = len(poses) - 1 if ep.fall_step is None else ep.fall_step - 1  # fall_step counts from 1
            seconds = max(end, 1) * env.dt
            best = max(((forward[i + window] - forward[i]) / (window * env.dt) for i in range(end - window + 1)),
                       default=math.nan)  # fmt: skip
            rows.append({"seed": seed, "fell": ep.fall_step is not None, "seconds": round(seconds, 3),
                         "forward_m": round(float(forward[end]), 3), "speed": round(float(forward[end]) / seconds, 3),
                         "best_1s_speed": round(float(best), 3)})  # fmt: skip
    finally:
        env.close()
    upright = [r for r in rows if not r["fell"]]
    return {
        "episodes": rows,
        "fall_rate": sum(r["fell"] for r in rows) / len(rows),
        "mean_speed_all": float(np.mean([r["speed"] for r in rows])),
        "mean_speed_upright": float(np.mean([r["speed"] for r in upright])) if upright else math.nan,
        "best_episode_speed_upright": max((r["speed"] for r in upright), default=math.nan),
        "best_1s_speed_upright": max((r["best_1s_speed"] for r in upright), default=math.nan),
    }


def model_numbers() -> dict:
    """What of the Laikago model bounds its speed (ours; the paper states Kp = 180, Kd = 8 only)."""
    c = LaikagoConfig()
    return {k: getattr(c, k) for k in ("kp", "kd", "max_torque", "action_scale")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/laikago_ceiling"))
    ap.add_argument("--iterations", type=int, default=150, help="CMA-ES iterations (small's generation 1: 150)")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, help="also write the result here")
    args = ap.parse_args()
    t0 = time.perf_counter()
    cfg, train_seconds = train(args.out, args.iterations, args.seed, args.workers)
    result = {"command": f"python benchmarks/laikago_ceiling.py --out {args.out} --iterations {args.iterations} "
                         f"--episodes {args.episodes} --seed {args.seed}",
              "train_seconds": train_seconds, "config": json.loads(cfg.to_json()),
              **measure(cfg, args.out / "chaser.npz", args.episodes),
              "model": model_numbers(), "paper_speeds": PAPER_SPEEDS}  # fmt: skip
    for r in result["episodes"]:
        print(
            f"seed {r['seed']}: {'FELL' if r['fell'] else 'upright'} after {r['seconds']:.2f} s, "
            f"{r['forward_m']:.2f} m forward, {r['speed']:.2f} m/s, best 1 s {r['best_1s_speed']:.2f} m/s"
        )
    print(f"falls {100 * result['fall_rate']:.0f} %; upright episodes: mean {result['mean_speed_upright']:.2f} m/s, "
          f"best {result['best_episode_speed_upright']:.2f} m/s, best 1-s window {result['best_1s_speed_upright']:.2f} "
          f"m/s; the paper's chasers 2.40-2.46 m/s; model {result['model']} "
          f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
