"""The one policy contract (chase_escape.policies.actors): both roles, both escapee units, the chaser registry."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import chase_escape
from chase_escape import MLPPolicy, evaluate, list_chasers, make_chaser, register_chaser, rollout, unregister_chaser
from chase_escape.policies.escapees import MLPEscapee
from chase_escape.robots import DotBotConfig
from chase_escape.runtime.executors import ProcessExecutor
from chase_escape.runtime.rollouts import play

CLI = [sys.executable, "-m", "chase_escape_baselines.cli"]  # the chase-escape command


class NormalisedDodge:
    """An escapee that speaks the contract's units: the env's action in [-1, 1]^2."""

    action_units = "normalised"

    def reset(self, rng):
        pass

    def act(self, observation, info):
        return np.array([0.5, -0.25])


class TwistDodge:
    """The same intent in m/s and rad/s (the escapee default units)."""

    def reset(self, rng):
        pass

    def act(self, observation, info):
        return 2.0, 0.5


class InfoSteerer:
    """A chaser that steers by the world poses in ``info`` (which the contract passes to both roles)."""

    stateful = False

    def reset(self, rng):
        self.steps = 0

    def act(self, observation, info):
        cx, cy, cyaw = info["chaser_pose"]
        ex, ey, _ = info["escapee_pose"]
        bearing = np.arctan2(ey - cy, ex - cx) - cyaw
        return np.array([1.0, np.clip(2.0 * np.arctan2(np.sin(bearing), np.cos(bearing)), -1, 1)])


class Counter:
    """A stateful chaser: counts its steps since reset."""

    def reset(self, rng):
        self.steps = 0

    def act(self, observation, info):
        self.steps += 1
        return np.zeros(2)


def _escapee_actions(env, escapee, steps=3):
    out = []
    for k, tr in enumerate(play(env, "pursuit", escapee, seed=0)):
        out.append(tr.actions["escapee_0"])
        if k + 1 == steps:
            break
    return np.array(out)


def test_a_normalised_escapee_is_the_env_action_and_a_twist_one_is_scaled_by_the_env_limits():
    limits = DotBotConfig(max_speed=4.0, max_turn_rate=1.0)
    env = chase_escape.parallel_env(chaser="unicycle", scenario="learned", max_steps=20, escapee=limits)
    np.testing.assert_array_equal(_escapee_actions(env, NormalisedDodge()), [[0.5, -0.25]] * 3)
    np.testing.assert_array_equal(_escapee_actions(env, TwistDodge()), [[0.5, 0.5]] * 3)  # 2/4, 0.5/1


def test_a_learned_escapee_uses_the_env_limits_not_the_default_dotbot():
    mlp = MLPPolicy.random(3, 2, np.random.default_rng(0), 0.5)
    env = chase_escape.parallel_env(chaser="unicycle", scenario="learned", max_steps=5,
                                    escapee=DotBotConfig(max_speed=3.0))  # fmt: skip
    obs, _ = env.reset(seed=0)
    first = _escapee_actions(env, MLPEscapee(mlp), steps=1)[0]
    np.testing.assert_array_equal(first, mlp.act(obs["escapee_0"]))  # unscaled: the env maps it to 3 m/s
    env.reset(seed=0)
    env.step({"chaser_0": np.zeros(2), "escapee_0": np.array([1.0, 0.0])})
    assert env.escapee.pose.x != 0.0 or env.escapee.pose.y != 0.0


def test_batched_and_single_env_agree_for_both_escapee_units():
    kw = {"chaser": "unicycle", "scenario": "learned", "max_steps": 300}
    for escapee in (NormalisedDodge(), TwistDodge()):
        a = evaluate(kw, "pursuit", escapee, episodes=4, batched=True)
        b = evaluate(kw, "pursuit", escapee, episodes=4, batched=False)
        for x, y in zip(a.episodes, b.episodes):  # equal to 1e-9, as every batched episode (docs/batched.md)
            assert x.returns["escapee_0"] == pytest.approx(y.returns["escapee_0"], abs=1e-9)
            assert x.returns["chaser_0"] == pytest.approx(y.returns["chaser_0"], abs=1e-9)
            assert x.catches == y.catches and x.length == y.length


def test_a_chaser_policy_reads_info_and_catches():
    env = chase_escape.parallel_env(chaser="unicycle", scenario="cone", max_steps=1000)
    ep = rollout(env, InfoSteerer(), seed=0)
    assert ep.catches >= 3  # 3 m/s at the target's bearing: a catch every ~1 s
    pursuit = rollout(env, "pursuit", seed=0)
    assert abs(ep.catches - pursuit.catches) <= 1  # pure pursuit's law, from the world poses (float64)


def test_registered_chaser_names_resolve_everywhere_and_on_the_pool():
    register_chaser("info_steerer", InfoSteerer)
    try:
        assert "info_steerer" in list_chasers() and {"pursuit", "stand"} <= set(list_chasers())
        assert isinstance(make_chaser("info_steerer"), InfoSteerer)
        kw = {"chaser": "unicycle", "scenario": "cone", "max_steps": 300}
        serial = evaluate(kw, "info_steerer", episodes=2, batched=False)
        with ProcessExecutor(workers=1) as pool:  # spawned: the name is resolved here, the object travels
            pooled = evaluate(kw, "info_steerer", episodes=2, executor=pool, batched=False)
        assert [e.returns for e in serial.episodes] == [e.returns for e in pooled.episodes]
        with pytest.raises(ValueError, match="built in"):
            register_chaser("pursuit", InfoSteerer)
    finally:
        unregister_chaser("info_steerer")
    with pytest.raises(ValueError, match=r"unknown chaser 'info_steerer'; known: \['pursuit', 'stand'\]"):
        make_chaser("info_steerer")
    register_chaser("broken", lambda: 42)
    try:
        with pytest.raises(TypeError, match="chaser 'broken': its factory returned 42"):
            make_chaser("broken")
    finally:
        unregister_chaser("broken")


@pytest.mark.slow
def test_chasers_listed_from_the_cli(tmp_path):
    (tmp_path / "ce_chaser_plugin.py").write_text(
        "from chase_escape import FunctionPolicy, register_chaser\n"
        "register_chaser('full_ahead', lambda: FunctionPolicy(lambda obs: [1.0, 0.0], 'full_ahead'))\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    listed = subprocess.run([*CLI, "chasers", "--import", "ce_chaser_plugin"],
                            env=env, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.split() == ["full_ahead", "pursuit", "stand", "mlp:<path>"]
    out = subprocess.run([*CLI, "eval", "--chaser", "unicycle", "--chaser-policy",
                          "full_ahead", "--episodes", "1", "--executor", "serial", "--import", "ce_chaser_plugin"],
                         env=env, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "episodes 1:" in out.stdout


def test_the_escapee_view_restarts_a_stateful_chaser_every_episode():
    counter = Counter()
    env = chase_escape.EscapeeEnv(counter, chaser="unicycle", max_steps=5)
    for _ in range(2):
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.zeros(2))
        assert counter.steps == 3


def test_no_escapee_is_the_static_one_by_name():
    env = chase_escape.parallel_env(chaser="unicycle", scenario="cone", max_steps=5)
    assert rollout(env, "pursuit", None, seed=0).escapee == "static"


class CallableWithReset:
    """A pre-contract stateful chaser: a callable with reset(rng) and no act."""

    def __init__(self):
        self.steps, self.resets = 0, 0

    def reset(self, rng):
        self.steps, self.resets = 0, self.resets + 1

    def __call__(self, obs):
        self.steps += 1
        return np.array([1.0, 0.0])


def test_a_callable_chaser_with_reset_is_still_reset_every_episode_and_stateful():
    env = chase_escape.parallel_env(chaser="unicycle", scenario="cone", max_steps=7)
    chaser = CallableWithReset()
    for _ in range(2):
        rollout(env, chaser, seed=0)
    assert (chaser.resets, chaser.steps) == (2, 7)
    with pytest.raises(ValueError, match="episode state"):
        rollout(env, chaser, seed=0, symmetry_weight=0.001)
