"""The study's budget curve: its points gathered from its own folders and the study's (1x), the
means, intervals and P(pi_adversary > row) per budget; reproduce training only the rows asked for."""

from __future__ import annotations

import json
import shutil

import pytest

from chase_escape_baselines.experiments import budget_curve, reproduce


def _status(folder, steps):
    folder.mkdir(parents=True, exist_ok=True)
    runs = {row: {"finished": True, "env_steps": n} for row, n in steps.items()}
    (folder / "reproduce.json").write_text(json.dumps({"runs": runs, "robot": "agile", "budget_scale": 1.0,
                                                       "overrides": ["warm_sigma0=0.03"], "seed": 0}))  # fmt: skip


def _result(path, row, seed, value, scale=None):
    path.parent.mkdir(parents=True, exist_ok=True)
    result = {"row": row, "seed": seed, "unseen_pooled": value, "best_response_held": value, "sine_fast": 50.0}
    path.write_text(json.dumps(result if scale is None else {**result, "scale": scale}))


def _curve_and_study(tmp_path):
    """Study seeds 0-2 (1x: adversary 80/90/85, cone 60/60/70); the curve at 0.5x on seeds 0-1
    (adversary 40/50, cone 70/60; seed 0's adversary with a metrics.jsonl) and at 2x on seed 0 only
    (one seed: no point)."""
    study_out, out = tmp_path / "study", tmp_path / "curve"
    for seed, (adv, cone) in enumerate([(80.0, 60.0), (90.0, 60.0), (85.0, 70.0)]):
        _status(study_out / f"seed{seed}", {"adversary": 1000 + seed, "cone": 500})
        _result(study_out / "evaluations" / f"pi_adversary_seed{seed}.json", "pi_adversary", seed, adv)
        _result(study_out / "evaluations" / f"pi_cone_seed{seed}.json", "pi_cone", seed, cone)
    for seed, (adv, cone) in enumerate([(40.0, 70.0), (50.0, 60.0)]):
        _status(out / "scale0.5" / f"seed{seed}", {"adversary": 500 + seed, "cone": 250})
        for row, value in (("pi_adversary", adv), ("pi_cone", cone)):
            _result(out / "evaluations" / f"{row}_scale0.5_seed{seed}.json", row, seed, value, 0.5)
    # seed 0's 0.5x pi_adversary logs its iterations: 300 chase steps of its 501 (the rest its escapees')
    log = out / "scale0.5" / "seed0" / "adversary" / "metrics.jsonl"
    log.parent.mkdir(parents=True)
    log.write_text("".join(json.dumps({"kind": kind, "steps": n}) + "\n"
                           for kind, n in (("chase", 100), ("escape", 201), ("chase", 200))))  # fmt: skip
    _status(out / "scale2" / "seed0", {"adversary": 2000})
    _result(out / "evaluations" / "pi_adversary_scale2_seed0.json", "pi_adversary", 0, 99.0, 2.0)
    return out, study_out


def test_the_curve_joins_its_budgets_to_the_studys_own_and_compares_at_each(tmp_path):
    out, study_out = _curve_and_study(tmp_path)
    text = budget_curve.aggregate(out, study_out, rows=["adversary", "cone"], seeds=[0, 1], reps=100)
    summary = json.loads((out / "budget_curve.json").read_text())
    points = {(e["row"], e["scale"]): e for e in summary["curve"]["unseen_pooled"]}
    # the study's seed 2 is not one of the curve's seeds; the 2x budget has one seed only
    assert sorted(points) == [("pi_adversary", 0.5), ("pi_adversary", 1.0), ("pi_cone", 0.5), ("pi_cone", 1.0)]
    assert points[("pi_adversary", 1.0)]["mean"] == pytest.approx(85.0)
    assert points[("pi_adversary", 0.5)]["mean"] == pytest.approx(45.0)
    assert points[("pi_adversary", 1.0)]["env_steps"] == pytest.approx(1000.5)  # mean over seeds 0 and 1
    assert points[("pi_cone", 0.5)]["env_steps"] == pytest.approx(250)
    # the x axis: chase steps only where the run logged them (seed 0), the run's otherwise (seed 1)
    assert points[("pi_adversary", 0.5)]["chase_env_steps"] == pytest.approx((300 + 501) / 2)
    assert points[("pi_adversary", 0.5)]["env_steps"] == pytest.approx((500 + 501) / 2)
    assert points[("pi_cone", 1.0)]["p_pi_adversary_better"] == 1.0  # above every cone seed at 1x
    assert points[("pi_cone", 0.5)]["p_pi_adversary_better"] == 0.0  # below every cone seed at 0.5x
    lo, hi = points[("pi_adversary", 1.0)]["mean_ci"]
    assert 80.0 <= lo <= 85.0 <= hi <= 90.0
    assert "| pi_cone | 0.5x |" in text and (out / "budget_curve.png").stat().st_size > 5000
    first = (out / "budget_curve.json").read_text()
    budget_curve.aggregate(out, study_out, rows=["adversary", "cone"], seeds=[0, 1], reps=100)
    assert (out / "budget_curve.json").read_text() == first  # rebuilt from the folders alone, the same


