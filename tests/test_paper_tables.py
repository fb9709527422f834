"""The paper's evaluations: Table II's metrics on hand-made episodes (a catch, a fall, an escape by
distance, an escape by time-out, heading error and speed from known motion), Table I's
normalisation on a hand-made reward matrix, and the three table commands end to end."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from chase_escape import rollout
from chase_escape.core.geometry import Pose2D
from chase_escape.core.metrics import summarize
from chase_escape.core.scenarios import Sine, Unseen
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.robots import AgileConfig
from chase_escape.robots.world import SIM_TIMESTEP
from chase_escape_baselines.cli import main
from chase_escape_baselines.experiments import paper_tables

DT = SIM_TIMESTEP
FULL_SPEED, STAND = (lambda obs: np.array([1.0, 0.0])), (lambda obs: np.array([-1.0, 0.0]))


class _Still:
    """A target standing at ``pose`` (placed there at reset and after a catch)."""

    def __init__(self, pose: Pose2D) -> None:
        self.pose = pose

    def place(self, chaser: Pose2D) -> Pose2D:
        return self.pose

    def move(self, pose: Pose2D, dt: float) -> Pose2D:
        return pose


class _Receding(_Still):
    """A target starting at ``pose`` and running along +x at ``speed``."""

    def __init__(self, pose: Pose2D, speed: float) -> None:
        super().__init__(pose)
        self.speed = speed

    def move(self, pose: Pose2D, dt: float) -> Pose2D:
        return Pose2D(pose.x + self.speed * dt, pose.y, pose.yaw)


@dataclass(frozen=True)
class StillAt(Unseen):
    """The ``unseen`` rules (a catch ends the episode, a time-out is an escape), a still target at (x, y)."""

    x: float = 1.0
    y: float = 0.0

    def begin(self, rng, chaser_start):
        return _Still(Pose2D(self.x, self.y, 0.0))


@dataclass(frozen=True)
class RunningAway(Sine):
    """The sine test's rules (escape beyond 3 m), the target 2 m ahead running straight away."""

    def begin(self, rng, chaser_start):
        return _Receding(Pose2D(2.0, 0.0, 0.0), self.speed)


def _episode(chaser, scenario, policy, max_steps):
    env = ChaseEscapeEnv(chaser=chaser, scenario=scenario, max_steps=max_steps)
    try:
        return rollout(env, policy, "static", seed=0)
    finally:
        env.close()


def test_a_catch_its_step_distance_speed_and_heading_from_known_motion():
    # The unicycle at 3 m/s straight at a still target 1 m ahead: at step k it is 1 - 0.006 k away,
    # caught at the first k with 1 - 0.006 k <= 0.5.
    ep = _episode("unicycle", StillAt(x=1.0), FULL_SPEED, 500)
    k = math.ceil(0.5 / (3.0 * DT) - 1e-9)
    assert (ep.outcome, ep.length, ep.first_catch_step, ep.end_reason) == ("catch", k, k, f"escapee caught at step {k}")
    assert ep.mean_speed == pytest.approx(3.0)
    assert ep.mean_heading_error == pytest.approx(0.0, abs=1e-12)
    assert ep.mean_distance == pytest.approx(np.mean([1.0 - 3.0 * DT * i for i in range(1, k + 1)]), abs=1e-9)


def test_heading_error_and_an_escape_by_time_out():
    # Standing still, the target 1 m to the left: theta = pi/2 every step; not caught in time -> escape.
    ep = _episode("unicycle", StillAt(x=0.0, y=1.0), STAND, 40)
    assert (ep.outcome, ep.length, ep.escaped, ep.end_reason) == ("escape", 40, True, "time limit at step 40")
    assert ep.mean_heading_error == pytest.approx(math.pi / 2)
    assert (ep.mean_distance, ep.mean_speed) == (pytest.approx(1.0), 0.0)


def test_an_escape_by_distance():
    # Standing still, the target 2 m ahead running away at 2 m/s: gone past 3 m after 0.5 s.
    ep = _episode("unicycle", RunningAway(), STAND, 10_000)
    x, k = 2.0, 0
    while x <= 3.0:  # the target's x, accumulated as the plan moves it (d > 3 m is the rule, not d >= 3)
        x, k = x + 2.0 * DT, k + 1
    assert (ep.outcome, ep.length, ep.escaped) == ("escape", k, True)
    assert ep.end_reason == f"escapee escaped at step {k}"


