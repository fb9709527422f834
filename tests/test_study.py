"""The seed study: seeds parsed, the pooled held-out set built from several seeds' folders, the
aggregate rebuilt from the evaluation files alone, and the best-response stage."""

from __future__ import annotations

import json

import numpy as np
import pytest

from chase_escape import MLPPolicy
from chase_escape_baselines.experiments import study
from chase_escape_baselines.experiments.best_response import BestResponseConfig, escape_rate, train_best_responses


def test_seeds_parse_as_ranges_and_lists():
    assert study.parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert study.parse_seeds("5,0-1,1") == [0, 1, 5]
    with pytest.raises(ValueError, match="--seeds: expected"):
        study.parse_seeds("zero")


def test_the_pooled_held_out_set_holds_every_seeds_adversaries(tmp_path):
    rng = np.random.default_rng(0)
    for seed, count in ((0, 2), (3, 3)):
        folder = tmp_path / f"seed{seed}" / "adversary" / "heldout"
        folder.mkdir(parents=True)
        for k in range(count):
            MLPPolicy.random(3, 2, rng, metadata={"robot": "dotbot", "role": "escapee"}).save(folder / f"e{k}.npz")
    sets = study.pooled_heldout(tmp_path, [0, 3])
    assert [len(sets[0]), len(sets[3])] == [2, 3]
    assert all(s.startswith("mlp:") and f"seed{seed}" in s for seed in (0, 3) for s in sets[seed])
    with pytest.raises(ValueError, match="seed1.*no held-out adversaries"):
        study.pooled_heldout(tmp_path, [0, 1])  # seed 1 has no folder


def _write(tmp_path, row, seed, **metrics):
    base = {"unseen_pooled": 50.0, "unseen_own": 50.0, "sine": 50.0, "best_response_held": 50.0}
    result = {"row": row, "seed": seed, **base, **metrics}
    path = tmp_path / "evaluations" / f"{row}_seed{seed}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result))


def test_the_aggregate_is_rebuilt_from_the_evaluation_files_alone(tmp_path):
    for seed, (adv, cone) in enumerate([(70.0, 60.0), (80.0, 65.0), (75.0, 50.0)]):
        _write(tmp_path, "pi_adversary", seed, unseen_pooled=adv)
        _write(tmp_path, "pi_cone", seed, unseen_pooled=cone)
    text = study.aggregate(tmp_path, reps=300)
    summary = json.loads((tmp_path / "aggregate.json").read_text())
    pooled = {r["row"]: r for r in summary["tables"]["unseen_pooled"]}
    assert pooled["pi_adversary"]["mean"] == pytest.approx(75.0) and pooled["pi_cone"]["mean"] == pytest.approx(
        58.333333
    )
    assert pooled["pi_cone"]["p_pi_adversary_better"] == 1.0  # every adversary seed above every cone seed
    assert summary["tables"]["sine"][1]["p_pi_adversary_better"] == 0.5  # equal everywhere
    assert (tmp_path / "aggregate.png").stat().st_size > 5000 and "| pi_cone | 3 |" in text
    first = (tmp_path / "aggregate.json").read_text()
    (tmp_path / "aggregate.json").unlink()
    study.aggregate(tmp_path, reps=300)
    assert (tmp_path / "aggregate.json").read_text() == first


@pytest.mark.slow
def test_a_best_response_escapes_scripted_pursuit_more_often_than_random_and_static():
    from chase_escape.runtime.executors import make_executor

    """On the agile chaser, which tips over in hard turns: pursuit catches still and random targets
    (measured: 0 % and 15 % escape), a trained best response makes it fall (measured: 100 %)."""
    cfg = BestResponseConfig(escapees=1, popsize=8, iterations=10, train_seconds=4.0, test_episodes=20, seed=1)
    kw = {"chaser": "agile", "action_repeat": 1}
    executor = make_executor("pool", workers=2)
    try:
        trained = train_best_responses("pursuit", kw, cfg, executor)
        best = escape_rate("pursuit", kw, trained, cfg.test_episodes, executor)["escape_rate"]
        builtin = {name: escape_rate("pursuit", kw, [name], cfg.test_episodes, executor)["escape_rate"]
                   for name in ("random", "static")}  # fmt: skip
    finally:
        executor.close()
    assert best >= max(builtin.values()) + 30.0, (best, builtin)