def test_the_curve_reads_the_studys_setup_and_refuses_an_unknown_row(tmp_path):
    out, study_out = _curve_and_study(tmp_path)
    assert budget_curve.study_setup(study_out) == {"robot": "agile", "budget_scale": 1.0,
                                                   "overrides": ["warm_sigma0=0.03"], "seeds": [0, 1, 2]}  # fmt: skip
    with pytest.raises(ValueError, match=r"rows: expected some of .*got \['pursuit'\]"):
        budget_curve.run_budget_curve(out, study_out, rows=["adversary", "pursuit"])
    with pytest.raises(ValueError, match="no seed<s>/reproduce.json"):
        budget_curve.study_setup(tmp_path / "nothing")


def test_reproduce_trains_only_the_rows_asked_for(tmp_path):
    tiny = ["chase_iterations=1,1,1", "escape_iterations=1", "chaser_popsize=4", "escapee_popsize=4",
            "chase_rollouts=1", "max_steps=50", "eval_episodes=1", "executor=serial"]  # fmt: skip
    status = reproduce.train_all(tmp_path, "agile", overrides=tiny, rows=["cone"])
    assert set(status["runs"]) == {"cone"} and status["runs"]["cone"]["finished"]
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == ["cone"]
    with pytest.raises(ValueError, match="rows: expected some of"):
        reproduce.train_all(tmp_path, "agile", overrides=tiny, rows=["dance"])
    with pytest.raises(ValueError, match="maddpg: trains for pi_adversary's wall-clock"):
        reproduce.train_all(tmp_path, "agile", overrides=tiny, rows=["maddpg"])


def test_actor_critic_rows_take_a_budget_in_env_steps_and_their_own_settings(tmp_path):
    """The study's way: a budget in env steps (scaled with the CMA-ES budgets), which episodes
    that falls cut short cannot shrink, and settings for those rows alone (the batched game)."""
    steps = {"maddpg": 300, "matd3": 200}
    extra = ["num_envs=3", "learning_starts=50", "batch_size=32", "eval_every=1000", "eval_episodes=1"]
    status = reproduce.train_all(tmp_path, "agile", budget_scale=0.5, actor_critic_steps=steps,
                                 rows=["maddpg", "matd3"], actor_critic_overrides=extra)  # fmt: skip
    for row, n in steps.items():
        run = status["runs"][row]
        assert run["finished"] and run["env_steps"] == n // 2 and run["updates"] > 0
        config = json.loads((tmp_path / row / "run.json").read_text())["config"]
        assert config["num_envs"] == 3 and config["total_steps"] == n // 2 and config["max_seconds"] == 0
        assert config["mode"] == reproduce.ACTOR_CRITIC_MODE == "escape"
    assert status["actor_critic_steps"] == steps and status["actor_critic_overrides"] == extra
    with pytest.raises(ValueError, match="--set: expected FIELD=VALUE"):
        reproduce.train_all(tmp_path / "bad", "agile", actor_critic_steps=steps, rows=["maddpg"],
                            actor_critic_overrides=["num_env=3"])  # fmt: skip