def test_a_fall_of_the_agile_chaser_at_the_first_step_over_the_lateral_limit():
    cfg = AgileConfig()
    hard_turn = lambda obs: np.array([1.0, 1.0])  # noqa: E731
    ep = _episode(cfg, StillAt(x=30.0), hard_turn, 2000)
    v = w = 0.0  # the rule, stepped by hand: twist toward (2.5, 2.3) under the acceleration bounds
    k = 0
    while abs(v * w) <= cfg.tip_lateral_accel:
        v = min(v + cfg.max_accel * DT, cfg.max_speed)
        w = min(w + cfg.max_turn_accel * DT, cfg.max_turn_rate)
        k += 1
    assert (ep.outcome, ep.fall_step, ep.length) == ("fall", k, k)
    assert ep.end_reason == f"chaser fell at step {k}"


def test_table_ii_rates_classify_each_episode_by_what_came_first():
    catch = _episode("unicycle", StillAt(x=1.0), FULL_SPEED, 500)
    timeout = _episode("unicycle", StillAt(x=0.0, y=1.0), STAND, 40)
    fall = _episode(AgileConfig(), StillAt(x=30.0), lambda obs: np.array([1.0, 1.0]), 2000)
    s = summarize([catch, timeout, fall, catch])
    assert (s["catch_rate"], s["fall_rate"], s["escape_rate"]) == (50.0, 25.0, 25.0)
    assert s["mean_speed"] == pytest.approx((2 * catch.mean_speed + timeout.mean_speed + fall.mean_speed) / 4)


def test_table_i_normalisation_on_a_hand_made_reward_matrix():
    raw = {
        "pi_cone": {"Cone": 2.0, "Circular": 1.0, "Zigzag": 3.0, "Adversary": 0.5},
        "pi_adversary": {"Cone": 3.0, "Circular": 2.0, "Zigzag": 1.5, "Adversary": 2.0},
        "pursuit": {"Cone": 1.0, "Circular": 4.0, "Zigzag": -3.0, "Adversary": 1.0},
    }
    diagonal = {"Cone": "pi_cone", "Circular": "pi_circular", "Zigzag": "pi_cone", "Adversary": "pi_adversary"}
    out = paper_tables.normalise(raw, diagonal)
    # Circular's own row is missing: left out, named
    assert out["unnormalised"] == ["Circular"]
    assert out["normalised"]["pi_adversary"] == {"Cone": 1.5, "Zigzag": 0.5, "Adversary": 1.0}
    assert out["normalised"]["pursuit"] == {"Cone": 0.5, "Zigzag": -1.0, "Adversary": 0.5}
    assert out["average"]["pi_cone"] == pytest.approx((1.0 + 1.0 + 0.25) / 3)
    # a non-positive diagonal entry would flip the column's order: not normalised
    raw["pi_cone"]["Zigzag"] = -1.0
    assert "Zigzag" in paper_tables.normalise(raw, diagonal)["unnormalised"]
    assert paper_tables.default_diagonal(["pi_cone", "Adversary", "pursuit"]) == {"Cone": "pi_cone",
                                                                                  "Adversary": "Adversary"}  # fmt: skip


def _committed_rows(root: Path) -> list[str]:
    return [f"--policy=pi_{r}={root / r / 'chaser.npz'}" for r in ("cone", "adversary")] + ["--policy=pursuit"]


AGILE = Path(__file__).resolve().parents[1] / "docs" / "results" / "agile_reproduction"