def test_a_partial_study_aggregates_the_metrics_it_has(tmp_path):
    """Before every seed has trained, the evaluation files lack ``unseen_pooled``: the aggregate
    gives the other metrics and leaves that one out instead of failing."""
    for seed, adv in enumerate([70.0, 80.0]):
        for row, value in (("pi_adversary", adv), ("pi_cone", 60.0)):
            _write(tmp_path, row, seed, sine=value)
            path = tmp_path / "evaluations" / f"{row}_seed{seed}.json"
            result = json.loads(path.read_text())
            del result["unseen_pooled"]
            path.write_text(json.dumps(result))
    study.aggregate(tmp_path, reps=200)
    summary = json.loads((tmp_path / "aggregate.json").read_text())
    assert "unseen_pooled" not in summary["tables"] and {r["row"]: r["mean"] for r in summary["tables"]["sine"]} == {
        "pi_adversary": 75.0,
        "pi_cone": 60.0,
    }


def test_the_budget_scale_applies_to_the_studys_preset():
    """``--budget-scale`` scales the study's frozen budget (its overrides), not the preset's under it."""
    from chase_escape_baselines.experiments import reproduce

    full = reproduce.cmaes_config("agile", 1.0, list(study.STUDY_OVERRIDES))
    half = reproduce.cmaes_config("agile", 0.5, list(study.STUDY_OVERRIDES), seed=3)
    assert full.escape_iterations == 100 and full.escapee_forward and full.warm_sigma0 == 0.03
    assert half.escape_iterations == 50 and half.chase_iterations == tuple(round(n / 2) for n in full.chase_iterations)
    assert half.seed == 3 and half.escapee_forward


def test_the_actor_critic_rows_env_step_budgets_and_batched_game_hold_for_the_robot_they_were_measured_on():
    # measured on the agile chaser; a Laikago env step costs another time, so there they keep
    # pi_adversary's wall-clock, and the Laikago has no batched game
    assert study.actor_critic_steps("agile") == study.ACTOR_CRITIC_STEPS
    assert study.actor_critic_overrides("agile") == study.ACTOR_CRITIC_OVERRIDES
    assert study.actor_critic_steps("laikago") is None and study.actor_critic_overrides("laikago") == ()


def test_export_copies_finished_rows_without_their_resume_state(tmp_path, export_results):
    out, dest = tmp_path / "study", tmp_path / "commit"
    rng = np.random.default_rng(1)
    for row in ("adversary", "cone"):
        folder = out / "seed0" / row
        (folder / "heldout").mkdir(parents=True)
        (folder / "tb").mkdir()
        MLPPolicy.random(5, 2, rng).save(folder / "chaser.npz")
        MLPPolicy.random(3, 2, rng).save(folder / "heldout" / "gen1_escapee0.npz")
        (folder / "checkpoint.npz").write_bytes(b"resume state")
    status = {"robot": "agile", "seed": 0, "runs": {
        "adversary": {"algo": "cmaes-adversarial", "finished": True, "env_steps": 10, "wall_clock_s": 1.0},
        "cone": {"algo": "cmaes-cone", "finished": False, "env_steps": 5, "wall_clock_s": 0.5}}}  # fmt: skip
    (out / "seed0" / "reproduce.json").write_text(json.dumps(status))
    _write(out, "pi_adversary", 0)
    entries = export_results.export_study(out, dest, "chase-escape study", "test machine")
    copied = sorted(str(p.relative_to(dest)) for p in dest.rglob("*") if p.is_file())
    assert copied == ["evaluations/pi_adversary_seed0.json", "seed0/adversary/chaser.npz",
                      "seed0/adversary/heldout/gen1_escapee0.npz", "seed0/reproduce.json"]  # fmt: skip
    assert [(e["role"], e["robot"], e["trainer"]) for e in entries] == [
        ("chaser", "agile", "cmaes-adversarial"), ("escapee", "dotbot", "cmaes-adversarial")]  # fmt: skip
    # the committed record names each row's folder in the commit, not the machine's run folder
    record = json.loads((dest / "seed0" / "reproduce.json").read_text())
    assert {r: run["folder"] for r, run in record["runs"].items()} == {
        "adversary": str(dest / "seed0" / "adversary"), "cone": str(dest / "seed0" / "cone")}  # fmt: skip
    # a stopped study's unfinished row travels with its resume state, so that it continues
    again = export_results.export_study(out, dest, "chase-escape study", "test machine", in_progress=True)
    cone = dest / "seed0" / "cone"
    copied = sorted(str(p.relative_to(cone)) for p in cone.rglob("*") if p.is_file())
    assert copied == ["chaser.npz", "checkpoint.npz", "heldout/gen1_escapee0.npz"]
    assert again == entries  # no manifest entry for an unfinished row
    # the next seed's first row is training: no reproduce.json yet
    first = out / "seed1" / "adversary"
    first.mkdir(parents=True)
    (first / "checkpoint.npz").write_bytes(b"resume state")
    assert export_results.export_study(out, dest, "chase-escape study", "test machine") == entries
    assert not (dest / "seed1").exists()
    export_results.export_study(out, dest, "chase-escape study", "test machine", in_progress=True)
    assert sorted(p.name for p in (dest / "seed1").rglob("*")) == ["adversary", "checkpoint.npz"]


