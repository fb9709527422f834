"""``init_chaser``: a CMA-ES run whose first chase stage starts from a saved chaser."""

from __future__ import annotations

import numpy as np
import pytest

from chase_escape import MLPPolicy
from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.cmaes.presets import preset
from chase_escape_baselines.common.base import RunError

SMALL = preset("smoke").override(["generations=1", "chase_iterations=3", "executor=serial", "obs_norm=true"])


def _prior(tmp_path):
    trainer = make_algorithm("cmaes-zigzag", SMALL, tmp_path / "prior")
    try:
        assert trainer.train() is True
    finally:
        trainer.close()
    return tmp_path / "prior" / "chaser.npz"


def test_a_warm_started_run_starts_its_first_chase_stage_at_the_saved_policy(tmp_path):
    path = _prior(tmp_path)
    saved = MLPPolicy.load(path)
    assert saved.obs_mean is not None and np.any(saved.get_params() != 0)
    cfg = SMALL.override([f"init_chaser={path}", "warm_sigma0=0.03"])
    trainer = make_algorithm("cmaes-circular", cfg, tmp_path / "warm")
    try:
        start = trainer.chaser_policy()
        assert np.array_equal(start.get_params(), saved.get_params())
        np.testing.assert_allclose(start.obs_mean, saved.obs_mean, rtol=0, atol=1e-12)
        np.testing.assert_allclose(start.obs_std, saved.obs_std, rtol=1e-12)
        trainer.train(max_iterations=1)
        first = trainer.state.chaser_cma
        assert first is not None and np.array_equal(first.args["x0"], saved.get_params())  # the first candidates' mean
        assert first.args["sigma0"] == 0.03  # warm_sigma0, as for a restart from a trained chaser
    finally:
        trainer.close()
    kept = MLPPolicy.load(tmp_path / "warm" / "init_chaser.npz")
    assert np.array_equal(kept.get_params(), saved.get_params()) and kept.metadata["source"] == str(path)
    # init_sigma0 overrides the first stage's step size
    again = make_algorithm("cmaes-circular", cfg.override(["init_sigma0=0.02"]), tmp_path / "warm2")
    try:
        again.train(max_iterations=1)
        assert again.state.chaser_cma is not None and again.state.chaser_cma.args["sigma0"] == 0.02
    finally:
        again.close()


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        (MLPPolicy(5, 2, metadata={"robot": "agile", "role": "chaser", "action_repeat": 1}),
         "robot 'unicycle' expected, 'agile' found"),
        (MLPPolicy(5, 2, (16,), metadata={"robot": "unicycle", "role": "chaser", "action_repeat": 1}),
         r"hidden \(64, 64\) expected, \(16,\) found"),
        (MLPPolicy(5, 2, metadata={"robot": "unicycle", "role": "chaser", "action_repeat": 4}),
         "action_repeat 1 expected, 4 found"),
    ],
)  # fmt: skip
def test_a_prior_of_another_robot_network_or_rate_is_refused_in_one_line(tmp_path, policy, message):
    policy.save(tmp_path / "other.npz")
    cfg = SMALL.override([f"init_chaser={tmp_path / 'other.npz'}"])
    with pytest.raises(RunError, match=f"init_chaser {tmp_path / 'other.npz'}: not a chaser this run can start from "
                                       f"\\(.*{message}"):  # fmt: skip
        make_algorithm("cmaes-circular", cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()  # refused before the run folder was made
    with pytest.raises(RunError, match="init_chaser: .*no such policy file"):
        make_algorithm("cmaes-circular", SMALL.override([f"init_chaser={tmp_path / 'none.npz'}"]), tmp_path / "run")
