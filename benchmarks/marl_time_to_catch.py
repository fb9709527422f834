"""Wall-clock and env steps until MADDPG / MATD3 first catch a fleeing target at a fixed rate, with
learning on: one episode at a time in the single env (``num_envs=0``) against N episodes side by
side in the batched game (``num_envs=N``), every other setting the same.

The chaser alone learns against the registered ``flee`` escapee (2 m/s, turning away); on the
unicycle chaser (3 m/s) by default, which cannot fall, so that the time measured is the time to
learn to chase. Both paths evaluate their deterministic actor every ``--eval-every`` episodes
(the same env steps on both: the unicycle's episodes always run to the time limit), over
``--eval-episodes`` episodes of the training scenario; a run stops at the first evaluation whose
catch rate reaches ``--target`` (%), or at ``--max-env-steps``. Seconds are training seconds,
evaluations included on both paths.

    python benchmarks/marl_time_to_catch.py --out runs/marl_time_to_catch [--algo maddpg] \\
        [--chaser unicycle] [--seeds 0,1,2] [--num-envs 16] [--target 80] [--max-env-steps 60000]

It writes ``results.json`` and ``results.md`` in ``--out``: per path and seed, the env steps,
updates and seconds at the first evaluation that reached the target (or ``-`` where none did).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from chase_escape_baselines.actor_critic.trainer import MATD3Trainer, config_for


def time_to_catch(algo: str, chaser: str, seed: int, num_envs: int, target: float, max_env_steps: int,
                  eval_every: int, eval_episodes: int, folder: Path) -> dict[str, Any]:  # fmt: skip
    """Train one run until an evaluation's catch rate reaches ``target``: where it got there."""
    cfg = config_for(algo, chaser=chaser, escapee_learns=False, escapee="flee", total_steps=max_env_steps,
                     num_envs=num_envs, eval_every=eval_every, eval_episodes=eval_episodes, seed=seed)  # fmt: skip
    trainer = MATD3Trainer(algo, cfg, folder)
    reached: dict[str, Any] = {}

    def stop_at_target(row: dict[str, Any]) -> bool:
        rate = row.get("eval/catch_rate")
        if rate is None or rate < target:
            return True
        reached.update(env_steps=row["total_steps"], updates=row["updates"], seconds=round(row["total_seconds"], 1),
                       catch_rate=rate)  # fmt: skip
        return False

    try:
        trainer.train(callback=stop_at_target)
        state = trainer.state
        return {"algo": algo, "chaser": chaser, "seed": seed, "num_envs": num_envs, "reached": bool(reached),
                **reached, "trained_env_steps": state.steps, "trained_seconds": round(state.seconds, 1)}  # fmt: skip
    finally:
        trainer.close()


def table(results: list[dict[str, Any]], target: float) -> str:
    lines = [f"Time to a {target:g} % catch rate against `flee` (the chaser alone learns), per seed:", "",
             "| path | seed | reached | env steps | updates | seconds |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in results:
        path = "single env" if r["num_envs"] == 0 else f"batched, N = {r['num_envs']}"
        if r["reached"]:
            lines.append(f"| {path} | {r['seed']} | yes | {r['env_steps']} | {r['updates']} | {r['seconds']} |")
        else:
            lines.append(f"| {path} | {r['seed']} | no (by {r['trained_env_steps']}) | - | - | - |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--algo", default="maddpg", choices=("maddpg", "matd3"))
    parser.add_argument("--chaser", default="unicycle", choices=("unicycle", "agile"))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--num-envs", type=int, default=16, help="the batched path's N")
    parser.add_argument("--target", type=float, default=80.0, help="catch rate (%%) to reach")
    parser.add_argument("--max-env-steps", type=int, default=60_000)
    parser.add_argument("--eval-every", type=int, default=16, help="episodes between evaluations (both paths)")
    parser.add_argument("--eval-episodes", type=int, default=20)
    args = parser.parse_args(argv)
    if args.num_envs < 1:
        parser.error(f"--num-envs: expected the batched path's N >= 1, got {args.num_envs}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for seed in (int(s) for s in args.seeds.split(",")):
        for n in (0, args.num_envs):
            folder = out / f"{args.algo}_{args.chaser}_n{n}_seed{seed}"
            result = time_to_catch(args.algo, args.chaser, seed, n, args.target, args.max_env_steps,
                                   args.eval_every, args.eval_episodes, folder)  # fmt: skip
            print(json.dumps(result), flush=True)
            results.append(result)
    (out / "results.json").write_text(json.dumps({"args": vars(args), "results": results}, indent=1))
    text = table(results, args.target)
    (out / "results.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