def test_export_gives_the_actor_critic_rows_their_own_settings_and_updates(tmp_path, export_results):
    out = tmp_path / "study"
    folder = out / "seed0" / "maddpg"
    folder.mkdir(parents=True)
    rng = np.random.default_rng(2)
    MLPPolicy.random(5, 2, rng).save(folder / "chaser.npz")
    MLPPolicy.random(3, 2, rng).save(folder / "escapee.npz")
    run = {"algo": "maddpg", "finished": True, "env_steps": 700, "updates": 350, "wall_clock_s": 2.0}
    status = {"robot": "agile", "seed": 0, "runs": {"maddpg": run}, "actor_critic_overrides": ["num_envs=16"]}
    (out / "seed0" / "reproduce.json").write_text(json.dumps(status))
    (folder / "run.json").write_text(json.dumps({"algo": "maddpg", "config": {"mode": "escape"}}))
    entries = export_results.export_study(out, tmp_path / "commit", "chase-escape study", "test machine")
    assert [(e["role"], e["preset"], e["env_steps"], e["updates"]) for e in entries] == [
        ("chaser", "maddpg defaults, escape mode + num_envs=16", 700, 350),
        ("escapee", "maddpg defaults, escape mode + num_envs=16", 700, 350),
    ]


def test_a_variant_is_compared_with_every_row_in_pi_adversarys_place(tmp_path):
    for seed, (adv, cone, pfsp) in enumerate([(70.0, 60.0, 90.0), (80.0, 65.0, 85.0), (75.0, 50.0, 95.0)]):
        _write(tmp_path, "pi_adversary", seed, unseen_pooled=adv)
        _write(tmp_path, "pi_cone", seed, unseen_pooled=cone)
        _write(tmp_path, "pi_adversary_pfsp", seed, unseen_pooled=pfsp)
    text = study.aggregate(tmp_path, reps=300)
    summary = json.loads((tmp_path / "aggregate.json").read_text())
    pooled = {r["row"]: r for r in summary["variant_tables"]["pi_adversary_pfsp"]["unseen_pooled"]}
    assert pooled["pi_cone"]["p_pi_adversary_pfsp_better"] == 1.0  # every variant seed above every cone seed
    assert pooled["pi_adversary"]["p_pi_adversary_pfsp_better"] == 1.0
    assert {r["row"]: r["mean"] for r in summary["tables"]["unseen_pooled"]}["pi_adversary_pfsp"] == 90.0
    assert "### pi_adversary_pfsp in pi_adversary's place" in text
    assert "| unseen_pooled | pi_cone | 1.00 [1.00, 1.00] |" in text
    # without a variant's results the aggregate is as before: no such section
    for p in (tmp_path / "evaluations").glob("pi_adversary_pfsp_*"):
        p.unlink()
    study.aggregate(tmp_path, reps=300)
    assert "variant_tables" not in json.loads((tmp_path / "aggregate.json").read_text())