def test_reproduce_cli_gives_the_named_actor_critic_rows_env_steps_and_refuses_bad_budgets(tmp_path, capsys):
    from chase_escape_baselines.cli import main

    tiny = ["chase_iterations=1,1,1", "escape_iterations=1", "chaser_popsize=4", "escapee_popsize=4",
            "chase_rollouts=1", "escapees_per_generation=2", "heldout_per_generation=1", "max_steps=50",
            "eval_episodes=1", "executor=serial"]  # fmt: skip
    common = ["reproduce", "--robot", "agile", "--episodes", "1", "--out", str(tmp_path), *(f"--set={t}" for t in tiny)]
    for bad in ("maddpg", "maddpg=0", "maddpg=lots", ","):
        with pytest.raises(SystemExit) as stop:
            main([*common, "--rows", "adversary,maddpg", "--actor-critic-steps", bad])
        assert stop.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--actor-critic-steps: expected ROW=STEPS" in err[0], err
    assert main([*common, "--rows", "adversary,maddpg", "--actor-critic-steps", "dance=5"]) == 2
    assert "actor_critic_steps: expected budgets of some of ['maddpg', 'matd3']" in capsys.readouterr().err
    assert not (tmp_path / "adversary").exists()
    assert main([*common, "--rows", "adversary,maddpg", "--actor-critic-steps", "maddpg=120"]) == 0
    status = json.loads((tmp_path / "reproduce.json").read_text())
    assert status["runs"]["maddpg"]["env_steps"] == 120 and status["actor_critic_steps"] == {"maddpg": 120}
    config = json.loads((tmp_path / "maddpg" / "run.json").read_text())["config"]
    assert (config["total_steps"], config["max_seconds"]) == (120, 0)
    # a row the option does not name keeps pi_adversary's wall-clock
    assert main([*common, "--rows", "matd3", "--actor-critic-steps", "maddpg=120"]) == 0
    config = json.loads((tmp_path / "matd3" / "run.json").read_text())["config"]
    assert config["total_steps"] == 0 and config["max_seconds"] == status["runs"]["adversary"]["wall_clock_s"]


