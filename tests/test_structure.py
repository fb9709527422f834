"""The package's shape: no import cycle, pure modules that load no simulator, one algorithm registry
that the CLI lists, per-algorithm presets, and ``eval --run`` on every algorithm's run folder."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from chase_escape_baselines import cli
from chase_escape_baselines.algorithms import ALGORITHMS, default_config, make_algorithm

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"chase_escape": "chase_escape", "baselines": "chase_escape_baselines"}  # folder: installed name


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    parts[0] = PACKAGES[parts[0]]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """Modules of our packages that ``path`` imports anywhere (module level, in functions, under
    TYPE_CHECKING): every import statement counts."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:  # "chase_escape.robots.laikago.Laikago" -> its module
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def test_no_import_cycle_in_the_packages():
    files = [p for folder in PACKAGES for p in (ROOT / folder).rglob("*.py")]
    modules = {_module_name(p) for p in files}
    graph = {_module_name(p): _imports(p, modules) for p in files}
    # a module imports its package's __init__ implicitly; that edge is part of any real cycle too
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt) :] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert graph["chase_escape.envs.pettingzoo_env"], "the parser found no import at all: the test would pass vacuously"
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_trainer_and_nothing_of_the_env_imports_an_experiment():
    files = [p for folder in PACKAGES for p in (ROOT / folder).rglob("*.py")]
    modules = {_module_name(p) for p in files}
    experiments = "chase_escape_baselines.experiments"
    assert any(m.startswith(experiments + ".") for m in modules), "no experiment module found: the test would pass"
    users = {  # the experiments, the CLI that runs them, and the package's face may import them
        _module_name(p): _imports(p, modules) for p in files
        if not _module_name(p).startswith((experiments, "chase_escape_baselines.cli"))
    }  # fmt: skip
    crossings = sorted(f"{m} -> {t}" for m, targets in users.items() for t in targets if t.startswith(experiments))
    assert not crossings, "trainers or the env import experiments: " + ", ".join(crossings)


def test_the_installed_packages_name_no_path_under_docs():
    """Copying results into docs/ is the repository's tools/export_results.py, not installed code: no
    string of the installed packages but their docstrings names a path under docs/."""
    found = []
    for folder in PACKAGES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            tree = ast.parse(path.read_text())
            docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                          if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                          and n.body and isinstance(n.body[0], ast.Expr)}  # fmt: skip
            found += [f"{path.relative_to(ROOT)}:{n.lineno}" for n in ast.walk(tree)
                      if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docstrings
                      and ("docs/" in n.value or n.value == "docs")]  # fmt: skip
    assert not found, "installed code naming docs/: " + ", ".join(found)


def test_no_module_imports_another_modules_private_names():
    crossings = []
    for folder in PACKAGES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module != "__future__":
                    crossings += [f"{path.relative_to(ROOT)}: {a.name}" for a in node.names
                                  if a.name.startswith("_") and not a.name.startswith("__")]  # fmt: skip
    assert not crossings, "private names imported across modules: " + ", ".join(crossings)


@pytest.mark.parametrize(
    "module", ["rewards", "metrics", "scenarios", "geometry", "records", "checkpoint", "keywords", "registry"]
)
def test_pure_modules_load_no_simulator(module):
    code = (f"import sys, chase_escape.core.{module}; "
            "print([m for m in ('pybullet', 'pettingzoo', 'gymnasium', 'torch') if m in sys.modules])")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip() == "[]"


def test_the_game_module_needs_no_pettingzoo():
    code = "import sys, chase_escape.envs.game; print('pettingzoo' in sys.modules, 'gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip() == "False False"


def test_the_cli_lists_the_registry_and_every_algorithm_has_its_presets():
    assert cli.ALGOS == tuple(ALGORITHMS)
    for name in ALGORITHMS:
        cfg = default_config(name)
        assert type(cfg).__name__.endswith("Config")
    assert default_config("cmaes-adversarial").chaser == "unicycle"  # demo
    assert default_config("cmaes-adversarial", "small").chaser == "laikago"
    with pytest.raises(ValueError, match=r"matd3 has the presets \['default'\], got 'small'"):
        default_config("matd3", "small")
    with pytest.raises(ValueError, match="cmaes-cone has the presets"):
        default_config("cmaes-cone", "tiny")


