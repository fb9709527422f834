"""The ``chase-escape`` command line.

- ``chase-escape demo --chaser unicycle --scenario zigzag --out demo.gif``: record one episode of a
  scripted chaser (pursuit for the unicycle, standing for the Laikago) with both trails drawn.
- ``chase-escape eval --chaser unicycle --chaser-policy pursuit --escapee flee --escapee circle``:
  evaluate a chaser policy (``.npz`` path, ``pursuit`` or ``stand``) against escapees by name and
  print the Table II metrics; ``--import MODULE`` first imports a module that registers escapees
  or chasers.
- ``chase-escape train --algo cmaes-adversarial --preset demo --out runs/demo``: train (extra
  ``baselines``); ``--resume`` continues a stopped run, ``--set FIELD=VALUE`` overrides the preset;
  a finished run ends with an evaluation summary, ``learning_curve.png`` and ``chaser.gif``.
- ``chase-escape eval --run runs/demo``: evaluate a run's chaser against its ensemble and its
  held-out adversaries.
- ``chase-escape grid --algo matd3 --grid actor_lr=1e-3,3e-4 --grid tau=0.005,0.01``: one training
  run per grid point, through the executors, and a table of the results.
- ``chase-escape cross-eval --policy cone=runs/cone --policy adversary=runs/adv --adversaries
  runs/adv/ensemble``: the paper's Table I; ``chase-escape sine --policy ...``: Table II (top) and
  Fig. 6; ``chase-escape unseen --policy ... --escapees runs/adv/heldout``: Table II (bottom).
- ``chase-escape best-response --policy adv=runs/adv --policy cone=runs/cone``: train fresh escapees
  against each chaser alone and report how often they escape it (``--budget laikago`` for the
  Laikago; resumable, row by row).
- ``chase-escape reproduce --robot agile --out runs/repro``: train the paper's five chasers with
  equal budgets plus MADDPG and MATD3, then run the three tables (resumable).
- ``chase-escape escapees``: list every escapee name (built-ins, registered, entry points).
- ``chase-escape spaces``: print each agent's observation and action space.

A mistake (a bad value, a run folder that is not this run's, a missing file) is reported as one
line, ``chase-escape: error: ...``, with exit status 2; ``--debug`` shows the traceback instead.
Ctrl-C or SIGTERM stops a training run at once, its workers with it, and says how to resume.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import signal
import sys
from pathlib import Path
from typing import NoReturn

from chase_escape import parallel_env, record_episode
from chase_escape.core.keywords import EXECUTORS
from chase_escape.core.scenarios import SCENARIOS
from chase_escape.policies.actors import list_chasers
from chase_escape.policies.escapees import list_escapees
from chase_escape.robots import CHASERS

from .algorithms import ALGORITHMS
from .cmaes.presets import PRESETS
from .common.base import RunError

# The registry imports no trainer (no torch, no cma), so `--help` lists the algorithms without them.
ALGOS = tuple(ALGORITHMS)
PRESET_HELP = (
    f"a named config of the algorithm: CMA-ES {', '.join(PRESETS)} (default demo); MADDPG / MATD3 / SB3: default"
)


#: ``experiments.best_response.PRESETS``' names, spelled out so that ``--help`` imports no trainer
BEST_RESPONSE_BUDGETS = ("study", "laikago", "smoke")


def _chaser_row_args(cmd: argparse.ArgumentParser) -> None:
    """The options of a command that tests saved chasers: its rows, their robot, the executor."""
    cmd.add_argument("--policy", action="append", default=[], metavar="LABEL=SPEC",
                     help="a chaser row: LABEL=PATH (a policy .npz or a run folder) or 'pursuit' (repeat)")  # fmt: skip
    cmd.add_argument("--robot", choices=sorted(CHASERS), help="chaser robot (default: the one the policies name)")
    cmd.add_argument("--executor", choices=EXECUTORS, default="pool")
    cmd.add_argument("--workers", type=int, default=2)


def _env_args(cmd: argparse.ArgumentParser, scenario: str) -> None:
    cmd.add_argument("--chaser", choices=sorted(CHASERS), default="unicycle")
    cmd.add_argument("--scenario", choices=sorted(SCENARIOS), default=scenario)


def _demo(args: argparse.Namespace) -> int:
    env = parallel_env(chaser=args.chaser, scenario=args.scenario, render_mode="rgb_array")
    chaser = "pursuit" if args.chaser == "unicycle" else "stand"
    path = record_episode(env, chaser, args.out, seed=args.seed, frame_every=args.frame_every)
    print(f"{env.end_reason}; catches: {env.catches}; video: {path}")
    env.close()
    return 0


def _baselines():
    try:
        import chase_escape_baselines.algorithms
        import chase_escape_baselines.experiments.grid
        import chase_escape_baselines.report
    except ImportError as exc:
        raise SystemExit(f"chase-escape: training needs: pip install 'chase_escape[baselines]' ({exc})") from exc
    return chase_escape_baselines


def _train(args: argparse.Namespace) -> int:
    bl = _baselines()
    cfg = bl.algorithms.default_config(args.algo, args.preset)
    if args.list_fields:
        print(cfg.help_text())
        return 0
    shortcuts = {"chaser": args.chaser, "executor": args.executor, "workers": args.workers}
    cfg = cfg.override([f"{k}={v}" for k, v in shortcuts.items() if v is not None] + args.set)
    if args.max_iterations is not None and args.max_iterations < 1:
        raise ValueError(f"--max-iterations: expected an integer >= 1, got {args.max_iterations}")
    trainer = bl.algorithms.make_algorithm(args.algo, cfg, args.out, resume=args.resume)
    try:
        finished = trainer.train(max_iterations=args.max_iterations)
        if not finished:
            print(f"stopped after {trainer.state.steps:,} env steps; continue with: {_resume_command()}")
            return 0
        if not args.no_report:
            print(bl.report.final_report(trainer, episodes=args.eval_episodes))
    finally:
        trainer.close()
    return 0


def _grid(args: argparse.Namespace) -> int:
    bl = _baselines()
    from chase_escape.runtime.executors import make_executor

    grid = {}
    for item in args.grid:
        key, sep, values = item.partition("=")
        if not sep or not values:
            raise SystemExit(f"--grid: expected FIELD=V1,V2,..., got {item!r}")
        grid[key] = values.split(",")
    executor = make_executor(args.executor, workers=args.workers)
    try:
        rows = bl.experiments.grid.grid_search(args.algo, grid, args.out, executor, base=args.set, preset=args.preset)
    finally:
        executor.close()
    print((Path(args.out) / "results.md").read_text())
    print(f"{len(rows)} trials; table: {Path(args.out) / 'results.csv'}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from chase_escape.core.metrics import format_summary
    from chase_escape.runtime.evaluation import evaluate
    from chase_escape.runtime.executors import make_executor

    if args.run:
        report = _baselines().report
        results = report.evaluate_run(args.run, args.episodes, seed=args.seed)
        for name, summary in results.items():
            print(f"-- {name}\n{format_summary(summary)}")
        print(f"(chaser: {report.run_chaser(args.run)})")
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=1))
        return 0
    policy = args.chaser_policy if args.chaser_policy in list_chasers() else f"mlp:{args.chaser_policy}"
    # a saved policy's robot and action_repeat fill what is not given here: evaluate() reads them
    env_kwargs = {"chaser": args.chaser, "scenario": args.scenario, "mode": args.mode, "max_steps": args.max_steps}
    if args.action_repeat:
        env_kwargs["action_repeat"] = args.action_repeat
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


def _chaser_entries(tables, items: list[str]) -> list:
    """The ``--policy`` rows of a table or best-response command, at least one."""
    chasers = [tables.chaser_entry(item) for item in items]
    if not chasers:
        raise ValueError("--policy: expected at least one chaser (LABEL=PATH, a run folder or 'pursuit')")
    return chasers


def _paper_table(args: argparse.Namespace) -> int:
    tables = _baselines_module("paper_tables")
    from chase_escape.runtime.executors import make_executor

    chasers = _chaser_entries(tables, args.policy)
    executor = make_executor(args.executor, workers=args.workers)
    note = ""
    try:
        if args.command == "cross-eval":
            result = tables.cross_eval(chasers, tables.escapee_set(args.adversaries), args.episodes, executor,
                                       args.robot, _diagonal(args.diagonal))  # fmt: skip
        elif args.command == "sine":
            result = tables.sine_test(chasers, args.episodes, executor, args.robot, target_speed=args.target_speed)
            if args.plot_seeds:
                png = tables.plot_sine_trajectories(chasers, args.plot_seeds, Path(args.out) / "sine_trajectories.png",
                                                    args.robot, executor, args.target_speed)  # fmt: skip
                note = f"\n\nTrajectories (Fig. 6): {png}"
        else:
            result = tables.unseen_test(chasers, tables.escapee_set(args.escapees), args.episodes, executor, args.robot)
    finally:
        executor.close()
    markdown, js = tables.save_table(args.command.replace("-", "_"), result, args.out, note)
    print(markdown)
    print(f"results: {js}")
    return 0


def _best_response(args: argparse.Namespace) -> int:
    tables, best = _baselines_module("paper_tables"), _baselines_module("best_response")
    from chase_escape.runtime.executors import make_executor

    chasers = _chaser_entries(tables, args.policy)
    robot = tables.table_robot(chasers, args.robot)
    cfg = best.PRESETS[args.budget].override(args.set)
    executor = make_executor(args.executor, workers=args.workers)
    try:
        result = best.best_response_table(chasers, robot, cfg, args.out, executor)
    finally:
        executor.close()
    print(best.best_response_markdown(result))
    print(f"results: {Path(args.out) / 'best_response.json'}")
    return 0


def _diagonal(items: list[str]) -> dict[str, str] | None:
    if not items:
        return None
    out = {}
    for item in items:
        col, sep, row = item.partition("=")
        if not sep:
            raise ValueError(f"--diagonal: expected COLUMN=LABEL (e.g. Adversary=pi_adversary), got {item!r}")
        out[col] = row
    return out


def _reproduce(args: argparse.Namespace) -> int:
    reproduce = _baselines_module("reproduce")
    rows = None if args.rows is None else comma_names(args.rows)
    print(reproduce.reproduce(args.out, args.robot, args.episodes, args.budget_scale, args.set, args.seed, rows,
                              args.actor_critic_steps))  # fmt: skip
    return 0


def _study(args: argparse.Namespace) -> int:
    study = _baselines_module("study")
    seeds = study.parse_seeds(args.seeds)
    variants = comma_names(args.variants)
    variant_seeds = None if args.variant_seeds is None else study.parse_seeds(args.variant_seeds)
    print(study.run_study(args.out, args.robot, seeds, args.budget_scale, args.set, args.episodes,
                          args.best_response, args.workers, variants, variant_seeds))  # fmt: skip
    return 0


def _budget_curve(args: argparse.Namespace) -> int:
    study, curve = _baselines_module("study"), _baselines_module("budget_curve")
    seeds = study.parse_seeds(args.seeds)
    rows = comma_names(args.rows)
    try:
        scales = [float(x) for x in args.scales.split(",")]
    except ValueError:
        raise ValueError(f"--scales: expected numbers such as 0.5,2, got {args.scales!r}") from None
    if not scales or not all(x > 0 for x in scales):
        raise ValueError(f"--scales: expected positive numbers such as 0.5,2, got {args.scales!r}")
    print(curve.run_budget_curve(args.out, args.study, rows, scales, seeds, args.episodes, args.best_response,
                                 args.workers, args.train_only))  # fmt: skip
    return 0


def _baselines_module(name: str):
    _baselines()
    return importlib.import_module(f"chase_escape_baselines.experiments.{name}")


def _escapees(args: argparse.Namespace) -> int:
    print("\n".join(list_escapees() + ["mlp:<path>"]))
    return 0


def _chasers(args: argparse.Namespace) -> int:
    print("\n".join(list_chasers() + ["mlp:<path>"]))
    return 0


def _spaces(args: argparse.Namespace) -> int:
    env = parallel_env(chaser=args.chaser, scenario=args.scenario)
    for agent in env.possible_agents:
        print(f"{agent}: observation {env.observation_space(agent)}, action {env.action_space(agent)}")
    print(f"state: {env.state_space}")
    env.close()
    return 0


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (episode counts), refused before any work starts."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def comma_names(text: str) -> list[str]:
    """``"a, b,,c"`` -> ``["a", "b", "c"]``: a comma-separated option's names, blanks dropped."""
    return [name.strip() for name in text.split(",") if name.strip()]