@pytest.mark.slow
def test_the_three_table_commands_on_committed_policies(tmp_path, capsys):
    rows = _committed_rows(AGILE)
    common = ["--episodes", "4", "--executor", "serial"]
    assert main(["cross-eval", *rows, "--adversaries", str(AGILE / "adversary" / "ensemble"), *common,
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "| pi_adversary |" in text and "| pursuit |" in text and "Average" in text
    table = json.loads((tmp_path / "cross_eval.json").read_text())
    assert table["normalised"]["pi_cone"]["Cone"] == pytest.approx(1.0)  # its own column's diagonal
    assert table["normalised"]["pi_adversary"]["Adversary"] == pytest.approx(1.0)
    assert main(["sine", *rows, *common, "--plot-seeds", "0", "--out", str(tmp_path)]) == 0
    sine = json.loads((tmp_path / "sine.json").read_text())
    assert set(sine["rows"]) == {"pi_cone", "pi_adversary", "pursuit"}
    assert all(r["episodes"] == 4 for r in sine["rows"].values()) and (tmp_path / "sine_trajectories.png").exists()
    assert main(["unseen", *rows, "--escapees", str(AGILE / "adversary" / "heldout"), *common,
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    unseen = json.loads((tmp_path / "unseen.json").read_text())
    assert len(unseen["escapees"]) == 8 and unseen["scenario"] == "unseen"  # 4 held out per generation, 2 generations


def test_the_sine_command_runs_the_curves_at_another_target_speed(tmp_path):
    from chase_escape_baselines.experiments import study

    common = ["sine", "--policy", "pursuit", "--robot", "agile", "--episodes", "2", "--executor", "serial",
              "--plot-seeds"]  # fmt: skip
    assert main([*common, "--target-speed", str(study.FAST_SINE.speed), "--out", str(tmp_path / "fast")]) == 0
    assert main([*common, "--out", str(tmp_path / "paper")]) == 0
    fast = json.loads((tmp_path / "fast" / "sine.json").read_text())
    paper = json.loads((tmp_path / "paper" / "sine.json").read_text())
    assert fast["target_speed"] == 2.3 and "target_speed" not in paper
    assert "targets at 2.3 m/s" in (tmp_path / "fast" / "sine.md").read_text()
    from chase_escape import evaluate

    kwargs = paper_tables.chaser_entry("pursuit").env_kwargs("sine", "agile")
    by_hand = evaluate({**kwargs, "scenario": Sine(speed=2.3)}, "pursuit", None, 2, paper_tables.SINE_SEED)
    assert fast["rows"]["pursuit"] == by_hand.summary
    assert fast["rows"]["pursuit"] != paper["rows"]["pursuit"]  # the faster targets change the episodes


def test_the_sine_command_refuses_a_target_speed_that_is_not_a_speed(tmp_path, capsys):
    for bad in ("0", "-1", "nan", "fast"):
        with pytest.raises(SystemExit) as stop:
            main(["sine", "--policy", "pursuit", "--robot", "agile", "--target-speed", bad, "--out", str(tmp_path)])
        assert stop.value.code == 2
        assert "--target-speed: expected a number > 0" in capsys.readouterr().err
    with pytest.raises(ValueError, match="only the sine test takes a target speed"):
        paper_tables.table_ii([paper_tables.chaser_entry("pursuit")], "unseen", ["flee"], 1, None, "agile", 0, "",
                              target_speed=2.3)  # fmt: skip


def test_table_commands_report_bad_input_in_one_line(tmp_path, capsys):
    assert main(["sine", "--policy", f"x={tmp_path / 'missing.npz'}", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "chase-escape: error: chaser 'x=" in err and "missing.npz" in err
    assert main(["unseen", "--policy", "pursuit", "--escapees", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "expected .npz policies in this folder" in capsys.readouterr().err
    assert main(["sine", "--policy", "pursuit", "--out", str(tmp_path)]) == 2  # pursuit names no robot
    assert "--robot" in capsys.readouterr().err
    # scripted pursuit commands a speed and a turn: refused on the Laikago before any episode runs
    assert main(["sine", "--policy", "pursuit", "--robot", "laikago", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "chaser 'pursuit'" in err and "laikago has no scripted controller" in err


def test_reproduce_adds_scripted_pursuit_only_where_the_robot_takes_its_commands():
    from chase_escape_baselines.experiments import reproduce

    laikago = [c.label for c in reproduce.chaser_rows(AGILE.parent / "laikago_reproduction", "laikago")]
    assert "pi_cone" in laikago and "pursuit" not in laikago  # the committed rows, no scripted one
    agile = [c.label for c in reproduce.chaser_rows(AGILE, "agile")]
    assert agile[-1] == "pursuit" and "pi_adversary" in agile


@pytest.mark.slow
def test_reproduce_trains_every_row_then_writes_the_tables_and_a_second_call_retrains_nothing(tmp_path):
    from chase_escape_baselines.experiments import reproduce

    tiny = ["chase_iterations=1,1,1", "escape_iterations=1", "chaser_popsize=4", "escapee_popsize=4",
            "chase_rollouts=1", "escapees_per_generation=2", "heldout_per_generation=1", "max_steps=100",
            "eval_episodes=2", "executor=serial"]  # fmt: skip
    text = reproduce.reproduce(tmp_path, "agile", episodes=2, overrides=tiny)
    status = json.loads((tmp_path / "reproduce.json").read_text())
    assert set(status["runs"]) == {"cone", "circular", "zigzag", "single", "adversary", "maddpg", "matd3"}
    assert all(r["finished"] for r in status["runs"].values())
    # the actor-critic rows trained for pi_adversary's wall-clock, no longer (one episode of slack)
    budget = status["runs"]["adversary"]["wall_clock_s"]
    assert all(status["runs"][r]["wall_clock_s"] >= budget for r in ("maddpg", "matd3"))
    for row in ("pi_cone", "pi_circular", "pi_zigzag", "pi_single", "pi_adversary", "pi_maddpg", "pi_matd3", "pursuit"):
        assert f"| {row} |" in text
    tables = json.loads((tmp_path / "tables" / "cross_eval.json").read_text())
    assert tables["diagonal"] == {"Cone": "pi_cone", "Circular": "pi_circular", "Zigzag": "pi_zigzag",
                                  "Adversary": "pi_adversary"}  # fmt: skip
    assert (tmp_path / "tables" / "sine_trajectories.png").exists()

    def checkpoint_times():
        return {p: p.stat().st_mtime_ns for p in tmp_path.glob("*/checkpoint.npz")}

    # the later calls go through train_all, reproduce's training half (the tables would only be
    # recomputed from the same chasers; above they ran once)
    before = checkpoint_times()
    reproduce.train_all(tmp_path, "agile", overrides=tiny)
    assert checkpoint_times() == before
    assert json.loads((tmp_path / "reproduce.json").read_text())["runs"] == status["runs"]
    # another config would mix budgets in one folder: refused, naming the field, before any training
    with pytest.raises(ValueError, match="max_steps: 100 there, 120 now"):
        reproduce.train_all(tmp_path, "agile", overrides=[*tiny, "max_steps=120"])
    # where the episodes run is not part of the budget
    reproduce.train_all(tmp_path, "agile", overrides=[*tiny[:-1], "executor=pool", "workers=1"])
    assert checkpoint_times() == before


@pytest.mark.slow
def test_reproduce_trains_only_the_rows_asked_for_and_refuses_rows_the_tables_cannot_test(tmp_path, capsys):
    tiny = ["chase_iterations=1,1,1", "escape_iterations=1", "chaser_popsize=4", "escapee_popsize=4",
            "chase_rollouts=1", "escapees_per_generation=2", "heldout_per_generation=1", "max_steps=100",
            "eval_episodes=2", "executor=serial"]  # fmt: skip
    sets = [f"--set={item}" for item in tiny]
    common = ["reproduce", "--robot", "agile", "--episodes", "2", "--out", str(tmp_path), *sets]
    assert main([*common, "--rows", "cone"]) == 2  # no pi_adversary to test it against
    assert "add 'adversary' to ['cone']" in capsys.readouterr().err and not (tmp_path / "cone").exists()
    assert main([*common, "--rows", "adversary,cone"]) == 0
    status = json.loads((tmp_path / "reproduce.json").read_text())
    assert set(status["runs"]) == {"adversary", "cone"} and all(r["finished"] for r in status["runs"].values())
    sine = json.loads((tmp_path / "tables" / "sine.json").read_text())
    assert set(sine["rows"]) == {"pi_adversary", "pi_cone", "pursuit"}
    # with pi_adversary trained in the folder, another row alone is trained and tabled beside it
    assert main([*common, "--rows", "circular"]) == 0
    assert set(json.loads((tmp_path / "reproduce.json").read_text())["runs"]) == {"adversary", "cone", "circular"}
    assert "pi_circular" in json.loads((tmp_path / "tables" / "sine.json").read_text())["rows"]
    assert main([*common, "--rows", "dance"]) == 2
    assert "rows: expected some of" in capsys.readouterr().err


def test_a_table_row_runs_the_laikago_its_policy_was_trained_on(tmp_path):
    from chase_escape.policies.mlp import MLPPolicy
    from chase_escape.robots import LaikagoConfig

    meta = {"robot": "laikago", "role": "chaser", "action_repeat": 4}
    MLPPolicy(27, 12, metadata={**meta, "action_scale": 0.8}).save(tmp_path / "wide.npz")
    MLPPolicy(27, 12, metadata=meta).save(tmp_path / "old.npz")  # saved before the option: no action_scale
    wide = paper_tables.chaser_entry(f"wide={tmp_path / 'wide.npz'}")
    old = paper_tables.chaser_entry(str(tmp_path / "old.npz"))
    assert wide.env_kwargs("sine", "laikago") == {"chaser": LaikagoConfig(action_scale=0.8), "scenario": "sine",
                                                  "action_repeat": 4, "max_steps": 2500}  # fmt: skip
    assert old.env_kwargs("sine", "laikago")["chaser"] == "laikago"
