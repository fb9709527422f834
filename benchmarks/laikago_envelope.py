"""The Laikago's motion envelope, measured from rollouts of trained Laikago chasers: the numbers
the agile kinematic chaser (``chase_escape.robots.agile``) is calibrated from (docs/env.md).

Each chaser plays episodes in chase mode (a fall ends the episode) in several scenarios; from the
base's planar track, sampled every policy step and smoothed over ``--window`` seconds, it takes

- forward speed ``v`` (velocity along the heading) and its rate ``dv/dt``;
- yaw rate ``omega`` and its rate ``domega/dt``;
- lateral acceleration ``a_lat``: the planar acceleration's component normal to the velocity
  (``(v_x a_y - v_y a_x) / |v|``, the centripetal term ``v omega`` of a turn);

and reports their percentiles over steps (falls excluded) and, for every fall, the largest
``|a_lat|``, speed and ``|omega|`` in the ``--before`` seconds that preceded it; and how often the
policy's action sits at its bound (``|a| > 0.98``: the desired angle at ``q_ref +- action_scale``),
over all joints and for the joint most often there, which says whether ``action_scale`` limits it::

    python benchmarks/laikago_envelope.py --episodes 20 --out runs/envelope
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

CHASERS = (
    "docs/results/small_laikago_rest/chaser.npz",
    "docs/results/small_laikago_rest/chaser_gen1.npz",
    "docs/results/small_laikago_seed1/chaser_gen2.npz",
    "docs/results/small_laikago_gen1_600/chaser_gen1.npz",
)
SCENARIOS = ("sine", "static_zigzag", "circular", "learned")
SEED = 9_000_000
ACTION_BOUND = 0.98  # |a| above this: the desired angle at its bound q_ref +- action_scale


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or len(x) < n:
        return x
    return np.convolve(x, np.ones(n) / n, mode="same")


def track(chaser: str, scenario: str, seed: int, max_seconds: float) -> dict[str, Any]:
    """One episode's planar track of the base (x, y, yaw per policy step) and how it ended."""
    from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
    from chase_escape.policies.gaits import load_policy
    from chase_escape.robots import policy_chaser
    from chase_escape.runtime.rollouts import play

    policy = load_policy(chaser, role="chaser")
    repeat = int(policy.metadata.get("action_repeat", 1))
    escapee = "flee" if scenario == "learned" else None
    env = ChaseEscapeEnv(chaser=policy_chaser("laikago", policy.metadata), scenario=scenario, mode="chase",
                         action_repeat=repeat, max_steps=int(max_seconds / (0.002 * repeat)))  # fmt: skip
    poses, actions, fell = [], [], False
    try:
        for t in play(env, policy, escapee, seed=seed):
            info = t.infos["chaser_0"]
            poses.append(tuple(info["chaser_pose"]))
            actions.append(np.clip(t.actions["chaser_0"], -1.0, 1.0))
            fell = fell or bool(info["fell"])
    finally:
        env.close()
    return {"chaser": chaser, "scenario": scenario, "seed": seed, "dt": 0.002 * repeat,
            "poses": np.array(poses), "actions": np.array(actions), "fell": fell}  # fmt: skip


def kinematics(poses: np.ndarray, dt: float, window: float) -> dict[str, np.ndarray]:
    """Smoothed forward speed, yaw rate, their rates and the lateral acceleration along a track."""
    n = max(1, round(window / dt))
    x, y = _smooth(poses[:, 0], n), _smooth(poses[:, 1], n)
    yaw = _smooth(np.unwrap(poses[:, 2]), n)
    vx, vy = np.gradient(x, dt), np.gradient(y, dt)
    ax, ay = np.gradient(vx, dt), np.gradient(vy, dt)
    speed = np.hypot(vx, vy)
    v = vx * np.cos(yaw) + vy * np.sin(yaw)
    omega = np.gradient(yaw, dt)
    a_lat = (vx * ay - vy * ax) / np.maximum(speed, 0.05)
    keep = slice(n, len(poses) - n) if len(poses) > 3 * n else slice(None)  # drop the smoothing's edges
    return {"v": v[keep], "dv": np.gradient(v, dt)[keep], "omega": omega[keep],
            "domega": np.gradient(omega, dt)[keep], "a_lat": a_lat[keep]}  # fmt: skip


