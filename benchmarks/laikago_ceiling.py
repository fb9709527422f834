"""The Laikago's top speed (its ceiling): how fast a chaser trained only to run
straight gets without falling, against the paper's chasers' 2.40-2.46 m/s (Table II, speed column).

A CMA-ES chaser is trained with the ``small`` preset's levers on the ``straight`` scenario (a still
target 50 m ahead, farther than any chaser runs in an episode, so Eq. 1's progress term is the
forward speed; ``cmaes-straight``), resumable; then its mean (the CMA mean's policy, as every
trainer saves) runs ``--episodes`` seeded episodes of ``straight`` with poses recorded. Printed per
episode and in total: forward speed over the episode (displacement along the start heading / time
to the episode's end or fall), the best 1-s window, the fall rate and how often the PD torque sits
at the model's clip (``LaikagoConfig.max_torque``); ``--probe-max-torque`` reruns the trained
policy with another clip, which says whether the clip binds. Also printed: the Laikago model's
numbers that bound its speed (the paper states Kp = 180 and Kd = 8 only).

    python benchmarks/laikago_ceiling.py --out runs/laikago_ceiling --iterations 150 --probe-max-torque 1e6 \
        --json docs/experiments/laikago_ceiling/result.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.gaits import load_policy
from chase_escape.robots.laikago import LaikagoConfig
from chase_escape.runtime.rollouts import rollout
from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.cmaes.presets import PRESETS
from chase_escape_baselines.common.checkpoint_format import has_checkpoint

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


def measure(cfg, policy_path: Path, episodes: int, max_torque: float | None = None, scenario: Any = "straight") -> dict:
    """Forward speed, best 1-s window, falls and torque saturation over ``episodes`` seeded
    ``straight`` episodes (or ``scenario``'s: a name or a scenario config whose targets lie dead
    ahead); ``max_torque``: the same policy with another torque clip (a probe of whether the clip
    binds; the policy was trained with the default)."""
    kw = cfg.env_kwargs("straight", "chase") | {"scenario": scenario}
    if max_torque is not None:
        kw["chaser"] = LaikagoConfig(max_torque=max_torque)
    env = ChaseEscapeEnv(**kw)
    policy = load_policy(policy_path)
    window = max(1, round(1.0 / env.dt))
    clip = LaikagoConfig.max_torque
    rows = []
    try:
        for seed in range(10_000, 10_000 + episodes):
            at_clip = []

            def count(tr, env=env, at_clip=at_clip):  # the PD torques the next step starts from
                tau = env.chaser.pd_torques(env.chaser.desired_angles(np.asarray(tr.actions["chaser_0"])))
                at_clip.append(float(np.mean(np.abs(tau) >= clip - 1e-9)))

            ep = rollout(env, policy, seed=seed, record=True, on_step=count)
            poses = ep.trajectory["chaser_pose"]  # (steps, 3): x, y, yaw after each step
            heading = poses[0, 2]
            forward = (poses[:, 0] - poses[0, 0]) * math.cos(heading) + (poses[:, 1] - poses[0, 1]) * math.sin(heading)
            end = len(poses) - 1 if ep.fall_step is None else ep.fall_step - 1  # fall_step counts from 1
            seconds = max(end, 1) * env.dt
            best = max(((forward[i + window] - forward[i]) / (window * env.dt) for i in range(end - window + 1)),
                       default=math.nan)  # fmt: skip
            rows.append({"seed": seed, "fell": ep.fall_step is not None, "seconds": round(seconds, 3),
                         "forward_m": round(float(forward[end]), 3), "speed": round(float(forward[end]) / seconds, 3),
                         "best_1s_speed": round(float(best), 3),
                         "torque_at_clip": round(float(np.mean(at_clip[: end + 1])), 4)})  # fmt: skip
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
        "torque_at_clip": float(np.mean([r["torque_at_clip"] for r in rows])),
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
    ap.add_argument("--probe-max-torque", type=float, help="also run the trained policy with this torque clip")
    args = ap.parse_args()
    t0 = time.perf_counter()
    cfg, train_seconds = train(args.out, args.iterations, args.seed, args.workers)
    result = {"command": f"python benchmarks/laikago_ceiling.py --out {args.out} --iterations {args.iterations} "
                         f"--episodes {args.episodes} --seed {args.seed}",
              "train_seconds": train_seconds, "config": json.loads(cfg.to_json()),
              **measure(cfg, args.out / "chaser.npz", args.episodes),
              "model": model_numbers(), "paper_speeds": PAPER_SPEEDS}  # fmt: skip
    if args.probe_max_torque:
        result["probe"] = {"max_torque": args.probe_max_torque,
                           **measure(cfg, args.out / "chaser.npz", args.episodes, args.probe_max_torque)}  # fmt: skip
    for r in result["episodes"]:
        print(
            f"seed {r['seed']}: {'FELL' if r['fell'] else 'upright'} after {r['seconds']:.2f} s, "
            f"{r['forward_m']:.2f} m forward, {r['speed']:.2f} m/s, best 1 s {r['best_1s_speed']:.2f} m/s"
        )
    for name, r in (("trained", result), ("probe", result.get("probe"))):
        if r is None:
            continue
        print(f"{name}: falls {100 * r['fall_rate']:.0f} %; upright episodes: mean {r['mean_speed_upright']:.2f} m/s, "
              f"best {r['best_episode_speed_upright']:.2f} m/s, best 1-s window {r['best_1s_speed_upright']:.2f} m/s; "
              f"PD torque at the clip {100 * r['torque_at_clip']:.1f} % of joint-steps")  # fmt: skip
    print(f"the paper's chasers 2.40-2.46 m/s; model {result['model']} ({time.perf_counter() - t0:.0f} s)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
