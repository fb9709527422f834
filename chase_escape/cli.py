"""The ``chase-escape`` command line.

``chase-escape demo --chaser unicycle --scenario zigzag --out demo.gif`` records one episode of a
scripted chaser (pursuit for the unicycle, standing for the Laikago) with both trails drawn.
``chase-escape spaces`` prints each agent's observation and action space.
"""

from __future__ import annotations

import argparse
import sys

from . import parallel_env, record_episode, scripted
from .robots import CHASERS
from .scenarios import SCENARIOS


def _demo(args: argparse.Namespace) -> int:
    env = parallel_env(chaser=args.chaser, scenario=args.scenario, render_mode="rgb_array")
    act = scripted.pursuit if args.chaser == "unicycle" else scripted.stand
    path = record_episode(env, act, args.out, seed=args.seed, frame_every=args.frame_every)
    print(f"{env._ended}; catches: {env.catches}; video: {path}")
    env.close()
    return 0


def _spaces(args: argparse.Namespace) -> int:
    env = parallel_env(chaser=args.chaser, scenario=args.scenario)
    for agent in env.possible_agents:
        print(f"{agent}: observation {env.observation_space(agent)}, action {env.action_space(agent)}")
    print(f"state: {env.state_space}")
    env.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="chase-escape", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, func, help_ in (
        ("demo", _demo, "record a scripted episode"),
        ("spaces", _spaces, "print spaces"),
    ):
        cmd = sub.add_parser(name, help=help_)
        cmd.add_argument("--chaser", choices=sorted(CHASERS), default="unicycle")
        cmd.add_argument("--scenario", choices=sorted(SCENARIOS), default="zigzag")
        cmd.set_defaults(func=func)
        if name == "demo":
            cmd.add_argument("--out", default="demo.gif", help="video path (.gif or .mp4)")
            cmd.add_argument("--seed", type=int, default=0)
            cmd.add_argument("--frame-every", type=int, default=20, help="env steps per video frame")
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