def envelope(tracks: list[dict[str, Any]], window: float, before: float) -> dict[str, Any]:
    steady = {k: [] for k in ("v", "dv", "omega", "domega", "a_lat")}
    falls = []
    for tr in tracks:
        k = kinematics(tr["poses"], tr["dt"], window)
        if tr["fell"]:
            m = max(1, round(before / tr["dt"]))
            falls.append({"a_lat": float(np.abs(k["a_lat"][-m:]).max()), "v": float(k["v"][-m:].max()),
                          "omega": float(np.abs(k["omega"][-m:]).max()), "scenario": tr["scenario"]})  # fmt: skip
            k = {name: series[:-m] for name, series in k.items()}  # the steady part before the fall
        for name in steady:
            steady[name].append(k[name])
    s = {name: np.concatenate(v) if v else np.zeros(0) for name, v in steady.items()}
    at_bound = np.abs(np.concatenate([tr["actions"] for tr in tracks])) > ACTION_BOUND
    pct = lambda a, q: float(np.percentile(a, q)) if len(a) else float("nan")  # noqa: E731
    return {
        "episodes": len(tracks),
        "falls": len(falls),
        "speed_p50": pct(s["v"], 50), "speed_p95": pct(s["v"], 95), "speed_max": pct(s["v"], 100),
        "accel_p95": pct(np.abs(s["dv"]), 95),
        "turn_rate_p95": pct(np.abs(s["omega"]), 95), "turn_rate_max": pct(np.abs(s["omega"]), 100),
        "turn_accel_p95": pct(np.abs(s["domega"]), 95),
        "lateral_accel_p95": pct(np.abs(s["a_lat"]), 95), "lateral_accel_p99": pct(np.abs(s["a_lat"]), 99),
        "fall_lateral_accel": sorted(f["a_lat"] for f in falls),
        "fall_lateral_accel_median": float(np.median([f["a_lat"] for f in falls])) if falls else float("nan"),
        "fall_speed_median": float(np.median([f["v"] for f in falls])) if falls else float("nan"),
        "fall_turn_rate_median": float(np.median([f["omega"] for f in falls])) if falls else float("nan"),
        "action_at_bound": float(at_bound.mean()), "action_at_bound_top_joint": float(at_bound.mean(axis=0).max()),
    }  # fmt: skip


ROWS = (("speed_p50", "m/s"), ("speed_p95", "m/s"), ("speed_max", "m/s"), ("accel_p95", "m/s^2"),
        ("turn_rate_p95", "rad/s"), ("turn_rate_max", "rad/s"), ("turn_accel_p95", "rad/s^2"),
        ("lateral_accel_p95", "m/s^2"), ("lateral_accel_p99", "m/s^2"), ("fall_lateral_accel_median", "m/s^2"),
        ("fall_speed_median", "m/s"), ("fall_turn_rate_median", "rad/s"), ("action_at_bound", "share"),
        ("action_at_bound_top_joint", "share"))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chaser", action="append", help="a trained Laikago chaser .npz (repeat); default: committed ones")
    ap.add_argument("--scenario", action="append", help=f"scenarios (repeat); default {SCENARIOS}")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per chaser and scenario")
    ap.add_argument("--seconds", type=float, default=8.0, help="episode length (s)")
    ap.add_argument("--window", type=float, default=0.1, help="smoothing window (s)")
    ap.add_argument("--before", type=float, default=0.5, help="seconds before a fall searched for its peak")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="runs/envelope")
    args = ap.parse_args()
    chasers, scenarios = args.chaser or list(CHASERS), args.scenario or list(SCENARIOS)
    jobs = [(c, s, SEED + i, args.seconds) for c in chasers for s in scenarios for i in range(args.episodes)]
    from tqdm import tqdm

    with ProcessPoolExecutor(args.workers) as pool:
        tracks = list(tqdm(pool.map(track, *zip(*jobs)), total=len(jobs), desc="Laikago episodes"))
    result = {"all": envelope(tracks, args.window, args.before)}
    for c in chasers:
        result[c] = envelope([t for t in tracks if t["chaser"] == c], args.window, args.before)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "envelope.json").write_text(json.dumps({"args": vars(args), "envelope": result}, indent=1))
    names = ["all", *(Path(c).parent.name + "/" + Path(c).stem for c in chasers)]
    lines = ["| quantity | unit | " + " | ".join(names) + " |", "|---" * (len(names) + 2) + "|"]
    lines.append(
        "| episodes (falls) | | " + " | ".join(f"{r['episodes']} ({r['falls']})" for r in result.values()) + " |"
    )
    for key, unit in ROWS:
        lines.append(f"| {key} | {unit} | " + " | ".join(f"{r[key]:.2f}" for r in result.values()) + " |")
    table = "\n".join(lines)
    (out / "envelope.md").write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