def test_the_cli_refuses_bad_scales_in_one_line(tmp_path, capsys):
    from chase_escape_baselines.cli import main

    _, study_out = _curve_and_study(tmp_path)
    for bad in ("two", "0.5,-1"):
        assert main(["budget-curve", "--study", str(study_out), "--scales", bad, "--out", str(tmp_path / "c")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("chase-escape: error: --scales: expected"), err
    assert not (tmp_path / "c").exists()


def test_export_copies_each_budgets_finished_rows_and_keeps_an_unfinished_ones_resume_state(tmp_path, export_results):
    import numpy as np

    from chase_escape import MLPPolicy

    out, dest = tmp_path / "curve", tmp_path / "commit"
    rng = np.random.default_rng(2)
    for scale, finished in (("0.5", True), ("2", False)):
        folder = out / f"scale{scale}" / "seed1" / "adversary"
        (folder / "heldout").mkdir(parents=True)
        MLPPolicy.random(5, 2, rng).save(folder / "chaser.npz")
        MLPPolicy.random(3, 2, rng).save(folder / "heldout" / "gen1_escapee0.npz")
        (folder / "checkpoint.npz").write_bytes(b"resume state")
        run = {"algo": "cmaes-adversarial", "finished": finished, "env_steps": 10, "wall_clock_s": 1.0}
        (folder.parent / "reproduce.json").write_text(json.dumps({"robot": "agile", "seed": 1,
                                                                  "runs": {"adversary": run}}))  # fmt: skip
    _result(out / "evaluations" / "pi_adversary_scale0.5_seed1.json", "pi_adversary", 1, 70.0, 0.5)
    entries = export_results.export_budget_curve(out, dest, "chase-escape budget-curve", "test machine")
    names = [e["name"].removeprefix("budget curve 0.5x, seed 1, adversary: ") for e in entries]
    assert names == ["chaser.npz", "heldout/gen1_escapee0.npz"], names
    copied = sorted(str(p.relative_to(dest)) for p in dest.rglob("*") if p.is_file())
    assert copied == ["evaluations/pi_adversary_scale0.5_seed1.json", "scale0.5/seed1/adversary/chaser.npz",
                      "scale0.5/seed1/adversary/heldout/gen1_escapee0.npz", "scale0.5/seed1/reproduce.json",
                      "scale2/seed1/reproduce.json"]  # fmt: skip
    # a stopped curve's unfinished row travels with its resume state, and has no manifest entry
    assert (
        export_results.export_budget_curve(out, dest, "chase-escape budget-curve", "test machine", in_progress=True)
        == entries
    )
    assert (dest / "scale2" / "seed1" / "adversary" / "checkpoint.npz").read_bytes() == b"resume state"


@pytest.mark.slow
def test_train_only_needs_no_pool_and_a_point_tested_on_a_smaller_pool_gets_its_pooled_test_again(tmp_path):
    import numpy as np

    from chase_escape import MLPPolicy
    from chase_escape_baselines.experiments.best_response import BestResponseConfig

    study_out, out = tmp_path / "study", tmp_path / "curve"
    tiny = ["chase_iterations=1,1,1", "escape_iterations=1", "chaser_popsize=4", "escapee_popsize=4",
            "chase_rollouts=1", "max_steps=50", "eval_episodes=1", "executor=serial"]  # fmt: skip
    rng = np.random.default_rng(3)

    def study_seed(seed):  # a study seed whose pi_adversary has finished: its record and held-out set
        (study_out / f"seed{seed}" / "adversary" / "heldout").mkdir(parents=True)
        for k in range(2):
            MLPPolicy.random(3, 2, rng, 0.5).save(study_out / f"seed{seed}" / "adversary" / "heldout" / f"e{k}.npz")
        (study_out / f"seed{seed}" / "reproduce.json").write_text(json.dumps(
            {"robot": "agile", "budget_scale": 1.0, "overrides": tiny, "seed": seed, "runs": {}}))  # fmt: skip

    study_seed(0)
    shutil.rmtree(study_out / "seed0" / "adversary")  # still the study's first row: no held-out set yet
    text = budget_curve.run_budget_curve(out, study_out, rows=["cone"], scales=[0.5], seeds=[0], train_only=True)
    assert "rerun without --train-only" in text, text
    assert json.loads((out / "scale0.5" / "seed0" / "reproduce.json").read_text())["runs"]["cone"]["finished"]
    assert not (out / "evaluations").exists()
    with pytest.raises(ValueError, match="seed 0's pi_adversary has not finished"):
        budget_curve.run_budget_curve(out, study_out, rows=["cone"], scales=[0.5], seeds=[0], episodes=2)

    shutil.rmtree(study_out / "seed0")
    study_seed(0)
    tiny_br = BestResponseConfig(escapees=1, popsize=4, iterations=1, test_episodes=1, hidden=(8,))
    args = dict(rows=["cone"], scales=[0.5], seeds=[0, 1], episodes=1, best_response=tiny_br, workers=1)
    budget_curve.run_budget_curve(out, study_out, **args)
    path = out / "evaluations" / "pi_cone_scale0.5_seed0.json"
    first = json.loads(path.read_text())
    assert first["pooled_seeds"] == [0] and first["scale"] == 0.5
    path.write_text(json.dumps({**first, "sine_fast": -1.0}))  # marks the tests that must not run again
    budget_curve.run_budget_curve(out, study_out, **args)
    assert json.loads(path.read_text())["sine_fast"] == -1.0  # the same pool: nothing tested again
    study_seed(1)
    budget_curve.run_budget_curve(out, study_out, **args)
    again = json.loads(path.read_text())
    assert again["pooled_seeds"] == [0, 1] and again["sine_fast"] == -1.0
    assert (first["pooled_adversaries"], again["pooled_adversaries"]) == (2, 4)  # the study's record of its pool
    assert again["best_response"] == first["best_response"]
