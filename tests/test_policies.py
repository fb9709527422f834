"""The MLP policy: parameter count, forward pass, save / load."""

from __future__ import annotations

import numpy as np
import pytest

from chase_escape import MLPPolicy


def test_parameter_count_matches_the_paper_network():
    assert MLPPolicy(27, 12).num_params == 27 * 64 + 64 + 64 * 64 + 64 + 64 * 12 + 12 == 6732


def test_forward_is_three_tanh_layers_of_the_flat_vector():
    rng = np.random.default_rng(0)
    policy = MLPPolicy.random(5, 2, rng, scale=0.5, hidden=(4, 3))
    flat = policy.get_params()
    w1, b1 = flat[:20].reshape(5, 4), flat[20:24]
    w2, b2 = flat[24:36].reshape(4, 3), flat[36:39]
    w3, b3 = flat[39:45].reshape(3, 2), flat[45:47]
    obs = rng.normal(size=5)
    expected = np.tanh(np.tanh(np.tanh(obs @ w1 + b1) @ w2 + b2) @ w3 + b3)
    assert policy.act(obs) == pytest.approx(expected)
    batch = rng.normal(size=(7, 5))
    assert policy.act(batch)[3] == pytest.approx(policy.act(batch[3]))


def test_save_load_gives_identical_actions(tmp_path):
    policy = MLPPolicy.random(27, 12, np.random.default_rng(1), metadata={"robot": "laikago", "role": "chaser"})
    path = policy.save(tmp_path / "chaser.npz", d_min=0.5, scenario="cone")
    loaded = MLPPolicy.load(path, robot="laikago", role="chaser", obs_dim=27)
    obs = np.random.default_rng(2).normal(size=(10, 27))
    assert np.array_equal(loaded.act(obs), policy.act(obs))
    assert loaded.metadata == {"robot": "laikago", "role": "chaser", "d_min": 0.5, "scenario": "cone"}
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic write left no temp file


def test_loading_a_policy_for_another_robot_is_a_clear_error(tmp_path):
    path = MLPPolicy(5, 2, metadata={"robot": "unicycle", "role": "chaser"}).save(tmp_path / "u.npz")
    with pytest.raises(ValueError, match=r"expected a policy with robot='laikago', found robot='unicycle'"):
        MLPPolicy.load(path, robot="laikago")
    with pytest.raises(ValueError, match=r"expected a policy with obs_dim=27, found obs_dim=5"):
        MLPPolicy.load(path, obs_dim=27)


def test_bad_parameters_are_rejected():
    policy = MLPPolicy(3, 2)
    with pytest.raises(ValueError, match=f"expected {policy.num_params} parameters, got 5"):
        policy.set_params(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        policy.set_params(np.full(policy.num_params, np.nan))


def test_forward_output_maps_the_speed_onto_zero_one_and_saves(tmp_path):
    """``tanh_forward``: the paper's forward-only dot-bot (v = 2 a0 in [0, 2] m/s), turn rate as tanh."""
    rng = np.random.default_rng(3)
    paper = MLPPolicy.random(3, 2, rng, 1.0)
    forward = MLPPolicy(3, 2, paper.hidden, paper.get_params(), output="tanh_forward")
    obs = rng.normal(0.0, 3.0, (200, 3))
    a, f = paper.act(obs), forward.act(obs)
    np.testing.assert_array_equal(f[:, 0], 0.5 * (a[:, 0] + 1.0))
    np.testing.assert_array_equal(f[:, 1], a[:, 1])
    assert f[:, 0].min() >= 0.0 and a[:, 0].min() < 0.0  # this policy reverses with tanh, never forward
    loaded = MLPPolicy.load(forward.save(tmp_path / "e.npz"))
    assert loaded.output == "tanh_forward"
    np.testing.assert_array_equal(loaded.act(obs), f)
    with pytest.raises(ValueError, match="tanh_forward"):
        MLPPolicy(3, 2, output="forward")
