"""The agile kinematic chaser: its acceleration bounds and tip-over rule exactly, and its batched
episodes equal to the single env's (falls, fall terms and both modes included)."""

from __future__ import annotations

import numpy as np
import pytest
from test_batched import _assert_same

from chase_escape import MLPPolicy, rollout
from chase_escape.core.scenarios import SCENARIOS
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.robots import AgileConfig, chaser_dims
from chase_escape.robots.world import SIM_TIMESTEP
from chase_escape.runtime.batched_rollout import rollout_batch

CFG = AgileConfig(max_speed=2.5, max_accel=4.0, max_turn_rate=2.5, max_turn_accel=12.0, tip_lateral_accel=3.0)


def _agile_env(**kw) -> ChaseEscapeEnv:
    return ChaseEscapeEnv(chaser=CFG, scenario="cone", **kw)


def test_speed_and_turn_rate_change_at_most_by_their_acceleration_bounds():
    env = _agile_env(max_steps=400)
    env.reset(seed=0)
    robot = env.game.chaser
    dt = SIM_TIMESTEP
    v, w = [], []
    for action in [(1.0, 0.0)] * 50 + [(-1.0, 0.3)] * 50:  # full speed, then brake while turning
        env.step({"chaser_0": np.array(action), "escapee_0": np.zeros(2)})
        v.append(robot.v)
        w.append(robot.omega)
    dv, dw = np.abs(np.diff([0.0, *v])), np.abs(np.diff([0.0, *w]))
    assert dv.max() <= CFG.max_accel * dt + 1e-12 and dw.max() <= CFG.max_turn_accel * dt + 1e-12
    # the bound is reached exactly while the command is far: v rises by max_accel dt per step
    assert v[9] == pytest.approx(10 * CFG.max_accel * dt, abs=1e-12)
    # the turn rate settles on its command 0.3 * max_turn_rate and stays there
    assert w[-1] == pytest.approx(0.3 * CFG.max_turn_rate, abs=1e-12)
    assert not robot.fallen()
    env.close()


@pytest.mark.parametrize("margin", [-1e-9, 0.0, 1e-9])
def test_tip_over_strictly_above_the_lateral_limit_and_never_below(margin):
    env = _agile_env(max_steps=50)
    env.reset(seed=0)
    robot = env.game.chaser
    # a twist with v * omega exactly at the limit (+ margin), then a command that holds it
    robot.v, robot.omega = 1.5, CFG.tip_lateral_accel / 1.5 + margin / 1.5
    command = np.array([robot.v / CFG.max_speed * 2 - 1, robot.omega / CFG.max_turn_rate])
    _, rewards, terms, truncs, infos = env.step({"chaser_0": command, "escapee_0": np.zeros(2)})
    tipped = 1.5 * (CFG.tip_lateral_accel / 1.5 + margin / 1.5) > CFG.tip_lateral_accel
    assert infos["chaser_0"]["fell"] is tipped and terms["chaser_0"] is tipped
    if tipped:  # down and still: no speed, no turn
        assert (robot.v, robot.omega) == (0.0, 0.0)
    env.close()


def test_a_fall_ends_the_episode_in_chase_mode_and_the_chaser_stays_down_in_escape_mode():
    fast_turn = np.array([1.0, 1.0])  # full speed, full turn: |v omega| passes the limit on the way
    env = _agile_env(max_steps=300, mode="escape", fall_penalty=2.0)
    env.reset(seed=0)
    fells, poses, falls_paid = [], [], 0.0
    for _ in range(300):
        _, rewards, terms, truncs, infos = env.step({"chaser_0": fast_turn, "escapee_0": np.zeros(2)})
        fells.append(infos["chaser_0"]["fell"])
        poses.append(infos["chaser_0"]["chaser_pose"])
        falls_paid += infos["chaser_0"]["reward_fall"]
        if terms["chaser_0"] or truncs["chaser_0"]:
            break
    first = fells.index(True)
    assert all(fells[first:]) and len(fells) == 300  # escape mode: the episode runs to the limit
    assert falls_paid == -2.0  # the fall term once
    assert len(set(poses[first:])) == 1 and poses[first - 1] != poses[first - 2]  # down, it no longer moves
    env.close()
    chase = _agile_env(max_steps=300)
    chase.reset(seed=0)
    steps = 0
    while not chase.end_reason:
        chase.step({"chaser_0": fast_turn, "escapee_0": np.zeros(2)})
        steps += 1
    assert steps == first + 1 and chase.end_reason.startswith("chaser fell")
    chase.close()


def test_the_agile_chaser_observes_and_acts_as_the_unicycle():
    assert chaser_dims("agile") == chaser_dims("unicycle") == (5, 2)
    with pytest.raises(ValueError, match="tip_lateral_accel"):
        AgileConfig(tip_lateral_accel=0.0)


# ``straight``, ``turn``: ``cone``'s code paths (tests/test_batched.py)
@pytest.mark.parametrize(
    ("scenario", "mode"),
    [*((s, "chase") for s in sorted(set(SCENARIOS) - {"straight", "turn"})), ("cone", "escape"), ("learned", "escape")],
)
def test_agile_batch_equals_single_env_with_falls(scenario, mode):
    rng = np.random.default_rng(3)
    kw = {"chaser": CFG, "scenario": scenario, "mode": mode, "max_steps": 800, "fall_penalty": 1.0,
          "fall_time_penalty": 2.0, "action_repeat": 2}  # fmt: skip
    chasers = [MLPPolicy.random(5, 2, rng, 1.0) if i % 3 else "pursuit" for i in range(9)]
    escapees = ["flee" if i % 2 else None for i in range(9)]
    seeds = list(range(9))
    env = ChaseEscapeEnv(**kw)
    single = [rollout(env, c, e, s) for c, e, s in zip(chasers, escapees, seeds)]
    batch = rollout_batch(kw, chasers, escapees, seeds)
    _assert_same(single, batch)
    assert any(e.fall_step is not None for e in single) and any(e.fall_step is None for e in single)
    if mode == "chase":
        assert all(e.length == e.fall_step for e in single if e.fall_step is not None)
    env.close()
