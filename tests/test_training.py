"""CMA-ES trainers: Algorithm 1 end to end, exact resume after SIGKILL, learning beats random init."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from chase_escape import MLPPolicy, evaluate
from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.cmaes.cma import CMAES
from chase_escape_baselines.cmaes.config import CMAESConfig
from chase_escape_baselines.cmaes.presets import preset
from chase_escape_baselines.cmaes.stages import plan_stages
from chase_escape_baselines.common.base import RunError


def _history(run_dir):
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    role = {"chase": "", "escape": "escapee_"}
    return [(r["kind"], r["generation"], r["iteration"], r[f"charts/{role[r['kind']]}fitness_mean"],
             r[f"charts/{role[r['kind']]}fitness_std"], r[f"charts/{role[r['kind']]}fitness_best"], r["steps"])
            for r in rows]  # fmt: skip


def test_cmaes_wrapper_maximises_and_pickles():
    import pickle

    es = CMAES(np.zeros(5), 0.5, 12, seed=3)
    for _ in range(60):
        x = es.ask()
        es.tell(-np.sum((x - 2.0) ** 2, axis=1))
    assert es.mean == pytest.approx(np.full(5, 2.0), abs=0.1)
    twin = pickle.loads(pickle.dumps(es))
    assert np.array_equal(twin.ask(), es.ask())  # the sampling generator travels with it


def test_plan_follows_algorithm_1():
    cfg = preset("paper")
    stages = plan_stages("cmaes-adversarial", cfg)
    assert [(s.kind, s.generation, s.iterations, s.scenario) for s in stages] == [
        ("chase", 1, 1000, "static_zigzag"), ("escape", 1, 200, "learned"),
        ("chase", 2, 1000, "learned"), ("escape", 2, 200, "learned"), ("chase", 3, 2000, "learned"),
    ]  # fmt: skip
    assert [(s.kind, s.iterations, s.scenario) for s in plan_stages("cmaes-circular", cfg)] == [
        ("chase", 4000, "circular")
    ]
    # paper: K = 8 escapees per generation, 4 held out: 16 adversaries over 2 escape stages
    assert cfg.escapees_per_generation * (cfg.generations - 1) == 16 and cfg.heldout_per_generation == 4


def test_smoke_runs_algorithm_1_end_to_end(tmp_path):
    cfg = preset("smoke")
    trainer = make_algorithm("cmaes-adversarial", cfg, tmp_path / "run")
    assert trainer.train() is True
    trainer.close()
    run = tmp_path / "run"
    history = _history(run)
    assert len(history) == sum(cfg.chase_iterations) + cfg.escape_iterations
    assert {h[1] for h in history if h[0] == "chase"} == {1, 2}
    assert len(list((run / "ensemble").glob("*.npz"))) == 1
    assert len(list((run / "heldout").glob("*.npz"))) == 1
    assert (run / "learning_curve.png").stat().st_size > 10_000
    pol = trainer.policies()
    assert [a.name for a in pol["ensemble"]][0] == "static" and len(pol["heldout"]) == 1
    chaser = MLPPolicy.load(run / "chaser.npz", robot="unicycle", role="chaser")
    assert np.array_equal(chaser.get_params(), pol["chaser"].get_params())
    held = MLPPolicy.load(next((run / "heldout").glob("*.npz")), role="escapee")
    assert 0.5 < held.metadata["d_min"] <= 1.0


def _train_cmd(out, *extra):
    return [sys.executable, "-m", "chase_escape_baselines.cli", "train", "--preset", "smoke", "--out", str(out),
            "--set", "chase_iterations=8,8", "--set", "escape_iterations=4", "--no-report", *extra]  # fmt: skip


LEVERS = ("--set", "obs_norm=true", "--set", "mirrored=true", "--set", "action_repeat=2", "--set", "mean_lr=0.8",
          "--set", "curriculum_iterations=6", "--set", "curriculum_start_steps=20",
          "--set", "progress_discount=gains", "--set", "ensemble_sampling=pfsp")  # fmt: skip
GAIT = ("--set", "chaser=laikago", "--set", "policy=gait", "--set", "symmetry_weight=0", "--set", "max_steps=30",
        "--set", "fall_penalty=1", *LEVERS)  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("options", [(), LEVERS, GAIT], ids=["paper-options", "learning-speed-options", "laikago-gait"])
def test_resume_after_sigkill_reproduces_the_uninterrupted_run(tmp_path, options):
    a, b = _kill_and_resume(tmp_path, options)
    assert (a.obs_mean is not None) == bool(options)
    if options:
        assert np.array_equal(a.obs_std, b.obs_std)


@pytest.mark.slow
def test_resume_after_sigkill_keeps_the_warm_start(tmp_path):
    prior = tmp_path / "prior"
    subprocess.run(_train_cmd(prior, "--set", "obs_norm=true", "--set", "generations=1", "--set", "chase_iterations=3"),
                   check=True, capture_output=True, timeout=300)  # fmt: skip
    warm = ("--set", f"init_chaser={prior / 'chaser.npz'}", "--set", "obs_norm=true", "--set", "warm_sigma0=0.03")
    a, b = _kill_and_resume(tmp_path, warm)
    assert np.array_equal(a.obs_std, b.obs_std)
    start = MLPPolicy.load(prior / "chaser.npz").get_params()
    for run in ("full", "killed"):  # both began at the prior, the resumed one too
        assert np.array_equal(MLPPolicy.load(tmp_path / run / "init_chaser.npz").get_params(), start)


def _kill_and_resume(tmp_path, options):
    """The same run twice, one killed with SIGKILL mid-run and resumed: their histories must match;
    returns both final chasers."""
    full, killed = tmp_path / "full", tmp_path / "killed"
    subprocess.run(_train_cmd(full, *options), check=True, capture_output=True, timeout=300)
    proc = subprocess.Popen(_train_cmd(killed, *options), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:  # kill mid-run, once a few iterations are checkpointed
        log = killed / "metrics.jsonl"
        if (killed / "checkpoint.npz").exists() and log.exists() and len(log.read_text().splitlines()) >= 5:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = len(_history(killed))
    assert 0 < partial < len(_history(full)), "the kill should land mid-run"
    subprocess.run(_train_cmd(killed, *options, "--resume"), check=True, capture_output=True, timeout=300)
    assert _history(killed) == _history(full)
    a, b = MLPPolicy.load(full / "chaser.npz"), MLPPolicy.load(killed / "chaser.npz")
    assert np.array_equal(a.get_params(), b.get_params())
    return a, b


@pytest.mark.slow
def test_stopping_and_resuming_in_process_is_exact(tmp_path):
    cfg = preset("smoke")
    whole = make_algorithm("cmaes-adversarial", cfg, tmp_path / "whole")
    whole.train()
    parts = make_algorithm("cmaes-adversarial", cfg, tmp_path / "parts")
    assert parts.train(max_iterations=4) is False
    assert parts.train(callback=lambda row: row["iteration"] < 1) is False  # the callback stops it
    parts.close()  # a trainer owns its folder until it is closed
    again = make_algorithm("cmaes-adversarial", cfg, tmp_path / "parts", resume=True)
    assert again.train() is True
    assert _history(tmp_path / "parts") == _history(tmp_path / "whole")


def test_run_folder_guards(tmp_path):
    cfg = preset("smoke")
    first = make_algorithm("cmaes-cone", cfg, tmp_path / "r")
    first.train(max_iterations=1)
    first.close()
    with pytest.raises(RunError, match="pass --resume"):
        make_algorithm("cmaes-cone", cfg, tmp_path / "r")
    with pytest.raises(RunError, match="another config"):
        make_algorithm("cmaes-cone", cfg.override(["seed=5"]), tmp_path / "r", resume=True)
    with pytest.raises(RunError, match="no checkpoint"):
        make_algorithm("cmaes-cone", cfg, tmp_path / "nothing", resume=True)
    assert not (tmp_path / "nothing").exists()


def test_config_overrides_parse_by_type():
    cfg = CMAESConfig().override(["chase_iterations=5,6,7", "sigma0=0.2", "diagonal=false", "chaser=unicycle"])
    assert (cfg.chase_iterations, cfg.sigma0, cfg.diagonal, cfg.chaser) == ((5, 6, 7), 0.2, False, "unicycle")
    assert CMAESConfig.from_json(cfg.to_json()) == cfg
    with pytest.raises(ValueError, match="FIELD one of"):
        cfg.override(["sigma=0.2"])
    with pytest.raises(ValueError, match="cannot read 'abc'"):
        cfg.override(["sigma0=abc"])
    with pytest.raises(ValueError, match="one per generation"):
        CMAESConfig(generations=3, chase_iterations=(1, 2))


@pytest.mark.slow
def test_cmaes_on_the_unicycle_beats_random_init_by_a_margin(tmp_path):
    cfg = preset("smoke").override(["chase_iterations=15,1", "chaser_popsize=12", "max_steps=1000",
                                    "chase_rollouts=2", "eval_every=100"])  # fmt: skip
    trainer = make_algorithm("cmaes-cone", cfg, tmp_path / "cone")
    trainer.train()
    env = {"chaser": "unicycle", "scenario": "cone", "max_steps": 1000}
    trained = evaluate(env, trainer.policies()["chaser"], None, episodes=10, seed=500).summary
    rng = np.random.default_rng(7)
    randoms = [evaluate(env, MLPPolicy.random(5, 2, rng, 0.1), None, episodes=10, seed=500).summary
               for _ in range(5)]  # fmt: skip
    random_return = np.mean([r["chaser_return_mean"] for r in randoms])
    assert trained["chaser_return_mean"] > random_return + 1.0
    assert trained["mean_catches"] >= 1.0 > np.mean([r["mean_catches"] for r in randoms])


@pytest.mark.slow
def test_registered_escapees_join_the_training_ensemble(tmp_path):
    cfg = preset("smoke").override(["extra_escapees=flee,circle"])
    trainer = make_algorithm("cmaes-adversarial", cfg, tmp_path / "run")
    assert trainer.train() is True
    names = [a.name for a in trainer.policies()["ensemble"]]
    assert names[:3] == ["static", "flee", "circle"] and len(names) == 4
    stage2 = trainer.stages[2]
    assert [a.name for a in trainer.chase_opponents(stage2)] == names
    assert [a.name for a in trainer.chase_opponents(trainer.stages[0])] == ["static"]
    with pytest.raises(ValueError, match="unknown escapee 'nope'"):
        make_algorithm("cmaes-adversarial", cfg.override(["extra_escapees=nope"]), tmp_path / "bad")


@pytest.mark.parametrize("mode", ["chase", "escape"])
def test_chase_mode_sets_the_fall_rule_of_the_chase_rollouts(tmp_path, mode):
    # candidates of sigma 1 about a zero mean often saturate the actions (full speed, full turn),
    # and the agile chaser tips over
    cfg = CMAESConfig(chaser="agile", generations=1, chase_iterations=(2,), chaser_popsize=12, chase_rollouts=2,
                      max_steps=400, sigma0=1.0, eval_every=100, eval_episodes=2, executor="serial",
                      chase_mode=mode)  # fmt: skip
    trainer = make_algorithm("cmaes-circular", cfg, tmp_path / mode)
    trainer.train()
    trainer.close()
    rows = [json.loads(line) for line in (tmp_path / mode / "metrics.jsonl").read_text().splitlines()]
    assert all(r["charts/fall_rate"] > 0 for r in rows)
    full = cfg.chaser_popsize * cfg.chase_rollouts * cfg.max_steps
    assert all((r["steps"] == full) == (mode == "escape") for r in rows)  # escape mode: falls end nothing
    with pytest.raises(ValueError, match=r"chase_mode: expected one of \('chase', 'escape'\), got 'run'"):
        CMAESConfig(chase_mode="run")
