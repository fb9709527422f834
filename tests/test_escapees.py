"""The escapee registry: functions, decorators, entry points; names used everywhere."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import chase_escape
from chase_escape import ChaserEnv, MLPPolicy, evaluate, list_escapees, make_escapee, register_escapee
from chase_escape.policies.escapees import unregister_escapee

RUNNER = '''
class Runner:
    """Runs straight ahead at {speed} m/s."""

    def __init__(self, speed={speed}):
        self.speed = speed

    def reset(self, rng):
        pass

    def act(self, observation, info):
        return self.speed, 0.0
'''

REGISTERING_MODULE = (
    RUNNER
    + """
from chase_escape import register_escapee


def make_runner():
    return Runner()


register_escapee("fn_runner", make_runner, overwrite=True)


@register_escapee("deco_runner", overwrite=True)
def make_deco_runner():
    return Runner(1.5)
"""
)


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """A module that registers escapees, and a tiny installed distribution with an entry point."""
    (tmp_path / "ce_plugin.py").write_text(REGISTERING_MODULE.format(speed=1.0))
    (tmp_path / "ce_ep_plugin.py").write_text(RUNNER.format(speed=2.0))  # registers nothing itself
    dist = tmp_path / "ce_ep_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: ce-ep-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[chase_escape.escapees]\nep_runner = ce_ep_plugin:Runner\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ("fn_runner", "deco_runner"):
        unregister_escapee(name)
    sys.modules.pop("ce_plugin", None)
    sys.modules.pop("ce_ep_plugin", None)


def _speed(name):
    policy = make_escapee(name)
    policy.reset(np.random.default_rng(0))
    return policy.act(np.zeros(3), {})[0]


def test_function_decorator_and_entry_point_escapees_resolve(plugin_dir):
    import ce_plugin  # noqa: F401  (registers fn_runner and deco_runner)

    assert {"fn_runner", "deco_runner", "ep_runner", "static", "random", "flee", "circle"} <= set(list_escapees())
    assert (_speed("fn_runner"), _speed("deco_runner"), _speed("ep_runner")) == (1.0, 1.5, 2.0)


@pytest.mark.parametrize("name,speed", [("fn_runner", 1.0), ("deco_runner", 1.5), ("ep_runner", 2.0)])
def test_registered_names_work_in_chaser_env_and_evaluate(plugin_dir, name, speed):
    import ce_plugin  # noqa: F401

    env = ChaserEnv(escapee=name, chaser="unicycle", max_steps=50)
    env.reset(seed=0)
    start = env.game.escapee.pose
    for _ in range(50):
        env.step(np.array([-1.0, 0.0]))
    moved = np.hypot(env.game.escapee.pose.x - start.x, env.game.escapee.pose.y - start.y)
    assert moved == pytest.approx(speed * 50 * 0.002)
    env.close()
    ev = evaluate({"chaser": "unicycle", "scenario": "learned", "max_steps": 50}, "pursuit", name, episodes=2)
    assert [e.escapee for e in ev.episodes] == [name, name]
    assert ev.episodes[0].returns["escapee_0"] != 0.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fn_runner", "deco_runner", "ep_runner"])
def test_registered_names_work_from_the_cli(plugin_dir, name):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin_dir), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "chase_escape_baselines.cli", "eval", "--chaser", "unicycle", "--escapee", name,
           "--episodes", "2", "--executor", "serial", "--import", "ce_plugin"]  # fmt: skip
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "episodes 2:" in out.stdout
    listed = subprocess.run([sys.executable, "-m", "chase_escape_baselines.cli", "escapees", "--import", "ce_plugin"],
                            env=env, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert name in listed.stdout.split()


def test_unknown_and_duplicate_names():
    with pytest.raises(ValueError, match=r"unknown escapee 'nope'; known: \[.*'static'.*\]"):
        make_escapee("nope")
    with pytest.raises(ValueError, match="is built in; register yours under another name"):
        register_escapee("static", lambda: None)
    register_escapee("tmp_escapee", chase_escape.policies.escapees.StaticEscapee)
    with pytest.raises(ValueError, match="already registered; pass overwrite=True"):
        register_escapee("tmp_escapee", lambda: None)
    register_escapee("tmp_escapee", chase_escape.policies.escapees.FleeEscapee, overwrite=True)
    assert isinstance(make_escapee("tmp_escapee"), chase_escape.policies.escapees.FleeEscapee)
    unregister_escapee("tmp_escapee")
    register_escapee("bad_escapee", lambda: object())
    try:
        with pytest.raises(TypeError, match="lacks reset"):
            make_escapee("bad_escapee")
    finally:
        unregister_escapee("bad_escapee")


def test_module_attr_string_factory():
    register_escapee("str_flee", "chase_escape.policies.escapees:FleeEscapee")
    try:
        assert isinstance(make_escapee("str_flee"), chase_escape.policies.escapees.FleeEscapee)
    finally:
        unregister_escapee("str_flee")


def test_saved_mlp_escapee_by_path(tmp_path):
    policy = MLPPolicy.random(3, 2, np.random.default_rng(0), scale=1.0, metadata={"role": "escapee"})
    path = policy.save(tmp_path / "esc.npz")
    esc = make_escapee(f"mlp:{path}")
    obs = np.array([1.0, -0.5, 0.2])
    a = policy.act(obs)
    assert esc.action_units == "normalised"  # the env's action as it is; the env scales it by its limits
    np.testing.assert_array_equal(esc.act(obs, {}), a)
    ev = evaluate({"chaser": "unicycle", "scenario": "learned", "max_steps": 20}, "pursuit", f"mlp:{path}", 1)
    assert ev.episodes[0].length == 20


def _still_chaser(obs):
    return np.array([-1.0, 0.0])


def test_flee_runs_away_from_a_still_chaser():
    ev = evaluate({"chaser": "unicycle", "scenario": "learned"}, _still_chaser, "flee", episodes=2)
    assert all(e.returns["escapee_0"] > 3.0 for e in ev.episodes)  # 8 m of running, mostly away


def test_sidestep_flees_far_and_breaks_at_right_angles_to_the_chaser_close_by():
    sidestep, flee = make_escapee("sidestep"), make_escapee("flee")
    far = np.array([-3.0, 1.0, 0.0], np.float32)  # the chaser's pose in the dot-bot's frame
    assert sidestep.act(far, {}) == flee.act(far, {})
    # 1 m behind, heading at the dot-bot, which is on its line: it breaks to the left (+pi/2)
    assert sidestep.act(np.array([-1.0, 0.0, 0.0], np.float32), {}) == (2.0, 2.0)
    # the dot-bot is right of the chaser's line of travel: it breaks right
    assert sidestep.act(np.array([-1.0, 0.5, 0.0], np.float32), {}) == (2.0, -2.0)
    # the chaser passing 1 m to its right, heading +x: it runs off to the left, at right angles to it
    assert sidestep.act(np.array([0.0, -1.0, 0.0], np.float32), {}) == (2.0, 2.0)
    sidestep_slow = make_escapee("sidestep", gain=0.5)
    v, w = sidestep_slow.act(np.array([0.0, -1.0, 0.5], np.float32), {})  # heading 0.5: target 0.5 + pi/2
    assert (v, w) == (2.0, pytest.approx(0.5 * (float(np.float32(0.5)) + np.pi / 2)))


def test_weave_switches_its_offset_every_period():
    weave = make_escapee("weave", period_steps=3, angle=0.25, gain=1.0)
    weave.reset(np.random.default_rng(0))
    behind = np.array([-2.0, 0.0, 0.0], np.float32)  # straight away is straight ahead
    turns = [weave.act(behind, {})[1] for _ in range(7)]
    assert turns == pytest.approx([0.25, 0.25, 0.25, -0.25, -0.25, -0.25, 0.25])


def test_flee_on_a_batch_is_its_act_bit_for_bit():
    flee = make_escapee("flee")
    obs = np.random.default_rng(0).normal(0.0, 3.0, (500, 3)).astype(np.float32)
    assert np.array_equal(flee.act_batch(obs), np.array([flee.act(o, {}) for o in obs]))
