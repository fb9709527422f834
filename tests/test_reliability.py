"""Runs that cannot be lost or mixed, inputs that get a clear message."""

from __future__ import annotations

import copy
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import chase_escape
from chase_escape import MLPPolicy, evaluate, rollout
from chase_escape.core.records import CHASER, ESCAPEE
from chase_escape.policies.escapees import make_escapee, register_escapee, unregister_escapee
from chase_escape.runtime.executors import ProcessExecutor
from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.cmaes.presets import preset
from chase_escape_baselines.common import checkpoint_format
from chase_escape_baselines.common.base import RunError, RunLock

SMOKE = preset("smoke")


def _cli(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "chase_escape_baselines.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)  # fmt: skip


def _train_briefly(algo, out, cfg=SMOKE):
    trainer = make_algorithm(algo, cfg, out)
    trainer.train(max_iterations=1)
    trainer.close()


def _train_args(out, *extra):
    return ["train", "--preset", "smoke", "--out", str(out), "--no-report", *extra]


# --- run folders: one owner, only its own run ----------------------------------------------------
@pytest.mark.slow
def test_two_trainers_cannot_share_a_run_folder(tmp_path):
    out = tmp_path / "run"
    long = ("--set", "chase_iterations=100000,100000", "--set", "seed=1")
    first = subprocess.Popen([sys.executable, "-m", "chase_escape_baselines.cli", *_train_args(out, *long)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not (out / "checkpoint.npz").exists():
            time.sleep(0.05)
        fresh = _cli(*_train_args(out, *long))
        resumed = _cli(*_train_args(out, *long, "--resume"))
        assert first.poll() is None, "the first run should still be training"
        for proc in (fresh, resumed):
            assert proc.returncode == 2
            assert f"is being trained by pid {first.pid}" in proc.stderr.splitlines()[-1]
            assert "Traceback" not in proc.stderr
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(timeout=60)
    assert first.returncode == 130
    assert json.loads((out / "run.json").read_text())["config"]["seed"] == 1
    assert not (out / "ensemble").exists() and not (out / "heldout").exists()
    again = make_algorithm("cmaes-adversarial", SMOKE.override(["chase_iterations=100000,100000", "seed=1"]), out,
                           resume=True)  # fmt: skip
    again.close()  # the stopped run's folder is free again


@pytest.mark.slow
def test_another_algorithm_never_overwrites_a_run(tmp_path):
    out = tmp_path / "run"
    _train_briefly("cmaes-adversarial", out)
    before = (out / "run.json").read_text()
    from chase_escape_baselines.algorithms import default_config

    for algo in ("sb3-ppo", "matd3"):
        with pytest.raises(RunError, match="already holds a cmaes-adversarial run"):
            make_algorithm(algo, default_config(algo), out)
    assert (out / "run.json").read_text() == before
    again = make_algorithm("cmaes-adversarial", SMOKE, out, resume=True)
    assert again.train() is True  # still resumable
    again.close()


def test_a_foreign_checkpoint_is_refused(tmp_path):
    zig, adv = tmp_path / "zig", tmp_path / "adv"
    _train_briefly("cmaes-zigzag", zig)
    _train_briefly("cmaes-adversarial", adv)
    shutil.copy(zig / "checkpoint.npz", adv / "checkpoint.npz")
    with pytest.raises(RunError, match="a cmaes-zigzag checkpoint"):
        make_algorithm("cmaes-adversarial", SMOKE, adv, resume=True)
    checkpoint_format.save(adv / "checkpoint.npz", {"not": "a trainer"})
    with pytest.raises(RunError, match="not a trainer checkpoint"):
        make_algorithm("cmaes-adversarial", SMOKE, adv, resume=True)
    checkpoint_format.save(adv / "checkpoint.npz", {"algo": "cmaes-adversarial", "state": {"stage": 1}})
    with pytest.raises(RunError, match="not a cmaes-adversarial trainer state"):
        make_algorithm("cmaes-adversarial", SMOKE, adv, resume=True)


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage"])
def test_a_damaged_checkpoint_gets_a_clear_error(tmp_path, damage):
    out = tmp_path / "run"
    _train_briefly("cmaes-cone", out)
    data = (out / "checkpoint.npz").read_bytes()
    (out / "checkpoint.npz").write_bytes({"truncated": data[: len(data) // 2], "empty": b"",
                                          "garbage": os.urandom(256)}[damage])  # fmt: skip
    with pytest.raises(RunError, match="not a readable checkpoint"):
        make_algorithm("cmaes-cone", SMOKE, out, resume=True)
    RunLock(out).release()  # the failed resume gave the folder back


def test_resume_may_change_the_executor_and_workers_only(tmp_path):
    out = tmp_path / "run"
    _train_briefly("cmaes-cone", out)
    moved = SMOKE.override(["executor=pool", "workers=1"])
    trainer = make_algorithm("cmaes-cone", moved, out, resume=True)
    assert trainer.train() is True
    trainer.close()
    with pytest.raises(RunError, match="another config"):
        make_algorithm("cmaes-cone", SMOKE.override(["sigma0=0.2"]), out, resume=True)


@pytest.mark.parametrize(
    "assignment, field",
    [("chaser_popsize=0", "chaser_popsize"), ("chaser_popsize=1", "chaser_popsize"),
     ("escapee_popsize=1", "escapee_popsize"), ("max_steps=0", "max_steps"), ("chase_rollouts=0", "chase_rollouts"),
     ("generations=0", "generations"), ("eval_every=0", "eval_every"), ("workers=0", "workers"),
     ("sigma0=-1", "sigma0"), ("executor=cloud", "executor")],
)  # fmt: skip
def test_bad_config_values_are_refused_before_a_folder_exists(tmp_path, assignment, field):
    with pytest.raises(ValueError, match=f"^{field}: expected"):
        SMOKE.override([assignment])
    proc = _cli(*_train_args(tmp_path / "run", "--set", assignment))
    assert proc.returncode == 2 and proc.stderr.splitlines()[-1].startswith(f"chase-escape: error: {field}: expected")
    assert "Traceback" not in proc.stderr and not (tmp_path / "run").exists()


@pytest.mark.slow
def test_cli_usage_errors_are_one_line(tmp_path):
    cases = [
        (["train", "--preset", "smoke", "--out", str(tmp_path / "r"), "--max-iterations", "0"], "--max-iterations"),
        (["train", "--preset", "smoke", "--out", str(tmp_path / "nothing"), "--resume"], "no checkpoint.npz"),
        (["eval", "--chaser", "unicycle", "--episodes", "2", "--workers", "0"], "workers: expected"),
    ]
    cases.append((["sine", "--policy", "p=pursuit", "--episodes", "0"], "argument --episodes: expected an integer"))
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    cases += [(_train_args(a_file), "cannot use it as a run folder"),
              (_train_args("/proc/chase_escape_run"), "cannot use it as a run folder")]  # fmt: skip
    for args, message in cases:
        proc = _cli(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = [line for line in proc.stderr.splitlines() if not line.startswith("pybullet build time")]
        assert len(lines) == 1 and message in lines[0], (args, proc.stderr)
    proc = _cli(*_train_args(a_file), "--debug")
    assert "Traceback" in proc.stderr


@pytest.mark.parametrize("command", [["eval", "--chaser", "unicycle"], ["sine", "--policy", "p=pursuit"],
                                     ["unseen", "--policy", "p=pursuit", "--escapees", "flee"],
                                     ["cross-eval", "--policy", "p=pursuit", "--adversaries", "flee"], ["reproduce"],
                                     ["train", "--preset", "smoke", "--eval-episodes"]])  # fmt: skip
def test_episode_counts_are_refused_by_the_argument_parser(command, capsys, tmp_path, monkeypatch):
    """Before a progress bar, a worker or a run folder: one line, exit status 2."""
    from chase_escape_baselines.cli import main

    monkeypatch.chdir(tmp_path)
    flag = command[-1] if command[-1].startswith("--") else "--episodes"
    base = command[:-1] if flag != "--episodes" else command
    for bad in ("0", "-3", "two"):
        with pytest.raises(SystemExit) as stop:
            main([*base, flag, bad])
        err = capsys.readouterr().err.strip().splitlines()
        assert stop.value.code == 2 and len(err) == 1, err
        assert err[0].startswith(f"chase-escape: error: argument {flag}: expected an integer >= 1, got")
    assert not list(tmp_path.iterdir())


# --- signals: workers die with the trainer -------------------------------------------------------
def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def _children(pid: int) -> set[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return {int(x) for x in out.split()}


def _start_on_the_pool(args, folder):
    """Start a CLI command whose episodes run on two pool workers; return it once they are busy."""
    err = open(folder / "stderr.txt", "w")  # noqa: SIM115 - a file, not a pipe: tqdm writes a lot
    proc = subprocess.Popen([sys.executable, "-m", "chase_escape_baselines.cli", *args], stdout=subprocess.DEVNULL,
                            stderr=err, env={**os.environ, "PYTHONPATH": str(folder)})  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline and len(_children(proc.pid)) < 2:  # two pool workers (and a tracker)
        time.sleep(0.1)
    time.sleep(1.0)
    return proc, _children(proc.pid)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL, signal.SIGINT])
def test_a_signal_to_the_trainer_leaves_no_worker_alive(tmp_path, sig):
    args = _train_args(tmp_path / "run", "--set", "executor=pool", "--set", "chase_iterations=200,200",
                       "--set", "max_steps=400")  # fmt: skip
    proc, children = _start_on_the_pool(args, tmp_path)
    assert len(children) >= 2
    proc.send_signal(sig)
    proc.wait(timeout=30)
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(c) for c in children):
        time.sleep(0.1)
    assert not any(_alive(c) for c in children)
    if sig != signal.SIGKILL:
        err = (tmp_path / "stderr.txt").read_text()
        assert proc.returncode == 130 and "Traceback" not in err and "--resume" in err, err


def test_ctrl_c_stops_an_evaluation_whose_worker_hangs(tmp_path):
    (tmp_path / "hanging_escapee.py").write_text(
        textwrap.dedent("""
        import time
        from chase_escape import register_escapee

        @register_escapee("hang")
        class Hang:
            def reset(self, rng):
                pass

            def act(self, observation, info):
                time.sleep(3600)
    """)
    )
    args = ["eval", "--import", "hanging_escapee", "--escapee", "hang", "--executor", "pool", "--episodes", "4"]
    proc, _ = _start_on_the_pool(args, tmp_path)
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    assert time.time() - t0 < 8 and proc.returncode == 130


# --- escapees -------------------------------------------------------------------------------------
class _Returns:
    def __init__(self, value):
        self.value = value

    def reset(self, rng):
        pass

    def act(self, observation, info):
        return self.value


@pytest.mark.parametrize("bad", [(1.0, 2.0, 3.0), 1.5, None, "ab", 1 + 2j, ("1", "2"), (1.0, 2j)])
def test_an_escapee_returning_no_twist_is_named_in_the_error(make_env, bad):
    env = make_env(chaser="unicycle", scenario="learned", max_steps=10)
    with pytest.raises(TypeError, match=r"escapee '_Returns': act\(observation, info\) must return a twist"):
        rollout(env, "pursuit", _Returns(bad), seed=0)
    assert rollout(env, "pursuit", "flee", seed=0).length == 10  # the env is still usable


class _Hangs(_Returns):
    def act(self, observation, info):
        time.sleep(30)


def test_a_hanging_escapee_is_stopped_with_its_name(make_env):
    env = make_env(chaser="unicycle", scenario="learned", max_steps=10)
    t0 = time.time()
    with pytest.raises(TimeoutError, match="escapee '_Hangs'.*within 0.3 s"):
        rollout(env, "pursuit", _Hangs(None), seed=0, escapee_timeout=0.3)
    assert time.time() - t0 < 5
    gym_env = chase_escape.ChaserEnv(escapee=_Hangs(None), chaser="unicycle", escapee_timeout=0.3)
    gym_env.reset(seed=0)
    with pytest.raises(TimeoutError, match="_Hangs"):
        gym_env.step(np.zeros(2))
    gym_env.close()


def test_a_hanging_escapee_is_stopped_on_the_pool(tmp_path):
    with ProcessExecutor(workers=1) as pool, pytest.raises(TimeoutError, match="_Hangs"):
        evaluate({"chaser": "unicycle", "scenario": "learned", "max_steps": 10}, "pursuit", _Hangs(None),
                 episodes=1, executor=pool, escapee_timeout=0.3)  # fmt: skip


def test_registry_edge_cases():
    policy = make_escapee(_Sidestep)
    assert isinstance(policy, _Sidestep)
    with pytest.raises(ValueError, match="built in"):
        unregister_escapee("static")
    with pytest.raises(ValueError, match="built in"):
        register_escapee("flee", _Sidestep, overwrite=True)
    assert "static" in chase_escape.list_escapees()


class _Sidestep:
    def reset(self, rng):
        pass

    def act(self, observation, info):
        return 2.0, 1.5


def test_a_plugin_reusing_a_builtin_name_does_not_break_import(tmp_path):
    dist = tmp_path / "badplugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: badplugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[chase_escape.escapees]\nflee = badplugin:Cls\ndodge = badplugin:Cls\n")
    (tmp_path / "badplugin.py").write_text("class Cls:\n    def reset(self, rng): pass\n"
                                           "    def act(self, o, i): return 0.5, 0.0\n")  # fmt: skip
    script = ("import warnings; warnings.simplefilter('always')\n"
              "import chase_escape\nfrom chase_escape.policies.escapees import FleeEscapee, make_escapee\n"
              "assert isinstance(make_escapee('flee'), FleeEscapee)\n"
              "print(type(make_escapee('dodge')).__name__)")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(tmp_path)})  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "Cls"
    assert "reuses a built-in escapee name and is ignored" in proc.stderr


