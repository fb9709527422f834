"""What outside clients rely on, each once a fault of ours: reset infos with every step key (TorchRL
builds its specs from reset), a package cloudpickle can pickle (RLlib's register_env, spawn
vectorisers), ``max_cycles``, rendering that fails with a Python error, ``render_fps`` from the
step time, and PettingZoo's own tests without a warning. The outside libraries themselves are in
``tests/test_clients.py``."""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
import textwrap
import warnings

import cloudpickle
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, seed_test

import chase_escape

CHASERS = ["unicycle", "agile", "laikago"]


@pytest.mark.parametrize("chaser", CHASERS)
def test_reset_infos_carry_every_key_of_the_step_infos(chaser):
    env = chase_escape.parallel_env(chaser=chaser, scenario="learned", max_steps=5)
    _, reset_infos = env.reset(seed=0)
    *_, step_infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    for agent in env.possible_agents:
        assert set(reset_infos[agent]) == set(step_infos[agent]), agent
        assert all(reset_infos[agent][k] == 0.0 for k in reset_infos[agent] if k.startswith("reward_"))
    env.close()


def test_the_package_is_a_plain_module_that_cloudpickle_sends_to_a_spawned_process():
    assert type(chase_escape) is type(os)  # no module-class swap
    factory = cloudpickle.dumps(lambda cfg: chase_escape.parallel_env(chaser="unicycle", **cfg))
    code = textwrap.dedent("""
        import sys, cloudpickle
        env = cloudpickle.loads(sys.stdin.buffer.read())({"max_steps": 3})
        obs, _ = env.reset(seed=0)
        print(type(env).__name__, sorted(obs))
    """)
    out = subprocess.run([sys.executable, "-c", code], input=factory, capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr.decode()[-2000:]
    assert out.stdout.decode().split()[-3:] == ["ChaseEscapeEnv", "['chaser_0',", "'escapee_0']"]
    # the names that share a submodule's old name are the functions, whatever was imported before
    importlib.import_module("chase_escape.envs.pettingzoo_env")
    importlib.import_module("chase_escape.runtime.rollouts")

    assert callable(chase_escape.env) and chase_escape.rollout.__module__ == "chase_escape.runtime.rollouts"


def test_max_cycles_is_pettingzoos_name_for_the_episode_length():
    max_cycles_test(chase_escape)
    env = chase_escape.parallel_env(chaser="unicycle", max_cycles=7)
    assert env.max_steps == 7
    with pytest.raises(ValueError, match="max_cycles: the same as max_steps"):
        chase_escape.parallel_env(chaser="unicycle", max_cycles=7, max_steps=8)


def test_render_fps_is_one_frame_per_env_step():
    assert chase_escape.parallel_env(chaser="unicycle").metadata["render_fps"] == 500
    assert chase_escape.parallel_env(chaser="unicycle", action_repeat=10).metadata["render_fps"] == 50


def test_render_before_reset_is_a_clear_error():
    env = chase_escape.parallel_env(chaser="unicycle", render_mode="rgb_array")
    with pytest.raises(RuntimeError, match=r"render\(\): call reset\(\) first"):
        env.render()
    env.reset(seed=0)
    assert env.render().shape == (240, 320, 3)  # still usable
    env.close()


@pytest.mark.parametrize("display", [None, ":987"])
def test_human_rendering_without_a_display_raises_instead_of_ending_the_process(monkeypatch, display):
    if display is None:
        monkeypatch.delenv("DISPLAY", raising=False)
    else:  # a display number no X server serves
        monkeypatch.setenv("DISPLAY", display)
    with pytest.raises(RuntimeError, match="render_mode='human'.*rgb_array"):
        chase_escape.parallel_env(chaser="unicycle", render_mode="human")
    env = chase_escape.parallel_env(chaser="unicycle", render_mode="rgb_array")  # the process goes on
    env.reset(seed=0)
    env.close()


@pytest.mark.parametrize("chaser", CHASERS)
def test_pettingzoos_own_tests_raise_no_warning(chaser):
    kw = {"chaser": chaser, "scenario": "learned", "max_steps": 30}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # what api_test says of any asymmetric game (a chaser and a dot-bot): a fact, not a fault
        for fact in ("Agents have different (observation|action) space sizes", "Observations are different shapes"):
            warnings.filterwarnings("ignore", message=fact)
        parallel_api_test(chase_escape.parallel_env(**kw), num_cycles=40)
        parallel_seed_test(lambda: chase_escape.parallel_env(**kw), num_cycles=40)
        api_test(chase_escape.env(**kw), num_cycles=40)
        seed_test(lambda: chase_escape.env(**kw), num_cycles=40)


_RENDER_SCRIPT = """
import chase_escape
from pettingzoo.test import render_test
for chaser in ("unicycle", "agile", "laikago"):
    render_test(lambda render_mode=None: chase_escape.env(chaser=chaser, max_steps=20, render_mode=render_mode))
first = chase_escape.parallel_env(chaser="unicycle", render_mode="human")
try:
    chase_escape.parallel_env(chaser="unicycle", render_mode="human")
except RuntimeError as exc:
    print("refused:", exc)
first.close()
chase_escape.parallel_env(chaser="unicycle", render_mode="human").close()  # the GUI is free again
print("render_test passed")
"""


@pytest.mark.slow
def test_pettingzoo_render_test_passes_on_a_display_of_its_own(tmp_path):
    """Under a private Xvfb (started here, stopped by its PID): PettingZoo's render_test opens
    ``render_mode="human"`` first, then every mode; a second GUI env is refused with a message."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (.ci/run installs it: apt-get install xvfb)")
    read, write = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    os.close(write)
    try:
        with os.fdopen(read) as f:
            number = f.readline().strip()
        assert number.isdigit(), "Xvfb did not report its display"
        env = {**os.environ, "DISPLAY": f":{number}"}
        for _ in range(2):  # once, on a busy machine, PyBullet's GUI could not reach the fresh server: retry that
            out = subprocess.run([sys.executable, "-c", _RENDER_SCRIPT], env=env, capture_output=True, text=True,
                                 timeout=300)  # fmt: skip
            if "cannot connect to X server" not in out.stderr or server.poll() is not None:
                break
        alive = "running" if server.poll() is None else f"exited with {server.returncode}"
        assert out.returncode == 0, f"(Xvfb on :{number}: {alive}) " + out.stderr[-3000:]
        assert "refused: render_mode='human': another env of this process has PyBullet's GUI open" in out.stdout
        assert "render_test passed" in out.stdout.splitlines()  # PyBullet's GUI prints its own lines at exit
    finally:
        server.terminate()
        server.wait(timeout=30)