def row_steps(text: str) -> dict[str, int]:
    """An argparse type: ``"maddpg=715000,matd3=671000"`` -> ``{"maddpg": 715000, "matd3": 671000}``,
    each budget an integer >= 1, refused before any work starts."""
    budgets = {}
    for item in comma_names(text):
        row, _, steps = item.partition("=")
        try:
            budgets[row.strip()] = positive_int(steps)
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(f"expected ROW=STEPS with STEPS >= 1, got {item!r}") from None
    if not budgets:
        raise argparse.ArgumentTypeError(f"expected ROW=STEPS,..., got {text!r}")
    return budgets


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0 (speeds), refused before any work starts."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """Usage mistakes as the CLI's other errors: one line, exit status 2, before any work."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"chase-escape: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="chase-escape", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="record a scripted episode as a video")
    _env_args(demo, "zigzag")
    demo.add_argument("--out", default="demo.gif", help="video path (.gif or .mp4)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--frame-every", type=int, default=20, help="env steps per video frame")
    demo.set_defaults(func=_demo)

    ev = sub.add_parser("eval", help="evaluate a chaser policy against escapees")
    _env_args(ev, "learned")
    ev.add_argument("--chaser-policy", default="pursuit",
                    help="a saved .npz policy or a chaser name ('pursuit', 'stand', registered ones)")  # fmt: skip
    ev.add_argument("--escapee", action="append", help="escapee name (repeat for an ensemble); default static")
    ev.add_argument("--mode", choices=("chase", "escape"), default="chase")
    ev.add_argument("--episodes", type=positive_int, default=20)
    ev.add_argument("--max-steps", type=int, help="episode length (default: the scenario's)")
    ev.add_argument("--action-repeat", type=int,
                    help="simulation steps per env step (default: the policy's own; else 1)")  # fmt: skip
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--executor", choices=EXECUTORS, default="pool")
    ev.add_argument("--workers", type=int, default=2)
    ev.add_argument("--json", help="write the summary and per-episode results here (with --run: each set's summary)")
    ev.add_argument("--run", help="evaluate this training run's chaser against its ensemble and held-out set")
    ev.set_defaults(func=_eval)

    tr = sub.add_parser("train", help="train a chaser (and escapees): extra 'baselines'")
    tr.add_argument("--algo", default="cmaes-adversarial", choices=ALGOS)
    tr.add_argument("--preset", help=PRESET_HELP)
    tr.add_argument("--out", default="runs/demo", help="run folder")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out")
    tr.add_argument("--chaser", choices=sorted(CHASERS), help="override the preset's chaser")
    tr.add_argument("--executor", choices=EXECUTORS, help="override the preset's executor")
    tr.add_argument("--workers", type=int, help="override the preset's worker count")
    tr.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="override a config field")
    tr.add_argument("--list-fields", action="store_true", help="print the config fields and exit")
    tr.add_argument("--max-iterations", type=int, help="stop after this many iterations (resume later)")
    tr.add_argument("--eval-episodes", type=positive_int, default=20, help="episodes per final evaluation")
    tr.add_argument("--no-report", action="store_true", help="skip the final evaluation, plot and video")
    tr.set_defaults(func=_train)

    gr = sub.add_parser("grid", help="hyper-parameter grid search, one training run per point")
    gr.add_argument("--algo", default="matd3", choices=ALGOS)
    gr.add_argument("--preset", help=PRESET_HELP)
    gr.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2", help="a field and its values")
    gr.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="fixed for every trial")
    gr.add_argument("--out", default="runs/grid")
    gr.add_argument("--executor", choices=EXECUTORS, default="pool")
    gr.add_argument("--workers", type=int, default=2)
    gr.set_defaults(func=_grid)

    tables = {"cross-eval": "Table I: every chaser in every training environment, normalised rewards",
              "sine": "Table II (top) and Fig. 6: chasing targets along 100 sine curves",
              "unseen": "Table II (bottom): chasing held-out adversaries"}  # fmt: skip
    table_cmds = []
    for name, help_text in tables.items():
        cmd = sub.add_parser(name, help=help_text, description=help_text)
        _chaser_row_args(cmd)
        cmd.add_argument("--episodes", type=positive_int, default=100, help="episodes per table entry (paper: 100)")
        cmd.add_argument("--out", default=f"runs/{name}", help="folder for the JSON and markdown (and PNG)")
        cmd.set_defaults(func=_paper_table)
        table_cmds.append(cmd)
    table_cmds[0].add_argument("--adversaries", action="append", required=True, metavar="ESCAPEES",
                               help="the Adversary column's escapees: a folder of .npz (a run's ensemble/), "
                                    "an .npz or a name (repeat)")  # fmt: skip
    table_cmds[0].add_argument("--diagonal", action="append", default=[], metavar="COLUMN=LABEL",
                               help="the row that is a column's own (default: the row labelled as the "
                                    "column)")  # fmt: skip
    table_cmds[1].add_argument("--plot-seeds", type=int, nargs="*", default=[0, 1, 2, 3],
                               help="sine curves (seeds) to draw as Fig. 6 (none: no plot)")  # fmt: skip
    table_cmds[1].add_argument("--target-speed", type=positive_float, default=None, metavar="M_PER_S",
                               help="the targets' speed (default: the paper's 2 m/s; the study's fast sine "
                                    "test: 2.3)")  # fmt: skip
    table_cmds[2].add_argument("--escapees", action="append", required=True, metavar="ESCAPEES",
                               help="held-out adversaries: a folder of .npz (a run's heldout/), an .npz or "
                                    "a name")  # fmt: skip

    br_cmd = sub.add_parser("best-response", help="fresh escapees trained against each chaser alone: how often they "
                            "escape it")  # fmt: skip
    _chaser_row_args(br_cmd)
    br_cmd.add_argument("--budget", choices=BEST_RESPONSE_BUDGETS, default="study",
                        help="LearnToEscape budget per chaser (study: 8 escapees, pop. 16, 100 iterations; "
                             "laikago: 4 escapees, 25 iterations)")  # fmt: skip
    br_cmd.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a field of the budget (escapees, popsize, iterations, test_episodes, "
                             "seed, ...)")  # fmt: skip
    br_cmd.add_argument("--out", default="runs/best_response", help="folder for best_response.json and .md")
    br_cmd.set_defaults(func=_best_response)

    rep_cmd = sub.add_parser("reproduce", help="train the paper's chasers with equal budgets, then its tables")
    rep_cmd.add_argument("--robot", choices=("agile", "laikago"), default="agile")
    rep_cmd.add_argument("--out", default="runs/reproduce")
    rep_cmd.add_argument("--episodes", type=positive_int, default=100, help="episodes per table entry")
    rep_cmd.add_argument("--budget-scale", type=float, default=1.0,
                         help="multiply the CMA-ES iterations by this (e.g. 0.1 to try it; the actor-critic "
                              "runs follow pi_adversary's wall-clock)")  # fmt: skip
    rep_cmd.add_argument("--seed", type=int, default=0)
    rep_cmd.add_argument("--rows", default=None, metavar="ROWS",
                         help="train only these rows, comma-separated (cone, circular, zigzag, single, adversary, "
                              "maddpg, matd3; default: all); the tables cover every row trained in --out")  # fmt: skip
    rep_cmd.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                         help="override a field of every CMA-ES run's config")  # fmt: skip
    rep_cmd.add_argument("--actor-critic-steps", type=row_steps, default=None, metavar="ROW=STEPS,...",
                         help="give maddpg / matd3 a budget in env steps instead of pi_adversary's wall-clock "
                              "(e.g. maddpg=715000,matd3=671000: what each reaches in that time)")  # fmt: skip
    rep_cmd.set_defaults(func=_reproduce)

    st = sub.add_parser("study", help="every reproduce row on several seeds; pooled, best-response tests; intervals")
    st.add_argument("--robot", choices=("agile", "laikago"), default="agile")
    st.add_argument("--seeds", default="0-4", help="e.g. 0-4 or 0,2,5 (one reproduce folder each)")
    st.add_argument("--out", default="runs/study")
    st.add_argument("--episodes", type=positive_int, default=100, help="episodes per test and chaser")
    st.add_argument("--budget-scale", type=float, default=1.0, help="as reproduce's (0.02: the whole study in minutes)")
    st.add_argument("--best-response", choices=BEST_RESPONSE_BUDGETS, default="study",
                    help="LearnToEscape budget per chaser (study: 8 escapees, pop. 16, 100 iterations)")  # fmt: skip
    st.add_argument("--workers", type=positive_int, default=2, help="pool workers for the evaluations")
    st.add_argument("--variants", default="", help="variants of a row beyond the paper to train and test too, "
                    "comma-separated (chase_escape_baselines.experiments.study.VARIANTS)")  # fmt: skip
    st.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a field of every CMA-ES run's config")  # fmt: skip
    st.add_argument("--variant-seeds", default=None,
                    help="train the variants on these seeds only, e.g. 0-1 (default: every --seeds)")  # fmt: skip
    st.set_defaults(func=_study)

    bc = sub.add_parser("budget-curve", help="some study rows at other chase budgets, tested as the study tests them")
    bc.add_argument("--study", default="runs/study", help="the study's --out (its preset, seeds and held-out sets)")
    bc.add_argument("--rows", default="adversary,circular,cone", help="CMA-ES rows to retrain, comma-separated")
    bc.add_argument("--scales", default="0.5,2", help="budgets as multiples of the study's, comma-separated")
    bc.add_argument("--seeds", default="0-1", help="study seeds to retrain on, e.g. 0-1")
    bc.add_argument("--out", default="runs/budget_curve")
    bc.add_argument("--episodes", type=positive_int, default=100, help="episodes per test and chaser")
    bc.add_argument("--best-response", choices=BEST_RESPONSE_BUDGETS, default="study",
                    help="LearnToEscape budget per chaser (as the study's)")  # fmt: skip
    bc.add_argument("--workers", type=positive_int, default=2, help="pool workers for the evaluations")
    bc.add_argument("--train-only", action="store_true",
                    help="train the rows and stop (testing needs every study seed's pi_adversary)")  # fmt: skip
    bc.set_defaults(func=_budget_curve)

    esc = sub.add_parser("escapees", help="list the escapee names")
    esc.set_defaults(func=_escapees)
    chs = sub.add_parser("chasers", help="list the chaser policy names")
    chs.set_defaults(func=_chasers)

    spaces = sub.add_parser("spaces", help="print the agents' spaces")
    _env_args(spaces, "cone")
    spaces.set_defaults(func=_spaces)

    for cmd in (ev, esc, chs, tr, br_cmd, *table_cmds):
        cmd.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE",
                         help="import MODULE first (it may register escapees or chasers)")  # fmt: skip
    for cmd in sub.choices.values():  # every command, so that a new one cannot miss it
        cmd.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    return parser