def test_train_refuses_a_preset_the_algorithm_does_not_have(tmp_path, capsys):
    assert cli.main(["train", "--algo", "sb3-ppo", "--preset", "demo", "--out", str(tmp_path / "r")]) == 2
    assert "sb3-ppo has the presets ['default'], got 'demo'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def _train_tiny(algo: str, out: Path) -> None:
    if algo == "cmaes-adversarial":
        cfg = default_config(algo, "smoke")
    elif algo == "matd3":
        cfg = default_config(algo).override(["episodes=3", "max_steps=20", "learning_starts=30", "eval_every=3",
                                             "eval_episodes=1", "batch_size=16"])  # fmt: skip
    else:
        cfg = default_config(algo).override(["total_steps=64", "chunk_steps=64", "eval_episodes=1", "n_envs=1"])
    trainer = make_algorithm(algo, cfg, out)
    try:
        assert trainer.train() is True
    finally:
        trainer.close()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["cmaes-adversarial", "matd3", "sb3-sac"])
def test_eval_run_works_on_every_algorithms_run(tmp_path, capsys, algo):
    out = tmp_path / algo
    _train_tiny(algo, out)
    capsys.readouterr()
    report = tmp_path / f"{algo}.json"
    assert cli.main(["eval", "--run", str(out), "--episodes", "2", "--json", str(report)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("-- ") and "catch" in text
    # --json keeps each printed set's summary
    summaries = json.loads(report.read_text())
    assert sorted(summaries) == sorted(line[3:] for line in text.splitlines() if line.startswith("-- "))
    assert all(summary["episodes"] == 2 for summary in summaries.values())
    run = json.loads((out / "run.json").read_text())
    assert run["algo"] == algo
    # one run-folder owner: the same metric names for every trainer, in metrics.jsonl and TensorBoard
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert rows and all("charts/SPS" in r and "total_steps" in r for r in rows)
    evaluated = [r for r in rows if "eval/chaser_return" in r]
    assert evaluated and all("eval/catch_rate" in r and "eval/fall_rate" in r for r in evaluated)
    metric_keys = {k for r in rows for k in r if "/" in k}
    assert all(k.startswith(("charts/", "losses/", "eval/")) for k in metric_keys)
    assert not {"sps", "SPS", "fitness_mean", "eval_return_mean"} & {k for r in rows for k in r}
    assert list((out / "tb").glob("events.out.tfevents.*"))
    assert (out / "metrics.csv").read_text().splitlines()[0].count("charts/SPS") == 1


def test_rows_of_older_runs_take_todays_metric_names():
    from chase_escape_baselines.common.run_folder import standard_row

    chase = {"kind": "chase", "fitness_mean": 1.0, "sps": 9.0, "eval_return_mean": 2.0, "eval_catch_rate": 50.0}
    assert standard_row(chase) == {"kind": "chase", "charts/fitness_mean": 1.0, "charts/SPS": 9.0,
                                   "eval/chaser_return": 2.0, "eval/catch_rate": 50.0}  # fmt: skip
    escape = {"kind": "escape", "fitness_best": 3.0, "catches": 0.5, "escapee_mean": [1.0]}
    assert standard_row(escape) == {"kind": "escape", "charts/escapee_fitness_best": 3.0, "charts/catches": 0.5,
                                    "escapee_mean": [1.0]}  # fmt: skip
    assert standard_row({"SPS": 5.0, "charts/episodic_return_chaser": 1.0}) == {
        "charts/SPS": 5.0,
        "charts/episodic_return_chaser": 1.0,
    }


def test_eval_run_on_a_folder_without_a_run_is_one_clear_error(tmp_path, capsys):
    assert cli.main(["eval", "--run", str(tmp_path)]) == 2
    assert "no run.json" in capsys.readouterr().err


def test_the_trainers_install_as_chase_escape_baselines_not_baselines():
    import chase_escape_baselines

    assert Path(chase_escape_baselines.__file__).parent == ROOT / "baselines"
    code = "import chase_escape_baselines.algorithms, sys; print('baselines' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/", check=True).stdout
    assert out.strip() == "False"  # nothing of ours takes the name OpenAI Baselines installs under


@pytest.mark.parametrize("algo", ["cmaes-adversarial", "matd3", "sb3-ppo"])
def test_every_trainer_config_sets_the_env_fields_alike(algo):
    from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
    from chase_escape.robots import AgileConfig
    from chase_escape_baselines.algorithms import default_config

    cfg = default_config(algo).override(["chaser=agile", "d_min=0.7", "catch_bonus=2", "fall_penalty=1.5"])
    kw = cfg.env_kwargs("cone", "chase") if algo.startswith("cmaes") else cfg.env_kwargs()
    env = ChaseEscapeEnv(**kw)
    try:
        assert isinstance(env.chaser_config, AgileConfig)
        assert (env.default_d_min, env.catch_bonus, env.fall_penalty) == (0.7, 2.0, 1.5)
    finally:
        env.close()
    with pytest.raises(ValueError, match="chaser: expected one of"):
        default_config(algo).override(["chaser=hexapod"])


def test_the_env_package_imports_no_trainer_code():
    """Installing and using the env needs no trainer: no module of chase_escape imports
    chase_escape_baselines, and an episode (PettingZoo API and rollout API) loads none of it."""
    files = list((ROOT / "chase_escape").rglob("*.py"))
    modules = {_module_name(p) for p in files} | {"chase_escape_baselines"}
    offenders = {
        _module_name(p) for p in files if any(m.startswith("chase_escape_baselines") for m in _imports(p, modules))
    }
    assert not offenders
    code = (
        "import sys, chase_escape\n"
        "env = chase_escape.parallel_env(chaser='agile', max_steps=50)\n"
        "obs, _ = env.reset(seed=0)\n"
        "while env.agents:\n"
        "    env.step({a: env.action_space(a).sample() for a in env.agents})\n"
        "single = chase_escape.ChaseEscapeEnv(chaser='unicycle', max_steps=50)\n"
        "chase_escape.rollout(single, 'pursuit', 'flee', seed=1)\n"
        "print(sorted(m for m in sys.modules if m.startswith('chase_escape_baselines')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


#: the env package's layers, lowest first: a module imports only its own layer and those below
LAYERS = ("core", "robots", "envs", "policies", "runtime", "single_agent")


def test_each_layer_imports_only_the_layers_below_it():
    files = list((ROOT / "chase_escape").rglob("*.py"))
    modules = {_module_name(p) for p in files}

    def layer(module: str) -> int | None:
        parts = module.split(".")
        return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None

    upward = []
    for path in files:
        own = layer(_module_name(path))
        if own is None:  # the package's face (chase_escape/__init__.py) may name every layer
            continue
        for target in _imports(path, modules):
            theirs = layer(target)
            if theirs is not None and theirs > own:
                upward.append(f"{_module_name(path)} -> {target}")
    assert {layer(m) for m in modules} >= set(range(len(LAYERS)))  # every layer has modules
    assert not upward, "imports that run up a layer: " + "; ".join(upward)


def test_star_import_gives_every_public_name():
    namespace: dict = {}
    exec("from chase_escape import *", namespace)  # noqa: S102 - the statement a user types
    import chase_escape

    assert set(chase_escape.__all__) <= set(namespace) and "parallel_env" in namespace


def test_eval_run_works_on_a_cmaes_run_stopped_before_its_first_chase_stage_ended(tmp_path, capsys):
    out = tmp_path / "stopped"
    trainer = make_algorithm("cmaes-adversarial", default_config("cmaes-adversarial", "smoke"), out)
    try:
        assert trainer.train(max_iterations=1) is False
    finally:
        trainer.close()
    assert not (out / "chaser.npz").exists() and (out / "chaser_current.npz").exists()
    capsys.readouterr()
    assert cli.main(["eval", "--run", str(out), "--episodes", "2", "--executor", "serial"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("-- ensemble") and text.rstrip().endswith(f"(chaser: {out / 'chaser_current.npz'})")


def test_eval_run_tests_a_cmaes_run_against_the_whole_ensemble_it_trained_with(tmp_path):
    from chase_escape import evaluate
    from chase_escape_baselines.report import evaluate_run

    out = tmp_path / "extra"
    cfg = default_config("cmaes-adversarial", "smoke").override(["extra_escapees=flee", "executor=serial"])
    trainer = make_algorithm("cmaes-adversarial", cfg, out)
    try:
        trainer.train(max_iterations=1)
    finally:
        trainer.close()
    summary = evaluate_run(out, episodes=6)["ensemble"]
    chaser = f"mlp:{out / 'chaser_current.npz'}"
    env = cfg.env_kwargs("learned", "chase")
    assert summary == evaluate(env, chaser, ["static", "flee"], 6, 0, symmetry_weight=cfg.symmetry_weight).summary
    assert summary != evaluate(env, chaser, ["static"], 6, 0, symmetry_weight=cfg.symmetry_weight).summary