# --- the env ------------------------------------------------------------------------------------
def test_a_copied_or_unpickled_env_is_a_new_env_with_its_own_client(make_env):
    env = make_env(chaser="laikago", scenario="cone", max_steps=50, d_min=0.7)
    first, _ = env.reset(seed=0)
    for twin in (copy.deepcopy(env), copy.copy(env), pickle.loads(pickle.dumps(env))):
        assert twin.world.client != env.world.client and twin.d_min == 0.7 and twin.max_steps == 50
        obs, _ = twin.reset(seed=0)
        np.testing.assert_array_equal(obs[CHASER], first[CHASER])
        twin.step({CHASER: np.ones(12), ESCAPEE: np.zeros(2)})
        twin.close()
    obs, *_ = env.step({CHASER: np.zeros(12), ESCAPEE: np.zeros(2)})  # untouched by its twins
    assert env.steps == 1 and np.isfinite(obs[CHASER]).all()


@pytest.mark.parametrize("kwargs, message", [
    ({"render_size": (-5, 10)}, "render_size"), ({"render_size": (0, 0)}, "render_size"),
    ({"render_size": "big"}, "render_size"), ({"max_steps": 0}, "max_steps"), ({"max_steps": 2.5}, "max_steps"),
])  # fmt: skip
def test_bad_env_keywords_are_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=f"^{message}: expected"):
        chase_escape.parallel_env(chaser="unicycle", **kwargs)