def import_modules(modules: list[str]) -> None:
    """Import each ``--import`` module, the working directory first on ``sys.path`` (as for
    ``python -m``: a console script's path holds only its own folder), so that a module of the
    project one runs from is found; pool workers inherit the path."""
    if modules and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
    for module in modules:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            raise ValueError(f"--import {module}: no module named {exc.name!r} on the path (the working directory "
                             f"{os.getcwd()} and the installed packages)") from None  # fmt: skip


def _resume_command() -> str:
    argv = [a for a in sys.argv[1:] if a != "--resume"]
    return " ".join(["chase-escape", *argv, "--resume"])


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # SIGTERM: stop as Ctrl-C does (workers killed, checkpoint kept)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # A command started in the background by a non-interactive shell (`cmd &`, CI scripts)
    # inherits SIGINT as ignored: a Ctrl-C or `kill -INT` sent to it on purpose must still stop it.
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        import_modules(getattr(args, "imports", []))
        return args.func(args)
    except KeyboardInterrupt:
        if args.command == "train":
            hint = f"; the last checkpoint is kept, continue with: {_resume_command()}"
        elif args.command == "best-response":  # it measures only the rows not yet in its file
            hint = f"; every row measured is kept, continue with: chase-escape {' '.join(sys.argv[1:])}"
        elif args.command in ("reproduce", "study", "budget-curve"):  # they resume every unfinished run by themselves
            hint = f"; every run keeps its last checkpoint, continue with: chase-escape {' '.join(sys.argv[1:])}"
        else:
            hint = ""
        print(f"chase-escape: interrupted{hint}", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        # Skip interpreter shutdown: it joins concurrent.futures' threads, which an interrupt can
        # leave waiting forever. Checkpoints are already on disk; the lock and any worker go with us.
        os._exit(130)
    except SystemExit:
        raise
    except Exception as exc:  # noqa: BLE001 - one line for the user; --debug for the traceback
        if args.debug:
            raise
        known = isinstance(exc, (ValueError, OSError, RunError))
        text = str(exc) if known else f"{type(exc).__name__}: {exc}"
        print(f"chase-escape: error: {text} (--debug shows the traceback)", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)


if __name__ == "__main__":
    sys.exit(main())