@pytest.mark.slow
def test_the_study_trains_tests_and_exports_a_variant_beside_a_seeds_rows(tmp_path, export_results):
    """A seed whose rows have finished (a random pi_adversary with its held-out set stands in for
    them): ``variants=["pfsp"]`` trains pi_adversary again with PFSP sampling at the study's
    preset, tests it as the rows are tested, on the pooled set too, and exports it."""
    out, rng = tmp_path / "study", np.random.default_rng(4)
    adversary = out / "seed0" / "adversary"
    (adversary / "heldout").mkdir(parents=True)
    MLPPolicy.random(5, 2, rng, 0.5, metadata={"robot": "agile", "role": "chaser"}).save(adversary / "chaser.npz")
    for k in range(2):
        MLPPolicy.random(3, 2, rng, 0.5, metadata={"robot": "dotbot", "role": "escapee"}).save(
            adversary / "heldout" / f"gen2_escapee{k}.npz"
        )
    from chase_escape_baselines.experiments import reproduce

    done = {"algo": "cmaes-adversarial", "finished": True, "env_steps": 1, "wall_clock_s": 1.0}
    rows = {row: done for row in (*reproduce.CMAES_ROWS, *reproduce.ACTOR_CRITIC_ROWS)}
    for row in rows:
        (out / "seed0" / row).mkdir(exist_ok=True)
    (out / "seed0" / "reproduce.json").write_text(json.dumps({"robot": "agile", "seed": 0, "runs": rows}))
    tiny = ["chase_iterations=1,2,2", "escape_iterations=1", "chaser_popsize=4", "escapee_popsize=4",
            "chase_rollouts=2", "max_steps=50", "eval_episodes=1", "executor=serial"]  # fmt: skip
    br = BestResponseConfig(escapees=1, popsize=4, iterations=1, test_episodes=2, hidden=(8,))
    with pytest.raises(ValueError, match=r"variants: expected some of \['escape_mode', 'pfsp'\], got \['league'\]"):
        study.run_study(out, seeds=[0], overrides=tiny, variants=["league"])
    run = {"overrides": tiny, "episodes": 1, "best_response": br, "workers": 1, "variants": ["pfsp"]}
    study.run_study(out, seeds=[0], **run, variant_seeds=[1])  # the variant trains on seed 1 only: not here
    assert (
        not study.variant_folder(out, "pfsp", 0).exists() and (out / "evaluations" / "pi_adversary_seed0.json").exists()
    )
    study.run_study(out, seeds=[0], **run)
    folder = study.variant_folder(out, "pfsp", 0)
    record = json.loads((folder / "reproduce.json").read_text())
    assert "ensemble_sampling=pfsp" in record["overrides"] and record["runs"]["adversary"]["finished"]
    log = [json.loads(line) for line in (folder / "adversary" / "metrics.jsonl").read_text().splitlines()]
    assert all(("pfsp_weights" in r) == (r["kind"] == "chase" and r["generation"] > 1) for r in log)
    result = json.loads((out / "evaluations" / "pi_adversary_pfsp_seed0.json").read_text())
    assert result["row"] == "pi_adversary_pfsp" and result["pooled_seeds"] == [0]
    assert {"unseen_own", "sine", "sine_fast", "best_response_held", "unseen_scripted"} <= set(result)
    per_family = result["unseen_scripted_per_family"]
    assert list(per_family) == list(study.SCRIPTED_UNSEEN) == result["scripted_families"]
    assert result["unseen_scripted"] == pytest.approx(sum(f["catch_rate"] for f in per_family.values()) / 5)
    entries = export_results.export_study(out, tmp_path / "commit", "chase-escape study", "test machine")
    variant = [e for e in entries if e["name"].startswith("claim study, variant pfsp, seed 0, adversary: ")]
    assert variant and all("VARIANTS['pfsp']" in e["preset"] for e in variant)
    assert (tmp_path / "commit" / "variants" / "pfsp" / "seed0" / "adversary" / "chaser.npz").exists()
