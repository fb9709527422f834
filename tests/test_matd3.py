"""MATD3 / MADDPG: the target computation, export to the shared policy format, learning, resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from chase_escape import MLPPolicy, evaluate
from chase_escape_baselines.actor_critic.learner import actor_to_policy
from chase_escape_baselines.actor_critic.trainer import MADDPG_SETTINGS, MATD3Trainer, config_for

FAST = {"escapee_learns": False, "scenario": "cone", "learning_starts": 1000, "updates_per_step": 1.0,
        "eval_every": 1000, "eval_episodes": 5}  # fmt: skip


def _trainer(tmp_path, algo="matd3", **kw):
    return MATD3Trainer(algo, config_for(algo, **{**FAST, **kw}), tmp_path / algo)


def _batch(trainer, n=8):
    dims = trainer.state.learner.dims
    g = torch.Generator().manual_seed(0)
    b = {"state": torch.randn(n, dims["state"], generator=g), "next_state": torch.randn(n, dims["state"], generator=g),
         "done": torch.zeros(n, 1)}  # fmt: skip
    for a in ("chaser_0", "escapee_0"):
        b[f"next_obs_{a}"] = torch.randn(n, dims[f"obs_{a}"], generator=g)
        b[f"rew_{a}"] = torch.ones(n, 1)
        b[f"next_act_{a}"] = torch.zeros(n, dims[f"act_{a}"])
    return b


def test_matd3_target_takes_the_twin_minimum(tmp_path):
    tr = _trainer(tmp_path, gamma=0.5)
    nets = tr.state.learner.nets["chaser_0"]
    with torch.no_grad():  # critic targets that output constants 4 and 2, whatever the input
        for target, value in zip(nets.critic_targets, (4.0, 2.0)):
            for p in target.parameters():
                p.zero_()
            target[-1].bias.fill_(value)
    batch = _batch(tr)
    batch["done"][0] = 1.0
    y = tr.state.learner.td_target("chaser_0", batch, {"chaser_0": torch.zeros(8, 2), "escapee_0": torch.zeros(8, 2)})
    assert y[0].item() == pytest.approx(1.0)  # done: the reward alone
    assert y[1:].flatten().tolist() == pytest.approx([1.0 + 0.5 * 2.0] * 7)  # r + gamma min(4, 2)
    tr.close()


def test_target_policy_smoothing_is_clipped_noise(tmp_path):
    tr = _trainer(tmp_path, target_noise=0.2, target_noise_clip=0.3)
    learner = tr.state.learner
    obs = torch.zeros(1000, learner.dims["obs_chaser_0"])
    clean = learner.nets["chaser_0"].actor_target(obs)
    smoothed = learner.target_actions("chaser_0", obs)
    delta = smoothed - clean.clamp(-1, 1)
    assert delta.abs().max() <= 0.3 + 1e-6 and delta.std() > 0.1
    big = learner.target_actions("chaser_0", obs, noise=torch.full_like(clean, 5.0))  # clipped, then [-1, 1]
    assert torch.allclose(big, (clean + 0.3).clamp(-1, 1))
    tr.close()
    maddpg = _trainer(tmp_path, algo="maddpg")
    m = maddpg.state.learner
    assert (m.cfg.n_critics, m.cfg.target_noise, m.cfg.policy_delay) == (1, 0.0, 1) == tuple(MADDPG_SETTINGS.values())
    assert len(m.nets["chaser_0"].critics) == 1
    assert torch.equal(m.target_actions("chaser_0", obs), m.nets["chaser_0"].actor_target(obs).clamp(-1, 1))
    maddpg.close()


def test_exported_actor_matches_torch_and_survives_save_load(tmp_path):
    tr = _trainer(tmp_path)
    actor = tr.state.learner.nets["chaser_0"].actor
    policy = actor_to_policy(actor, {"robot": "unicycle", "role": "chaser"})
    obs = np.random.default_rng(0).normal(size=(16, 5))
    with torch.no_grad():
        expected = actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()
    assert policy.act(obs) == pytest.approx(expected, abs=1e-5)
    loaded = MLPPolicy.load(policy.save(tmp_path / "c.npz"), robot="unicycle")
    assert np.array_equal(loaded.act(obs), policy.act(obs))
    tr.close()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["maddpg", "matd3"])
def test_learns_to_catch_a_fleeing_target_on_the_agile_chaser_without_falling(tmp_path, algo):
    """The chaser alone learns, in escape mode (the actor-critic rows' protocol), against ``flee``
    at 0.5 m/s on the agile chaser, 40 000 env steps in 16 batched games; tested in 20-s episodes
    under the tests' rule (a fall ends the episode). Measured on seeds 0-2, for both algorithms:
    caught 100 / 30 / 100 %, no falls, against the random-init actors' 0 / 0 / 10 %."""
    from chase_escape.policies.escapees import FleeEscapee, register_escapee, unregister_escapee

    register_escapee("test_flee_half_speed", lambda: FleeEscapee(speed=0.5))
    try:
        cfg = config_for(algo, chaser="agile", escapee_learns=False, escapee="test_flee_half_speed", mode="escape",
                         total_steps=40_000, num_envs=16, batch_size=128, eval_every=10**6, seed=0)  # fmt: skip
        tr = MATD3Trainer(algo, cfg, tmp_path / algo)
        try:
            initial = tr.policies()["chaser"]
            assert tr.train() is True and tr.state.steps == 40_000
            test = {"chaser": "agile", "scenario": "learned", "mode": "chase", "max_steps": 1000, "action_repeat": 10}
            before = evaluate(test, initial, "test_flee_half_speed", episodes=20, seed=123).summary
            after = evaluate(test, tr.policies()["chaser"], "test_flee_half_speed", episodes=20, seed=123).summary
        finally:
            tr.close()
    finally:
        unregister_escapee("test_flee_half_speed")
    assert after["catch_rate"] >= 50.0 and after["catch_rate"] >= before["catch_rate"] + 40.0
    assert after["fall_rate"] <= 10.0


@pytest.mark.parametrize("num_envs", [0, 2])
def test_resume_continues_exactly(tmp_path, num_envs):
    kw = {"episodes": 4 * max(1, num_envs), "learning_starts": 300, "max_steps": 100, "num_envs": num_envs}
    whole = MATD3Trainer("matd3", config_for("matd3", **{**FAST, **kw}), tmp_path / "whole")
    whole.train()
    part = MATD3Trainer("matd3", config_for("matd3", **{**FAST, **kw}), tmp_path / "part")
    assert part.train(max_iterations=2) is False
    part.close()
    again = MATD3Trainer("matd3", config_for("matd3", **{**FAST, **kw}), tmp_path / "part", resume=True)
    assert again.train() is True

    def rows(d):
        return [{k: v for k, v in json.loads(line).items() if "seconds" not in k and k != "charts/SPS"}
                for line in (d / "metrics.jsonl").read_text().splitlines()]  # fmt: skip

    assert rows(tmp_path / "part") == rows(tmp_path / "whole")
    a = whole.policies()["chaser"].get_params()
    b = again.policies()["chaser"].get_params()
    assert np.array_equal(a, b)


def _full_speed_full_turn(trainer):
    """Fix the chaser's actor at full speed and full turn rate, which tips the agile chaser over."""
    with torch.no_grad():
        last = trainer.state.learner.nets["chaser_0"].actor[-2]
        last.weight.zero_()
        last.bias.fill_(5.0)


def test_budget_counts_env_steps_whatever_the_episode_lengths(tmp_path):
    # the actor plays (learning_starts=0) but is never updated (updates_per_step=0)
    kw = {"chaser": "agile", "escapee": "flee", "scenario": "learned", "learning_starts": 0, "updates_per_step": 0.0,
          "total_steps": 750}  # fmt: skip
    tr = _trainer(tmp_path, **kw)
    _full_speed_full_turn(tr)
    assert tr.train() is True
    lengths = [row["steps"] for row in tr.state.log]
    assert tr.state.steps == sum(lengths) == tr.state.buffer.size == 750
    assert len(lengths) > 20 and max(lengths) < 50  # a fall ends each episode within a second
    tr.close()
    full = _trainer(tmp_path / "escape", **kw, mode="escape")  # a fall no longer ends the episode
    _full_speed_full_turn(full)
    full.train()
    assert full.state.steps == 750 and [row["steps"] for row in full.state.log] == [200, 200, 200, 150]
    assert full.state.buffer.data["state"][199, 5] == 1.0  # the agile state's fallen flag
    full.close()


def test_config_refuses_no_budget_an_unknown_mode_and_a_batched_laikago():
    with pytest.raises(ValueError, match="at least one budget"):
        config_for("matd3", total_steps=0, episodes=0, max_seconds=0)
    with pytest.raises(ValueError, match=r"mode: expected one of \('chase', 'escape'\), got 'run'"):
        config_for("matd3", mode="run")
    with pytest.raises(ValueError, match="num_envs=4: the batched game has the kinematic chasers"):
        config_for("maddpg", chaser="laikago", num_envs=4)


@pytest.mark.parametrize("algo,escapee_learns", [("matd3", False), ("maddpg", True)])
def test_one_batched_game_stores_what_the_single_env_stores(tmp_path, algo, escapee_learns):
    """``num_envs=1`` (the batched game through ``play_batch``) against ``num_envs=0`` (the single
    env through ``play``): the same transitions in the buffer and the same weights after updates."""
    runs = []
    for n in (0, 1):
        task = {"chaser": "agile", "escapee": "flee", "escapee_learns": escapee_learns, "eval_every": 10**6}
        cfg = config_for(algo, **task, seed=3, num_envs=n, total_steps=700, learning_starts=200, batch_size=64,
                         eval_episodes=1)  # fmt: skip
        tr = MATD3Trainer(algo, cfg, tmp_path / f"n{n}")
        tr.train()
        buf = tr.state.buffer
        runs.append(({k: v[: buf.size].copy() for k, v in buf.data.items()}, tr.state.learner.updates,
                     [row["steps"] for row in tr.state.log], tr.policies()["chaser"].get_params()))  # fmt: skip
        tr.close()
    (single, updates, lengths, params), (batched, b_updates, b_lengths, b_params) = runs
    assert min(lengths) < 200 and updates > 200  # falls ended episodes; learning ran
    assert (updates, lengths) == (b_updates, b_lengths)
    for key in single:
        assert np.array_equal(single[key], batched[key]), key
    assert np.array_equal(params, b_params)


def test_batched_rounds_store_every_episode_of_the_batch(tmp_path):
    cfg = config_for("matd3", chaser="unicycle", escapee="flee", escapee_learns=False, num_envs=8, total_steps=2003,
                     learning_starts=10**6, max_steps=100, eval_every=10**6, eval_episodes=1)  # fmt: skip
    tr = MATD3Trainer("matd3", cfg, tmp_path / "b")
    assert tr.train() is True
    s = tr.state
    # the unicycle cannot fall: every round is 8 episodes of 100 steps, the budget cuts the third
    # inside a step (its 51st, of which 3 rows are stored)
    assert s.steps == s.buffer.size == 2003 and [row["steps"] for row in s.log] == [800, 800, 403]
    done = s.buffer.data["done"][: s.buffer.size]
    assert not done.any()  # time limits are truncations: the critic bootstraps through them
    # each episode's next actions are its own following actions (row k of a step is episode k)
    act, next_act = s.buffer.data["act_chaser_0"], s.buffer.data["next_act_chaser_0"]
    assert np.array_equal(next_act[:8], act[8:16]) and np.array_equal(next_act[792:800], act[792:800])
    tr.close()


def test_evaluations_use_the_tests_fall_rule_whatever_the_training_mode(tmp_path):
    from chase_escape_baselines.common.run_folder import eval_metrics

    tr = _trainer(tmp_path, chaser="agile", escapee="flee", scenario="learned", mode="escape", total_steps=10)
    _full_speed_full_turn(tr)  # it falls in every episode
    chaser = tr.policies()["chaser"]
    kw = {**tr.cfg.env_kwargs(), "mode": "chase"}
    chase = eval_metrics(evaluate(kw, chaser, "flee", episodes=3, seed=1_000_000).summary)
    lying = eval_metrics(evaluate({**kw, "mode": "escape"}, chaser, "flee", episodes=3, seed=1_000_000).summary)
    assert tr.evaluate(3) == chase != lying  # lying there for the rest of an episode costs progress
    tr.close()


def test_learning_curve_gives_each_agents_raw_line_its_legend_colour():
    from chase_escape_baselines.common.plots import actor_critic_figure

    log = [{"total_steps": 10 * i, "charts/episodic_return_chaser": float(i), "charts/episodic_return_escapee": -i}
           for i in range(30)]  # fmt: skip
    ax = actor_critic_figure(log, window=5).axes[0]
    raw, smooth = ax.lines[0::2], ax.lines[1::2]
    legend = {text.get_text().split()[0]: handle.get_color() for text, handle in
              zip(ax.get_legend().get_texts(), ax.get_legend().legend_handles)}  # fmt: skip
    assert [line.get_color() for line in raw] == [line.get_color() for line in smooth] == list(legend.values())
    assert len(set(legend.values())) == 2 and list(legend) == ["chaser", "escapee"]


def test_target_actor_off_takes_the_current_actor_and_grad_clipping_bounds_each_step(tmp_path):
    tr = _trainer(tmp_path, algo="maddpg", target_actor=False)
    learner = tr.state.learner
    nets = learner.nets["chaser_0"]
    with torch.no_grad():  # the current actor and its target now differ
        nets.actor[-2].bias.fill_(0.5)
    obs = torch.randn(16, learner.dims["obs_chaser_0"])
    assert torch.equal(learner.target_actions("chaser_0", obs), nets.actor(obs).clamp(-1, 1))
    assert not torch.equal(nets.actor(obs), nets.actor_target(obs))
    tr.close()

    def moved(max_grad_norm, name):
        t = MATD3Trainer("maddpg", config_for("maddpg", **FAST, max_grad_norm=max_grad_norm), tmp_path / name)
        learner = t.state.learner
        batch = _batch(t, 64)
        batch["state"] = batch["state"][:, : learner.dims["state"]]
        for a in ("chaser_0", "escapee_0"):
            batch[f"obs_{a}"] = torch.randn(64, learner.dims[f"obs_{a}"])
            batch[f"act_{a}"] = torch.zeros(64, learner.dims[f"act_{a}"])
            batch[f"rew_{a}"] = torch.full((64, 1), 100.0)  # a large TD error: large gradients
        before = [p.detach().clone() for p in learner.nets["chaser_0"].critics.parameters()]
        learner.update(batch)
        t.close()
        return max((p.detach() - b).abs().max().item() for p, b in
                   zip(learner.nets["chaser_0"].critics.parameters(), before))  # fmt: skip

    # Adam's first step is about lr whatever the gradient's size; a gradient clipped to 1e-12 falls
    # below Adam's eps (1e-8), so that the step all but vanishes
    assert moved(0.0, "free") == pytest.approx(1e-3, rel=0.05)
    assert moved(1e-12, "clipped") < 1e-6


def test_time_to_catch_benchmark_evaluates_both_paths_at_the_same_env_steps_and_stops_at_target(tmp_path, load_script):
    bench = load_script("benchmarks/marl_time_to_catch.py")
    common = ["--seeds", "0", "--num-envs", "2", "--eval-every", "2", "--eval-episodes", "1", "--max-env-steps", "1200"]
    bench.main(["--out", str(tmp_path / "any"), "--target", "0", *common])  # the first evaluation reaches 0 %
    first = json.loads((tmp_path / "any" / "results.json").read_text())["results"]
    assert [(r["num_envs"], r["reached"], r["env_steps"]) for r in first] == [(0, True, 400), (2, True, 400)]
    bench.main(["--out", str(tmp_path / "none"), "--target", "101", *common])  # no evaluation reaches 101 %
    never = json.loads((tmp_path / "none" / "results.json").read_text())["results"]
    assert [(r["reached"], r["trained_env_steps"]) for r in never] == [(False, 1200), (False, 1200)]
    assert "| batched, N = 2 | 0 | no (by 1200) | - | - | - |" in (tmp_path / "none" / "results.md").read_text()
