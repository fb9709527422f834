"""SB3 PPO / SAC chasers: they train through ChaserEnv and export exactly to the MLPPolicy format."""

from __future__ import annotations

import numpy as np
import pytest

from chase_escape import MLPPolicy, evaluate
from chase_escape_baselines.algorithms import default_config, make_algorithm


@pytest.mark.slow
@pytest.mark.parametrize("algo,steps", [("sb3-ppo", 2048), ("sb3-sac", 300)])  # PPO rolls out 2048 steps at a time
def test_sb3_trains_exports_and_resumes(tmp_path, algo, steps):
    cfg = default_config(algo).override([f"total_steps={2 * steps}", f"chunk_steps={steps}", "eval_episodes=2",
                                         "escapees=static,flee"])  # fmt: skip
    if algo == "sb3-ppo":
        cfg = cfg.override(["n_envs=1"])
    trainer = make_algorithm(algo, cfg, tmp_path / algo)
    assert trainer.train(max_iterations=1) is False
    policy = trainer.policies()["chaser"]
    obs = np.random.default_rng(0).normal(size=(32, 5)).astype(np.float32)
    sb3_actions, _ = trainer.model.predict(obs, deterministic=True)
    assert policy.act(obs) == pytest.approx(sb3_actions, abs=1e-5)
    trainer.close()
    again = make_algorithm(algo, cfg, tmp_path / algo, resume=True)
    assert again.steps >= steps and again.train() is True
    assert again.steps >= 2 * steps and len(again.log) == 2
    saved = MLPPolicy.load(tmp_path / algo / "chaser.npz", robot="unicycle")
    ev = evaluate({"chaser": "unicycle", "scenario": "learned", "max_steps": 50, "action_repeat": 10}, saved, "flee", 2)
    assert ev.summary["episodes"] == 2
    again.close()
