"""The learning-speed options, each exactly: observation normalisation, mirrored sampling, the CMA
mean's learning rate, action repeat, the Laikago's action scale, the episode-length curriculum, the
gait prior (PMTG), and exact resume with all of them."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
import shutil

import numpy as np
import pytest

from chase_escape import MLPPolicy, rollout
from chase_escape.core.records import CHASER, ESCAPEE
from chase_escape.policies.gaits import FootTrotGenerator, GaitPolicy, TrotGenerator, load_policy
from chase_escape.policies.normalisation import RunningMeanStd
from chase_escape.robots.laikago import REFERENCE_POSE
from chase_escape.robots.laikago_kinematics import joint_angles, toe_positions
from chase_escape.runtime.rollouts import play
from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.cmaes.cma import CMAES
from chase_escape_baselines.cmaes.config import CMAESConfig
from chase_escape_baselines.cmaes.presets import preset
from chase_escape_baselines.cmaes.trainer import pfsp_weights


# --- observation normalisation ------------------------------------------------------------------
def test_running_mean_std_merges_batches_exactly():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, (n, 4)) for n in (1, 7, 50, 3)]
    for b in batches:
        b[:, 3] = 5.0  # a constant input keeps std 1, as in ARS
    rms = RunningMeanStd(4)
    for b in batches:
        rms.update(len(b), b.sum(axis=0), (b * b).sum(axis=0))
    every = np.concatenate(batches)
    assert rms.count == len(every)
    np.testing.assert_allclose(rms.mean, every.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(rms.var[:3], every.var(axis=0)[:3], rtol=1e-9)
    np.testing.assert_allclose(rms.std[:3], every.std(axis=0)[:3], rtol=1e-9)
    assert rms.std[3] == 1.0


def test_normalised_policy_acts_on_standardised_inputs_and_saves_its_statistics(tmp_path):
    rng = np.random.default_rng(1)
    plain = MLPPolicy.random(5, 2, rng, scale=0.5)
    mean, std = rng.normal(size=5), rng.uniform(0.5, 2.0, 5)
    normed = MLPPolicy(5, 2, params=plain.get_params(), obs_mean=mean, obs_std=std)
    obs = rng.normal(size=(6, 5))
    np.testing.assert_array_equal(normed.act(obs), plain.act((obs - mean) / std))
    loaded = MLPPolicy.load(normed.save(tmp_path / "p.npz"))
    np.testing.assert_array_equal(loaded.act(obs), normed.act(obs))
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(normed)).act(obs), normed.act(obs))
    with pytest.raises(ValueError, match="shape"):
        normed.set_normalizer(np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="positive"):
        normed.set_normalizer(np.zeros(5), np.zeros(5))


def test_rollout_sums_the_observations_the_chaser_acted_on(make_env):
    env = make_env(chaser="unicycle", scenario="cone", max_steps=40)
    chaser = MLPPolicy.random(5, 2, np.random.default_rng(2), scale=0.5)
    seen = [tr.obs[CHASER].astype(np.float64) for tr in play(env, chaser, None, seed=4)]
    count, total, total_sq = rollout(env, chaser, None, seed=4, obs_stats=True).obs_stats
    assert count == len(seen) == 40
    np.testing.assert_allclose(total, np.sum(seen, axis=0), rtol=1e-12)
    np.testing.assert_allclose(total_sq, np.sum(np.square(seen), axis=0), rtol=1e-12)
    assert rollout(env, chaser, None, seed=4).obs_stats is None


# --- CMA-ES options -----------------------------------------------------------------------------
def test_mirrored_sampling_draws_antithetic_pairs_every_iteration():
    es = CMAES(np.full(6, 0.3), 0.2, 8, seed=0, mirrored=True)
    rng = np.random.default_rng(0)
    for _ in range(4):
        mean = es.mean
        x = es.ask()
        np.testing.assert_allclose(x[0::2] + x[1::2], np.tile(2 * mean, (4, 1)), atol=1e-12)
        es.tell(rng.normal(size=8))
    plain = CMAES(np.zeros(6), 0.2, 8, seed=0).ask()
    assert not np.allclose(plain[0::2] + plain[1::2], 0.0)


def test_mean_learning_rate_scales_the_mean_step():
    steps = {}
    for lr in (1.0, 0.5):
        es = CMAES(np.zeros(4), 0.3, 10, seed=5, mean_lr=lr)
        x = es.ask()
        es.tell(-np.sum((x - 1.0) ** 2, axis=1))
        steps[lr] = es.mean
    np.testing.assert_allclose(steps[0.5], 0.5 * steps[1.0], rtol=1e-12)


# --- the episode-length curriculum ----------------------------------------------------------------
def test_curriculum_ramps_the_episode_length_linearly_then_holds_max_steps():
    cfg = CMAESConfig(max_steps=750, curriculum_iterations=100, curriculum_start_steps=250)
    assert [cfg.chase_episode_steps(i) for i in (0, 1, 50, 99, 100, 5000)] == [250, 255, 500, 745, 750, 750]
    assert CMAESConfig(max_steps=750).chase_episode_steps(0) == 750  # off by default: the paper's


def test_curriculum_clock_runs_over_every_chase_stage(tmp_path):
    # smoke: 2 generations of 3 chase iterations with an escape stage between; the ramp spans 5 of them
    cfg = preset("smoke", curriculum_iterations=5, curriculum_start_steps=50)
    trainer = make_algorithm("cmaes-adversarial", cfg, tmp_path / "run")
    assert trainer.train() is True
    chase = [r for r in trainer.state.log if r["kind"] == "chase"]
    assert [r["episode_steps"] for r in chase] == [50, 80, 110, 140, 170, 200]
    # every training episode is cut at the ramp's length (the unicycle never falls; smoke catches nothing)
    episodes = cfg.chaser_popsize * cfg.chase_rollouts
    assert [r["steps"] for r in chase[:3]] == [episodes * n for n in (50, 80, 110)]


def test_new_config_fields_are_checked_before_any_folder_exists(tmp_path):
    cases = {"policy=tree": "policy", "policy=gait": "drives the Laikago", "mean_lr=0": "mean_lr",
             "mirrored=true,chaser_popsize=7": "even population", "action_repeat=0": "action_repeat",
             "warm_sigma0=-1": "warm_sigma0", "curriculum_iterations=-1": "curriculum_iterations",
             "curriculum_iterations=10,curriculum_start_steps=0": "curriculum_start_steps",
             "curriculum_iterations=10,curriculum_start_steps=200": "curriculum_start_steps",
             "ensemble_sampling=league": "ensemble_sampling: expected one of"}  # fmt: skip
    for assignment, message in cases.items():
        with pytest.raises(ValueError, match=message):
            preset("smoke").override(assignment.split(","))
    with pytest.raises(ValueError, match="symmetry_weight"):
        CMAESConfig(policy="gait", symmetry_weight=0.1)


# --- the warm-started generations' step size ----------------------------------------------------
@pytest.mark.parametrize("warm_sigma0, expected", [(0.0, 0.1), (0.01, 0.01)])
def test_later_generations_restart_cma_at_warm_sigma0(tmp_path, warm_sigma0, expected):
    cfg = preset("smoke", warm_sigma0=warm_sigma0, sigma0=0.1)
    trainer = make_algorithm("cmaes-adversarial", cfg, tmp_path / "run")
    first_stages = cfg.chase_iterations[0] + cfg.escape_iterations
    trainer.train(max_iterations=first_stages)  # generation 1 and its escape stage, no more
    assert trainer.state.stage == 2 and trainer.state.chaser_cma is None
    gen1_sigma = [r["sigma"] for r in trainer.state.log if r["kind"] == "chase"]
    trainer.train(max_iterations=1)
    trainer.close()
    # one tell moves sigma by a bounded factor (pycma's cumulative step-size adaptation), far below 10x
    assert gen1_sigma[0] == pytest.approx(0.1, rel=0.5)
    assert trainer.state.log[-1]["sigma"] == pytest.approx(expected, rel=0.5)


# --- prioritised sampling of the ensemble --------------------------------------------------------
def test_pfsp_weighs_each_adversary_by_how_rarely_the_chaser_catches_it():
    # (1 - c)^2, floored at 0.05, normalised; never met counts as never caught
    expected = np.array([1.0, 1.0, 0.25, 0.05, 0.05]) / 2.35
    np.testing.assert_allclose(pfsp_weights([None, 0.0, 0.5, 0.9, 1.0]), expected)


def test_pfsp_samples_the_learned_stage_by_catch_rate_and_leaves_generation_1_as_the_paper_does(tmp_path):
    uniform, pfsp = preset("smoke"), preset("smoke", ensemble_sampling="pfsp", chase_rollouts=6)
    first = uniform.chase_iterations[0]
    runs = {}
    for name, cfg in (("uniform", dataclasses.replace(uniform, chase_rollouts=6)), ("pfsp", pfsp)):
        trainer = make_algorithm("cmaes-adversarial", cfg, tmp_path / name)
        trainer.train(max_iterations=first + cfg.escape_iterations)  # generation 1 and its escape stage
        runs[name] = trainer
    strip = ("seconds", "cma_seconds", "eval_seconds", "charts/SPS", "total_seconds")
    logs = [[{k: v for k, v in r.items() if k not in strip} for r in t.state.log] for t in runs.values()]
    assert logs[0] == logs[1]  # a still target: the same draws, the same run
    trainer = runs["pfsp"]
    names = [a.name for a in trainer.state.ensemble]
    assert names == ["static", "gen1_escapee0"] or names == ["static", "gen1_escapee1"], names
    trainer.state.opponent_catch = {"static": 1.0}  # as if the chaser caught pi_a^0 every time
    trainer.train(max_iterations=1)
    row = trainer.state.log[-1]
    assert row["generation"] == 2 and row["pfsp_weights"] == pytest.approx([0.05 / 1.05, 1.0 / 1.05])
    met = trainer.state.opponent_catch
    assert names[1] in met or met["static"] != 1.0  # what it met was measured again
    assert all(0.0 <= c <= 1.0 for c in met.values())
    for t in runs.values():
        t.close()


# --- action repeat -------------------------------------------------------------------------------
def test_action_repeat_holds_the_command_for_its_simulation_steps(make_env):
    action = np.random.default_rng(3).uniform(-1, 1, 12)
    held = make_env(chaser="laikago", scenario="static_zigzag", action_repeat=3)
    fine = make_env(chaser="laikago", scenario="static_zigzag", action_repeat=1)
    held.reset(seed=0)
    fine.reset(seed=0)
    for _ in range(4):
        obs_held, *_ = held.step({CHASER: action, ESCAPEE: np.zeros(2)})
        for _ in range(3):
            obs_fine, *_ = fine.step({CHASER: action, ESCAPEE: np.zeros(2)})
    np.testing.assert_array_equal(obs_held[CHASER], obs_fine[CHASER])
    np.testing.assert_array_equal(held.state()[:-1], fine.state()[:-1])  # all but the step counter


# --- the Laikago's action scale -----------------------------------------------------------------
def test_action_scale_sets_the_desired_angles_and_travels_with_the_saved_policy(tmp_path, make_env):
    from chase_escape.robots import LaikagoConfig, policy_chaser
    from chase_escape.runtime.evaluation import evaluate
    from chase_escape_baselines import cli

    assert CMAESConfig().env_kwargs("static_zigzag", "chase")["chaser"] == "laikago"  # runs from before: a name
    cfg = CMAESConfig(action_scale=0.8, generations=1, chase_iterations=(1,), chaser_popsize=2, chase_rollouts=1,
                      max_steps=5, symmetry_weight=0.0, eval_every=10, eval_episodes=1, executor="serial")  # fmt: skip
    kw = cfg.env_kwargs("static_zigzag", "chase")
    assert kw["chaser"] == LaikagoConfig(action_scale=0.8)
    a = np.linspace(-0.2, 0.2, 12)  # small enough that no joint limit clips q_des
    env = make_env(chaser=kw["chaser"], scenario="static_zigzag")
    np.testing.assert_allclose(env.chaser.desired_angles(a), REFERENCE_POSE + 0.8 * a, rtol=0, atol=1e-12)

    trainer = make_algorithm("cmaes-zigzag", cfg, tmp_path / "run")
    assert trainer.train() is True
    trainer.close()
    path = tmp_path / "run" / "chaser.npz"
    meta = load_policy(path).metadata
    assert meta["action_scale"] == 0.8 and policy_chaser("laikago", meta) == LaikagoConfig(action_scale=0.8)
    assert policy_chaser("laikago", {"robot": "laikago", "action_repeat": 4}) == "laikago"  # saved before the option
    # `chase-escape eval` drives the robot the policy was trained on, not the default one
    report = tmp_path / "eval.json"
    args = ["eval", "--chaser", "laikago", "--chaser-policy", str(path), "--scenario", "cone", "--max-steps", "40",
            "--episodes", "1", "--json", str(report)]  # fmt: skip
    assert cli.main(args) == 0
    got = json.loads(report.read_text())["episodes"][0]["returns"]["chaser_0"]
    kwargs = {"scenario": "cone", "mode": "chase", "max_steps": 40, "action_repeat": 1}
    trained = evaluate({"chaser": kw["chaser"], **kwargs}, f"mlp:{path}", ["static"], 1, 0).episodes[0]
    named = evaluate({"chaser": "laikago", **kwargs}, f"mlp:{path}", ["static"], 1, 0).episodes[0]  # as the CLI
    default = evaluate({"chaser": LaikagoConfig(), **kwargs}, f"mlp:{path}", ["static"], 1, 0).episodes[0]
    assert got == trained.returns["chaser_0"] == named.returns["chaser_0"] != default.returns["chaser_0"]

    foot = make_algorithm("cmaes-zigzag", dataclasses.replace(cfg, policy="foot-gait"), tmp_path / "foot")
    try:
        assert foot.chaser_policy().generator.action_scale == 0.8  # its joint angles in the robot's units
    finally:
        foot.close()
    with pytest.raises(ValueError, match="action_scale: applies to the laikago chaser only"):
        CMAESConfig(chaser="unicycle", action_scale=0.8)
    with pytest.raises(ValueError, match="action_scale"):
        CMAESConfig(action_scale=0.0)


# --- the gait prior -----------------------------------------------------------------------------
def test_trot_generator_at_known_phases():
    tg = TrotGenerator()
    a0 = tg.action(0.0)
    np.testing.assert_allclose(a0[1::3], [0.3, -0.3, -0.3, 0.3], atol=1e-12)  # upper legs: diagonal pairs
    np.testing.assert_allclose(a0[2::3], 0.0, atol=1e-12)
    np.testing.assert_allclose(a0[0::3], 0.0)
    quarter = tg.action(math.pi / 2, amplitude=2.0)
    np.testing.assert_allclose(quarter[1::3], 0.0, atol=1e-12)
    np.testing.assert_allclose(quarter[2::3], [-1.2, 0.0, 0.0, -1.2], atol=1e-12)  # FR, RL lift; FL, RR stand
    assert tg.frequency_at(0.0) == 2.0 and tg.frequency_at(1.0) == 3.0 and tg.frequency_at(-1.0) == 1.0


def test_gait_policy_with_zero_parameters_is_the_generator_and_advances_its_phase():
    policy = GaitPolicy(27, control_dt=0.008)
    obs = np.zeros(27)
    for k in range(5):
        phase = (2 * math.pi * 2.0 * 0.008 * k) % (2 * math.pi)
        np.testing.assert_allclose(policy.act(obs), TrotGenerator().action(phase), atol=1e-12)
    policy.reset()
    assert policy.phase == 0.0
    np.testing.assert_allclose(policy.act(obs), TrotGenerator().action(0.0), atol=1e-12)


def test_gait_policy_saves_and_loads_with_its_normaliser(tmp_path):
    rng = np.random.default_rng(4)
    policy = GaitPolicy(27, control_dt=0.004, metadata={"role": "chaser", "robot": "laikago"})
    policy.set_params(rng.normal(0, 0.1, policy.num_params))
    policy.set_normalizer(rng.normal(size=27), rng.uniform(0.5, 2, 27))
    loaded = load_policy(policy.save(tmp_path / "gait.npz"), role="chaser", obs_dim=27, act_dim=12)
    assert isinstance(loaded, GaitPolicy) and loaded.control_dt == 0.004
    np.testing.assert_array_equal(loaded.obs_mean, policy.obs_mean)
    obs = rng.normal(size=(20, 27))
    for o in obs:
        np.testing.assert_array_equal(loaded.act(o), policy.act(o))
    with pytest.raises(ValueError, match="obs_dim=5"):
        load_policy(tmp_path / "gait.npz", obs_dim=5)


@pytest.mark.slow
def test_the_zero_gait_trots_forward_without_falling(make_env):
    env = make_env(chaser="laikago", scenario="static_zigzag", max_steps=750, action_repeat=4)
    episode = rollout(env, GaitPolicy(27, control_dt=0.008), None, seed=0, record=True)
    assert episode.fall_step is None and episode.length == 750
    assert episode.trajectory["chaser_pose"][-1][0] > 1.5  # x: ~0.4 m/s for 6 s


def test_foot_trot_feet_at_known_phases():
    gen = FootTrotGenerator(frequency=2.5, lift=0.05)
    standing = toe_positions(REFERENCE_POSE)
    half_period = 0.5 / 2.5
    # phase 0: FR and RL start their stance at the front, FL and RR start their swing at the back
    feet = gen.feet(0.0, vx=1.0, omega=0.0)
    np.testing.assert_allclose(feet[:, 0] - standing[:, 0], [0.5, -0.5, -0.5, 0.5] * np.array(half_period), atol=1e-12)
    np.testing.assert_allclose(feet[:, 1:], standing[:, 1:], atol=1e-12)
    # a quarter period on: stance feet under the hip, swing feet at the top of the lift
    feet = gen.feet(math.pi / 2, vx=1.0, omega=0.0)
    np.testing.assert_allclose(feet[:, 0], standing[:, 0], atol=1e-12)
    np.testing.assert_allclose(feet[:, 2] - standing[:, 2], [0.0, 0.05, 0.05, 0.0], atol=1e-12)
    # a pure turn moves each stance foot across its lever arm: (-omega y, omega x) T / 2
    feet = gen.feet(0.0, vx=0.0, omega=2.0)
    np.testing.assert_allclose(feet[0, :2] - standing[0, :2], 0.5 * 2.0 * half_period * np.array(
        [-standing[0, 1], standing[0, 0]]), atol=1e-12)  # fmt: skip
    # the action is the inverse kinematics of those feet in normalised units
    q = REFERENCE_POSE + 0.5 * gen.action(1.0, 0.3, 0.5)
    np.testing.assert_allclose(q, joint_angles(gen.feet(1.0, 0.3, 0.5)), atol=1e-12)


def test_foot_gait_policy_with_zero_parameters_is_the_generator_and_round_trips(tmp_path):
    gen = FootTrotGenerator()
    policy = GaitPolicy(27, control_dt=0.008, generator=gen, metadata={"role": "chaser", "robot": "laikago"})
    assert policy.mlp.act_dim == 12 + 3
    obs = np.zeros(27)
    for k in range(4):
        phase = (2 * math.pi * gen.frequency * 0.008 * k) % (2 * math.pi)
        np.testing.assert_allclose(policy.act(obs), gen.action(phase, gen.speed, 0.0), atol=1e-12)
    rng = np.random.default_rng(2)
    policy.set_params(rng.normal(0, 0.1, policy.num_params))
    loaded = load_policy(policy.save(tmp_path / "foot.npz"), obs_dim=27, act_dim=12)
    assert isinstance(loaded.generator, FootTrotGenerator) and loaded.generator == gen
    policy.reset()
    for o in rng.normal(size=(10, 27)):
        np.testing.assert_array_equal(loaded.act(o), policy.act(o))


@pytest.mark.slow
def test_the_zero_foot_gait_walks_forward_without_falling(make_env):
    env = make_env(chaser="laikago", scenario="static_zigzag", max_steps=750, action_repeat=4)
    episode = rollout(env, GaitPolicy(27, control_dt=0.008, generator=FootTrotGenerator()), None, seed=0, record=True)
    assert episode.fall_step is None and episode.length == 750
    assert episode.trajectory["chaser_pose"][-1][0] > 1.2  # x: ~0.27 m/s for 6 s


def test_the_cmaes_trainer_builds_the_configured_gait(tmp_path):
    cfg = CMAESConfig(policy="foot-gait", symmetry_weight=0.0, executor="serial")
    trainer = make_algorithm("cmaes-zigzag", cfg, tmp_path / "run")
    try:
        chaser = trainer.chaser_policy()
        assert isinstance(chaser, GaitPolicy) and isinstance(chaser.generator, FootTrotGenerator)
    finally:
        trainer.close()
    with pytest.raises(ValueError, match=r"policy: expected one of \('mlp', 'gait', 'foot-gait'\)"):
        CMAESConfig(policy="bound")
    with pytest.raises(ValueError, match="drives the Laikago's joints"):
        CMAESConfig(policy="foot-gait", chaser="unicycle")


def test_symmetry_term_refuses_a_stateful_chaser(make_env):
    env = make_env(chaser="laikago", scenario="cone", max_steps=5)
    with pytest.raises(ValueError, match="episode state"):
        rollout(env, GaitPolicy(27), None, seed=0, symmetry_weight=0.001)


# --- resume stays exact with every option --------------------------------------------------------
def _rows(run_dir):
    """The log rows without their timings (what must repeat exactly)."""
    timing = ("seconds", "charts/SPS", "cma_seconds", "eval_seconds", "total_seconds")
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in timing} for r in rows]


def test_gait_normalised_mirrored_laikago_run_resumes_exactly(tmp_path):
    cfg = CMAESConfig(generations=1, chase_iterations=(4,), chaser_popsize=4, chase_rollouts=1, max_steps=30,
                      policy="gait", obs_norm=True, mirrored=True, action_repeat=2, mean_lr=0.7, action_scale=0.7,
                      curriculum_iterations=3, curriculum_start_steps=10,
                      symmetry_weight=0.0, eval_every=2, eval_episodes=2, executor="serial")  # fmt: skip
    whole = make_algorithm("cmaes-zigzag", cfg, tmp_path / "whole")
    assert whole.train() is True
    parts = make_algorithm("cmaes-zigzag", cfg, tmp_path / "parts")
    assert parts.train(max_iterations=2) is False
    parts.close()  # a trainer owns its folder until it is closed
    again = make_algorithm("cmaes-zigzag", cfg, tmp_path / "parts", resume=True)
    assert again.train() is True
    assert _rows(tmp_path / "parts") == _rows(tmp_path / "whole")
    a, b = (load_policy(d / "chaser.npz") for d in (tmp_path / "whole", tmp_path / "parts"))
    assert isinstance(a, GaitPolicy) and a.obs_mean is not None
    np.testing.assert_array_equal(a.get_params(), b.get_params())
    np.testing.assert_array_equal(a.obs_std, b.obs_std)
    assert whole.state.obs_rms.count == sum(r["steps"] for r in _rows(tmp_path / "whole"))


# --- the benchmark ------------------------------------------------------------------------------
@pytest.mark.slow
def test_learning_speed_benchmark_runs_end_to_end_and_tabulates(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "learning_speed.py"
    args = [sys.executable, str(script), "--preset", "smoke", "--budget-minutes", "0.02", "--eval-minutes", "0.01",
            "--zigzag-episodes", "2", "--sine-episodes", "2", "--workers", "1", "--out", str(tmp_path),
            "--config", "plain", "--config", "normed", "obs_norm=true", "mirrored=true"]  # fmt: skip
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| plain") or line.startswith("| normed")]
    assert len(rows) == 2
    saved = json.loads((tmp_path / "learning_speed.json").read_text())
    assert [r["name"] for r in saved["results"]] == ["plain", "normed"]
    assert all(len(r["points"]) >= 2 and r["points"][-1]["steps"] > 0 for r in saved["results"])
    assert (tmp_path / "learning_speed.png").stat().st_size > 0
    again = subprocess.run([sys.executable, str(script), "--from", str(tmp_path / "learning_speed.json"),
                            "--out", str(tmp_path / "again")], capture_output=True, text=True, timeout=120)  # fmt: skip
    assert again.returncode == 0 and "| normed |" in again.stdout


@pytest.mark.slow
def test_learning_speed_budget_in_simulation_steps(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "learning_speed.py"
    # smoke: 6 candidates x 2 rollouts x 200 steps = 2400 steps per iteration, action_repeat 1
    args = [sys.executable, str(script), "--preset", "smoke", "--budget-sim-steps", "6000", "--eval-sim-steps", "4000",
            "--zigzag-episodes", "2", "--sine-episodes", "2", "--workers", "1", "--out", str(tmp_path),
            "--config", "plain", "--config", "ar2", "action_repeat=2"]  # fmt: skip
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    saved = json.loads((tmp_path / "learning_speed.json").read_text())
    assert saved["budget_sim_steps"] == 6000 and "6,000 simulation steps per run" in proc.stdout
    plain, ar2 = saved["results"]
    # evaluated at the start, after the iteration that passes 4000, and at the end (the one passing 6000)
    assert [p["iteration"] for p in plain["points"]] == [0, 2, 3]
    assert [p["steps"] for p in plain["points"]] == [0, 4800, 7200]
    # at action_repeat 2 an episode of 200 policy steps is 400 simulation steps: half the iterations
    assert ar2["points"][-1]["steps"] * 2 >= 6000 > (ar2["points"][-1]["steps"] - 2400) * 2
    # --retest: the last mean again from its folder, with the run's own episode counts, gives its last test
    shutil.copy(tmp_path / "ar2_seed0" / "chaser_current.npz", tmp_path / "ar2_seed0" / "copy.npz")
    retest = subprocess.run([sys.executable, str(script), "--retest", str(tmp_path / "plain_seed0"),
                             str(tmp_path / "ar2_seed0"), str(tmp_path / "ar2_seed0" / "copy.npz"),
                             "--zigzag-episodes", "2", "--sine-episodes", "2", "--workers", "1"],
                            capture_output=True, text=True, timeout=300)  # fmt: skip
    assert retest.returncode == 0, retest.stderr[-3000:]
    rows = {line.split("|")[1].split(" (")[0].strip(): line.split("|")[2:5] for line in retest.stdout.splitlines()
            if line.startswith("| plain") or line.startswith("| ar2")}  # fmt: skip
    for r in (plain, ar2):
        last = r["points"][-1]
        catches, fell, sine = rows[f"{r['name']}_seed0"]
        assert float(catches.split("+-")[0]) == round(last["zigzag_catches"], 2)
        assert float(fell) == round(last["zigzag_fall_rate"])
        assert sine.strip() == f"{last['sine_catch_rate']:.0f} / {last['sine_fall_rate']:.0f}"
    assert rows["ar2_seed0/copy.npz"] == rows["ar2_seed0"]  # a policy file of the folder, by its path


@pytest.mark.slow
def test_learning_speed_tests_run_the_default_physics_unless_asked_for_the_trained_one(load_script):
    """The transfer check: a chaser trained with 10 solver iterations is tested in PyBullet's 50
    (``--trained-physics``: in its own 10), on real Laikago episodes."""
    from chase_escape.robots import chaser_dims
    from chase_escape.runtime.executors import SerialExecutor

    bench = load_script("benchmarks/learning_speed.py")

    class Recording(SerialExecutor):  # the real serial executor, noting which physics each episode ran
        def __init__(self):
            self.solvers = []

        def map(self, tasks):
            self.solvers += [t.env_kwargs["num_solver_iterations"] for t in tasks]
            return super().map(tasks)

    cfg = preset("small", solver_iterations=10)
    chaser = MLPPolicy(*chaser_dims("laikago"), cfg.hidden)  # zero weights: the reference pose
    for trained, expected in ((False, 50), (True, 10)):
        executor = Recording()
        bench.milestone_tests(cfg, chaser, executor, 1, 1, trained_physics=trained)
        assert executor.solvers == [expected, expected]  # one zigzag and one sine episode
