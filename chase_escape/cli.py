"""The ``chase-escape`` command line.

- ``chase-escape demo --chaser unicycle --scenario zigzag --out demo.gif``: record one episode of a
  scripted chaser (pursuit for the unicycle, standing for the Laikago) with both trails drawn.
- ``chase-escape eval --chaser unicycle --chaser-policy pursuit --escapee flee --escapee circle``:
  evaluate a chaser policy (``.npz`` path, ``pursuit`` or ``stand``) against escapees by name and
  print the Table II metrics; ``--import MODULE`` first imports a module that registers escapees.
- ``chase-escape escapees``: list every escapee name (built-ins, registered, entry points).
- ``chase-escape spaces``: print each agent's observation and action space.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from . import parallel_env, record_episode, scripted
from .escapees import list_escapees
from .robots import CHASERS
from .scenarios import SCENARIOS


def _env_args(cmd: argparse.ArgumentParser, scenario: str) -> None:
    cmd.add_argument("--chaser", choices=sorted(CHASERS), default="unicycle")
    cmd.add_argument("--scenario", choices=sorted(SCENARIOS), default=scenario)


def _demo(args: argparse.Namespace) -> int:
    env = parallel_env(chaser=args.chaser, scenario=args.scenario, render_mode="rgb_array")
    act = scripted.pursuit if args.chaser == "unicycle" else scripted.stand
    path = record_episode(env, act, args.out, seed=args.seed, frame_every=args.frame_every)
    print(f"{env._ended}; catches: {env.catches}; video: {path}")
    env.close()
    return 0


def _eval(args: argparse.Namespace) -> int:
    from .evaluation import evaluate
    from .executors import make_executor

    for module in args.imports:
        importlib.import_module(module)
    policy = args.chaser_policy
    if policy not in ("pursuit", "stand"):
        policy = f"mlp:{policy}"
    env_kwargs = {"chaser": args.chaser, "scenario": args.scenario, "mode": args.mode}
    executor = make_executor(args.executor, workers=args.workers)
    try:
        result = evaluate(env_kwargs, policy, args.escapee or ["static"], args.episodes, args.seed, executor)
    finally:
        executor.close()
    print(result)
    if args.json:
        report = {"summary": result.summary, "episodes": [e.to_dict() for e in result.episodes]}
        Path(args.json).write_text(json.dumps(report, indent=1))
    return 0


def _escapees(args: argparse.Namespace) -> int:
    for module in args.imports:
        importlib.import_module(module)
    print("\n".join(list_escapees() + ["mlp:<path>"]))
    return 0


def _spaces(args: argparse.Namespace) -> int:
    env = parallel_env(chaser=args.chaser, scenario=args.scenario)
    for agent in env.possible_agents:
        print(f"{agent}: observation {env.observation_space(agent)}, action {env.action_space(agent)}")
    print(f"state: {env.state_space}")
    env.close()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="chase-escape", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="record a scripted episode as a video")
    _env_args(demo, "zigzag")
    demo.add_argument("--out", default="demo.gif", help="video path (.gif or .mp4)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--frame-every", type=int, default=20, help="env steps per video frame")
    demo.set_defaults(func=_demo)

    ev = sub.add_parser("eval", help="evaluate a chaser policy against escapees")
    _env_args(ev, "learned")
    ev.add_argument("--chaser-policy", default="pursuit", help="a saved .npz policy, 'pursuit' or 'stand'")
    ev.add_argument(
        "--escapee", action="append", help="escapee name (repeat for an ensemble); default static"
    )
    ev.add_argument("--mode", choices=("chase", "escape"), default="chase")
    ev.add_argument("--episodes", type=int, default=20)
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--executor", choices=("serial", "pool", "ray"), default="pool")
    ev.add_argument("--workers", type=int, default=2)
    ev.add_argument("--json", help="write the summary and per-episode results here")
    ev.set_defaults(func=_eval)

    esc = sub.add_parser("escapees", help="list the escapee names")
    esc.set_defaults(func=_escapees)

    spaces = sub.add_parser("spaces", help="print the agents' spaces")
    _env_args(spaces, "cone")
    spaces.set_defaults(func=_spaces)

    for cmd in (ev, esc):
        cmd.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                         help="import MODULE first (it may register escapees)")  # fmt: skip
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
