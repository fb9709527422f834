"""The rollout API: returns, the symmetry term of Eq. 1, transitions, metrics and replays."""

from __future__ import annotations

import math

import numpy as np
import pytest

import chase_escape
from chase_escape import MLPPolicy, play, rollout
from chase_escape.core.metrics import summarize
from chase_escape.runtime.rollouts import symmetry_penalty


def test_symmetry_term_on_hand_built_unicycle_policies(make_env):
    env = make_env(chaser="unicycle", scenario="cone")
    obs, _ = env.reset(seed=0)

    def asymmetric(o):  # always turns left
        return np.array([0.2, 0.5])

    def symmetric(o):  # turns towards the target's side: mirror-equivariant
        return np.array([0.2, 0.3 * o[3]])

    # pi(s) = (0.2, 0.5); Psi_a(pi(Psi_s(s))) = (0.2, -0.5); commands differ by 1.5 * 1.0 rad/s
    assert symmetry_penalty(env, asymmetric, obs["chaser_0"], asymmetric(obs["chaser_0"])) == pytest.approx(1.5)
    assert symmetry_penalty(env, symmetric, obs["chaser_0"], symmetric(obs["chaser_0"])) == pytest.approx(0.0)


def test_symmetry_term_on_a_laikago_action(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    obs, _ = env.reset(seed=0)
    action = np.zeros(12)
    action[0] = 0.4  # FR abduction only; its mirror moves FL abduction instead

    def policy(o):
        return action

    # desired angles differ by 0.5 * 0.4 rad at indices 0 and 3
    expected = math.hypot(0.2, 0.2)
    assert symmetry_penalty(env, policy, obs["chaser_0"], action) == pytest.approx(expected)
    ep = rollout(env, policy, seed=0, symmetry_weight=0.01)
    ep_plain = rollout(env, policy, seed=0)
    assert ep.symmetry_penalty == pytest.approx(ep.length * 0.01 * expected)
    assert ep.returns["chaser_0"] == pytest.approx(ep_plain.returns["chaser_0"] - ep.symmetry_penalty)


def test_rollout_sums_the_env_rewards_and_counts(make_env):
    env = make_env(chaser="unicycle", scenario="cone")
    seen = []
    ep = rollout(env, "pursuit", "static", seed=3, on_step=seen.append, record=True)
    assert len(seen) == ep.length == 2000
    assert ep.returns["chaser_0"] == pytest.approx(sum(t.rewards["chaser_0"] for t in seen))
    assert ep.returns["escapee_0"] == pytest.approx(sum(t.rewards["escapee_0"] for t in seen))
    assert ep.catches == sum(t.infos["chaser_0"]["caught"] for t in seen) >= 2
    assert ep.outcome == "catch" and ep.first_catch_step is not None
    assert ep.mean_speed == pytest.approx(3.0)
    assert ep.mean_distance == pytest.approx(np.mean([t.infos["chaser_0"]["distance"] for t in seen]))
    assert ep.trajectory["chaser_pose"].shape == (2000, 3)


def test_play_yields_states_for_centralised_critics(make_env):
    env = make_env(chaser="unicycle", scenario="learned", max_steps=5)
    transitions = list(play(env, "pursuit", "flee", seed=0, with_state=True))
    assert len(transitions) == 5
    assert transitions[0].state.shape == env.state_space.shape
    assert np.array_equal(transitions[0].next_state, transitions[1].state)
    assert transitions[-1].truncations["chaser_0"]


def test_identical_seeds_replay_identically(make_env):
    env = make_env(chaser="laikago", scenario="learned", max_steps=300)
    policy = MLPPolicy.random(27, 12, np.random.default_rng(0))
    a = rollout(env, policy, "random", seed=5, record=True)
    rollout(env, policy, "random", seed=6)
    b = rollout(env, policy, "random", seed=5, record=True)
    assert a.returns == b.returns
    assert np.array_equal(a.trajectory["chaser_pose"], b.trajectory["chaser_pose"])


def test_outcomes_and_summary(make_env):
    env = make_env(chaser="laikago", scenario="cone", max_steps=400)
    falling = MLPPolicy.random(27, 12, np.random.default_rng(3), scale=2.0)  # flails and falls
    eps = [rollout(env, falling, seed=s) for s in range(3)] + [rollout(env, "stand", seed=0)]
    assert [e.outcome for e in eps] == ["fall", "fall", "fall", "escape"]
    s = summarize(eps)
    assert (s["fall_rate"], s["catch_rate"], s["escape_rate"]) == (75.0, 0.0, 25.0)


def test_unknown_chaser_policy_is_a_clear_error(make_env):
    with pytest.raises(TypeError, match="chaser policy: expected"):
        rollout(make_env(chaser="unicycle"), 42)


def test_sine_evaluation_matches_table_ii_metrics():
    ev = chase_escape.evaluate({"chaser": "unicycle", "scenario": "sine"}, "pursuit", episodes=4)
    assert ev.summary["catch_rate"] + ev.summary["fall_rate"] + ev.summary["escape_rate"] == 100.0
    assert all(e.outcome in ("catch", "escape") for e in ev.episodes)


def test_an_episode_spec_is_the_same_episode_as_its_fields():
    from chase_escape import EpisodeSpec

    env = chase_escape.parallel_env(chaser="unicycle", scenario="learned", max_steps=150)
    spec = EpisodeSpec("pursuit", "flee", seed=7, options={"d_min": 0.7})
    a = rollout(env, spec)
    b = rollout(env, "pursuit", "flee", seed=7, options={"d_min": 0.7})
    assert (a.returns, a.catches, a.length, a.escapee) == (b.returns, b.catches, b.length, "flee")
    steps = [t.rewards["chaser_0"] for t in chase_escape.play(env, spec)]
    assert sum(steps) == pytest.approx(a.returns["chaser_0"], abs=1e-12) and len(steps) == a.length
    with pytest.raises(TypeError, match="EpisodeSpec holds the whole episode"):
        rollout(env, spec, "static")