def test_state_before_reset_and_bad_options(make_env):
    env = make_env(chaser="unicycle", scenario="cone")
    with pytest.raises(RuntimeError, match="call reset"):
        env.state()
    with pytest.raises(TypeError, match="expected a dict"):
        env.reset(seed=0, options="x")
    env.reset(seed=0)
    assert env.state().shape == env.state_space.shape


# --- policies -----------------------------------------------------------------------------------
def test_a_policy_for_another_robot_is_a_clear_error(make_env, tmp_path):
    laikago = MLPPolicy(27, 12, metadata={"robot": "laikago", "role": "chaser"}).save(tmp_path / "l.npz")
    env = make_env(chaser="unicycle", scenario="cone", max_steps=5)
    with pytest.raises(ValueError, match="expects 27-D observations .*'laikago'.*observes 5-D"):
        rollout(env, f"mlp:{laikago}", None, seed=0)
    proc = _cli("eval", "--chaser", "unicycle", "--chaser-policy", str(laikago), "--episodes", "2",
                "--executor", "serial")  # fmt: skip
    assert proc.returncode == 2 and "expects 27-D" in proc.stderr.splitlines()[-1] and "Traceback" not in proc.stderr


def test_a_random_bytes_policy_file_is_a_clear_error(tmp_path):
    path = tmp_path / "random.npz"
    path.write_bytes(os.urandom(512))
    with pytest.raises(ValueError, match="not a policy saved by chase_escape"):
        MLPPolicy.load(path)
