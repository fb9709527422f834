"""The batched kinematic game: episode i of a batch is the single env's episode with seed i, on
every scenario, with catches, re-placements, time-outs and episodes ending at different steps."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from chase_escape import MLPPolicy, rollout
from chase_escape.core.records import EpisodeSpec
from chase_escape.core.rewards import CHASER_TERMS, ESCAPEE_TERMS
from chase_escape.core.scenarios import SCENARIOS
from chase_escape.envs.batched import BatchedGame, BatchedParallelEnv
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.escapees import MLPEscapee, NamedEscapee
from chase_escape.runtime.batched_rollout import rollout_batch
from chase_escape.runtime.executors import EpisodeTask, run_tasks
from chase_escape_baselines.algorithms import make_algorithm
from chase_escape_baselines.cmaes.presets import preset

#: numpy's vector exp / atan2 may round the last bit unlike ``math``'s (module docstring)
RETURN_TOLERANCE = 1e-9


def _mixed_population(n: int, rng: np.random.Generator) -> tuple[list, list]:
    chasers = [MLPPolicy.random(5, 2, rng, 0.5) if i % 2 else "pursuit" for i in range(n)]
    kinds = [None, "mlp", "flee", "random"]
    escapees = []
    for i in range(n):
        kind = kinds[i % 4]
        escapees.append(NamedEscapee(f"mlp{i}", MLPEscapee(MLPPolicy.random(3, 2, rng, 0.5))) if kind == "mlp"
                        else kind)  # fmt: skip
    return chasers, escapees


def _assert_same(single, batch):
    for a, b in zip(single, batch, strict=True):
        assert (a.length, a.catches, a.first_catch_step, a.fall_step, a.escaped, a.end_reason, a.escapee) == (
            b.length, b.catches, b.first_catch_step, b.fall_step, b.escaped, b.end_reason, b.escapee)  # fmt: skip
        for agent in a.returns:
            assert b.returns[agent] == pytest.approx(a.returns[agent], abs=RETURN_TOLERANCE)
        for field in ("symmetry_penalty", "mean_distance", "mean_speed", "mean_heading_error"):
            assert getattr(b, field) == pytest.approx(getattr(a, field), abs=RETURN_TOLERANCE)
        if a.obs_stats is not None:
            assert a.obs_stats[0] == b.obs_stats[0]
            np.testing.assert_allclose(b.obs_stats[1], a.obs_stats[1], atol=RETURN_TOLERANCE)
            np.testing.assert_allclose(b.obs_stats[2], a.obs_stats[2], atol=RETURN_TOLERANCE)


# ``straight`` and ``turn`` are ``Cone``s with other radii and angles (the same code paths as ``cone``)
@pytest.mark.parametrize("scenario", [*sorted(set(SCENARIOS) - {"straight", "turn"}), "learned-gains"])
def test_batch_equals_single_env_episode_by_episode(scenario):
    rng = np.random.default_rng(1)
    kw = {"chaser": "unicycle", "scenario": scenario, "max_steps": 1500 if scenario == "sine" else 1000}
    if scenario == "learned-gains":  # the heading discount on gains only (chase_escape.core.rewards)
        kw.update(scenario="learned", progress_discount="gains")
    chasers, escapees = _mixed_population(12, rng)
    seeds = list(range(40, 52))
    options = [{"d_min": 0.5 + 0.1 * (i % 3)} for i in range(12)]
    env = ChaseEscapeEnv(**kw)
    single = [rollout(env, c, e, s, o, symmetry_weight=0.01, obs_stats=True)
              for c, e, s, o in zip(chasers, escapees, seeds, options)]  # fmt: skip
    batch = rollout_batch(kw, chasers, escapees, seeds, options, symmetry_weight=0.01, obs_stats=True)
    _assert_same(single, batch)
    if scenario == "learned-gains":  # the option changes the returns, not the episodes
        paper = rollout_batch(dict(kw, progress_discount="paper"), chasers, escapees, seeds, options)
        assert [e.length for e in paper] == [e.length for e in batch]
        assert sum(p.returns["chaser_0"] > b.returns["chaser_0"] + 1e-6 for p, b in zip(paper, batch)) >= 3
    lengths = {e.length for e in single}
    if scenario == "sine":  # catches and escapes end episodes at different steps within the batch
        assert len(lengths) > 3 and {e.end_reason.split(" at ")[0] for e in single} >= {
            "escapee caught",
            "escapee escaped",
        }
    elif scenario == "unseen":  # a catch ends the episode; a time-out is an escape
        assert len(lengths) > 1 and any(e.end_reason.startswith("escapee caught") for e in single)
        assert all(e.escaped for e in single if e.end_reason.startswith("time limit"))
    else:
        assert lengths == {1000} and all(e.end_reason == "time limit at step 1000" for e in single)
        assert sum(e.catches for e in single) >= 2  # catches with re-placement inside the batch
    env.close()


def test_episodes_sharing_one_stateful_escapee_object_do_not_mix_its_state():
    from chase_escape.runtime.evaluation import resolve_escapee

    shared = resolve_escapee("random")  # one object for every episode, as evaluate() passes it
    kw = {"chaser": "unicycle", "scenario": "learned", "max_steps": 600}
    env = ChaseEscapeEnv(**kw)
    single = [rollout(env, "pursuit", shared, seed) for seed in range(6)]
    _assert_same(single, rollout_batch(kw, ["pursuit"] * 6, [shared] * 6, list(range(6))))


def test_a_chaser_callable_with_a_wrong_action_gets_the_single_envs_error():
    kw = {"chaser": "unicycle", "scenario": "cone", "max_steps": 20}
    with pytest.raises(ValueError, match=r"chaser_0: expected an action of shape \(2,\), got shape \(3,\)"):
        rollout_batch(kw, [lambda obs: np.zeros(3)], [None], [0])


def test_the_executors_batch_kinematic_tasks_and_give_the_single_env_episodes():
    rng = np.random.default_rng(2)
    kw = {"chaser": "unicycle", "scenario": "learned", "max_steps": 300}
    chasers, escapees = _mixed_population(8, rng)
    batched = [EpisodeTask(kw, EpisodeSpec(c, e, 100 + i)) for i, (c, e) in enumerate(zip(chasers, escapees))]
    laikago = EpisodeTask(
        {"chaser": "laikago", "scenario": "cone", "max_steps": 20}, EpisodeSpec(MLPPolicy(27, 12), None, 5)
    )
    plain = [
        EpisodeTask(kw, EpisodeSpec(c, e, 100 + i), batched=False) for i, (c, e) in enumerate(zip(chasers, escapees))
    ]
    assert all(t.batch_key() is not None for t in batched) and laikago.batch_key() is None
    assert all(t.batch_key() is None for t in plain)
    mixed = run_tasks([batched[0], laikago, *batched[1:]])
    assert mixed[1].length == 20  # the Laikago task ran on its own, in its place
    _assert_same(run_tasks(plain), [mixed[0], *mixed[2:]])


@pytest.mark.slow
def test_cmaes_training_is_the_same_batched_or_not(tmp_path):
    rows = {}
    for batched in (True, False):
        cfg = preset("smoke", batched=batched)
        trainer = make_algorithm("cmaes-adversarial", cfg, tmp_path / str(batched))
        trainer.train()
        trainer.close()
        rows[batched] = trainer.state.log
        params = trainer.state.chaser_params
        rows[f"params{batched}"] = params
    # CMA-ES ranks candidates: fitness equal to ~1e-15 gives the same ranking, so the same run
    np.testing.assert_array_equal(rows["paramsTrue"], rows["paramsFalse"])
    for a, b in zip(rows[True], rows[False], strict=True):
        key = "charts/fitness_mean" if a["kind"] == "chase" else "charts/escapee_fitness_mean"
        assert a[key] == pytest.approx(b[key], abs=RETURN_TOLERANCE)
        assert a["charts/catches"] == b["charts/catches"] and a["steps"] == b["steps"]


def test_batched_parallel_env_rows_are_single_env_episodes():
    kw = {"chaser": "unicycle", "scenario": "learned", "max_steps": 120}
    benv = BatchedParallelEnv(4, **kw)
    obs, infos = benv.reset(seed=7)
    assert obs["chaser_0"].shape == (4, 5) and obs["escapee_0"].shape == (4, 3) and infos["chaser_0"]["active"].all()
    singles = [ChaseEscapeEnv(**kw) for _ in range(4)]
    s_obs = [e.reset(seed=7 + i)[0] for i, e in enumerate(singles)]
    for i in range(4):
        np.testing.assert_array_equal(obs["chaser_0"][i], s_obs[i]["chaser_0"])
    rng = np.random.default_rng(0)
    totals, s_totals = np.zeros(4), np.zeros(4)
    while benv.agents:
        acts = {"chaser_0": rng.uniform(-1, 1, (4, 2)), "escapee_0": rng.uniform(-1, 1, (4, 2))}
        obs, rew, term, trunc, infos = benv.step(acts)
        totals += rew["chaser_0"]
        for i, env in enumerate(singles):
            if env.agents:
                _, r, _, tr, _ = env.step({a: acts[a][i] for a in acts})
                s_totals[i] += r["chaser_0"]
                assert tr["chaser_0"] == trunc["chaser_0"][i]
    np.testing.assert_allclose(totals, s_totals, atol=RETURN_TOLERANCE)
    assert trunc["chaser_0"].all() and not term["chaser_0"].any() and not infos["chaser_0"]["active"].any()
    with pytest.raises(RuntimeError, match="every episode of the batch is over"):
        benv.step(acts)


@pytest.mark.parametrize("chaser", ["unicycle", "agile"])
def test_batched_infos_have_the_single_envs_keys_and_values(chaser):
    kw = {"chaser": chaser, "scenario": "learned", "max_steps": 60}
    benv, single = BatchedParallelEnv(2, **kw), ChaseEscapeEnv(**kw)
    benv.reset(seed=[3, 4])
    single.reset(seed=3)
    rng = np.random.default_rng(2)
    for _ in range(30):
        acts = {"chaser_0": rng.uniform(-1, 1, (2, 2)), "escapee_0": rng.uniform(-1, 1, (2, 2))}
        *_, infos = benv.step(acts)
        *_, s_infos = single.step({a: acts[a][0] for a in acts})
        batch, one = infos["escapee_0"], s_infos["escapee_0"]
        assert set(batch) - {"active"} == set(one) - {*CHASER_TERMS, *ESCAPEE_TERMS}
        for key in set(batch) - {"active"}:
            np.testing.assert_allclose(np.asarray(batch[key][0], dtype=float), np.asarray(one[key], dtype=float),
                                       atol=RETURN_TOLERANCE, err_msg=key)  # fmt: skip
    single.close()


def test_batched_api_bad_input_gets_the_single_envs_errors_and_stays_usable():
    benv = BatchedParallelEnv(3, chaser="unicycle", scenario="cone", max_steps=50)
    benv.reset(seed=0)
    good = {"chaser_0": np.zeros((3, 2)), "escapee_0": np.zeros((3, 2))}
    with pytest.raises(ValueError, match=r"chaser_0: expected actions of shape \(3, 2\) \(one row per episode\), "
                                         r"got \(2, 2\)"):  # fmt: skip
        benv.step({**good, "chaser_0": np.zeros((2, 2))})
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"escapee_0: expected finite action values, got \[nan, 0.0\] in episode 1"):
        benv.step({**good, "escapee_0": bad})
    with pytest.raises(KeyError, match=r"missing \['escapee_0'\], unknown \['escape'\]"):
        benv.step({"chaser_0": good["chaser_0"], "escape": good["escapee_0"]})
    with pytest.raises(TypeError, match="chaser_0: expected real-valued actions"):
        benv.step({**good, "chaser_0": np.full((3, 2), "a")})
    with pytest.raises(ValueError, match="expected 3 seeds"):
        benv.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="kinematic chaser"):
        BatchedParallelEnv(2, chaser="laikago")
    obs, *_ = benv.step(good)  # still usable after every error
    assert obs["chaser_0"].shape == (3, 5) and benv.game.steps.tolist() == [1, 1, 1]


@pytest.mark.parametrize("escapee", [["static", "flee"], "learned"])
def test_chaser_vector_env_is_sync_vector_env_of_chaser_envs(escapee):
    import gymnasium as gym

    from chase_escape import ChaserEnv
    from chase_escape.single_agent.vector import ChaserVectorEnv

    rng = np.random.default_rng(3)
    if escapee == "learned":
        escapee = [NamedEscapee(f"mlp{k}", MLPEscapee(MLPPolicy.random(3, 2, rng, 0.5))) for k in range(2)]
    kw = {"chaser": "unicycle", "max_steps": 60, "escapee": escapee}
    ours = ChaserVectorEnv(4, **kw)
    ref = gym.vector.SyncVectorEnv([lambda: ChaserEnv(**kw)] * 4, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    obs, _ = ours.reset(seed=11)
    ref_obs, _ = ref.reset(seed=11)
    np.testing.assert_array_equal(obs, ref_obs)
    ends = 0
    for _ in range(150):  # several autoresets per row
        action = rng.uniform(-1, 1, (4, 2))
        obs, rew, term, trunc, info = ours.step(action)
        ref_obs, ref_rew, ref_term, ref_trunc, ref_info = ref.step(action)
        np.testing.assert_allclose(obs, ref_obs, atol=1e-5)
        np.testing.assert_allclose(rew, ref_rew, atol=RETURN_TOLERANCE)
        assert (term == ref_term).all() and (trunc == ref_trunc).all()
        if "final_obs" in ref_info:
            mask = ref_info["_final_obs"]
            assert (info["_final_obs"] == mask).all()
            np.testing.assert_allclose(info["final_obs"][mask], np.stack(ref_info["final_obs"][mask]), atol=1e-5)
            ends += int(mask.sum())
    assert ends >= 8
    with pytest.raises(ValueError, match=r"chaser_0: expected actions of shape \(4, 2\)"):
        ours.step(np.zeros((3, 2)))


def test_a_long_chunk_runs_as_consecutive_batches_with_the_same_episodes():
    rng = np.random.default_rng(5)
    kw = {"chaser": "unicycle", "scenario": "sine", "max_steps": 1200}
    chasers, escapees = _mixed_population(11, rng)
    seeds = list(range(11))
    env = ChaseEscapeEnv(**kw)
    single = [rollout(env, c, e, s) for c, e, s in zip(chasers, escapees, seeds)]
    env.close()
    _assert_same(single, rollout_batch(kw, chasers, escapees, seeds, max_batch=4))  # batches of 4, 4, 3
    _assert_same(single, rollout_batch(kw, chasers, escapees, seeds, max_batch=None))


@pytest.mark.slow
@pytest.mark.parametrize("chaser", ["unicycle", "agile"])
def test_episodes_sharing_weights_are_the_single_env_episodes(chaser):
    """A CMA-ES population's layout: each candidate's rollouts (equal weights, separate objects,
    some normalised), against escapees drawn from a small ensemble, in uneven groups."""
    rng = np.random.default_rng(7)
    candidates = [MLPPolicy.random(5, 2, rng, 0.5) for _ in range(5)]
    candidates[1].set_normalizer(np.full(5, 0.1), np.full(5, 2.0))
    ensemble = [MLPPolicy.random(3, 2, rng, 0.5) for _ in range(2)]
    chasers, escapees = [], []
    for k, cand in enumerate(candidates):
        for r in range(3 if k < 4 else 1):  # the last candidate's single row makes the groups uneven
            chasers.append(copy.deepcopy(cand))
            escapees.append(NamedEscapee(f"adv{r % 2}", MLPEscapee(copy.deepcopy(ensemble[r % 2]))))
    seeds = list(range(len(chasers)))
    kw = {"chaser": chaser, "scenario": "learned", "max_steps": 800}
    env = ChaseEscapeEnv(**kw)
    single = [rollout(env, c, e, s, obs_stats=True) for c, e, s in zip(chasers, escapees, seeds)]
    env.close()
    whole = rollout_batch(kw, chasers, escapees, seeds, obs_stats=True)
    _assert_same(single, whole)
    # split where the distinct weight sets (a candidate's rollouts count once) would pass 3, and
    # one episode at a time: an episode's result does not depend on what shares its batch
    for limits in ({"max_weight_sets": 3}, {"max_batch": 1}):
        part = rollout_batch(kw, chasers, escapees, seeds, obs_stats=True, **limits)
        assert [e.returns for e in part] == [e.returns for e in whole]
    assert len({round(e.returns["chaser_0"], 6) for e in single}) > 5  # the episodes differ


def test_forward_only_escapees_are_the_single_env_episodes():
    """An escapee with ``output="tanh_forward"`` acts the same in the batch as alone, and never reverses."""
    rng = np.random.default_rng(5)
    weights = [MLPPolicy.random(3, 2, rng, 0.5).get_params() for _ in range(4)]
    escapees = [NamedEscapee(f"f{i}", MLPEscapee(MLPPolicy(3, 2, (64, 64), w, output="tanh_forward")))
                for i, w in enumerate(weights)]  # fmt: skip
    kw = {"chaser": "agile", "scenario": "learned", "max_steps": 600}
    env = ChaseEscapeEnv(**kw)
    speeds = []
    single = [rollout(env, "pursuit", e, s, on_step=lambda t: speeds.append(t.actions["escapee_0"][0]))
              for s, e in enumerate(escapees)]  # fmt: skip
    env.close()
    _assert_same(single, rollout_batch(kw, ["pursuit"] * 4, escapees, list(range(4))))
    assert min(speeds) >= 0.0 and max(speeds) > 0.5


def test_batched_state_rows_are_the_single_env_states():
    kw = {"chaser": "agile", "scenario": "learned", "max_steps": 80}
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1, 1, (80, 3, 2, 2))
    game = BatchedGame(**kw)
    game.reset([4, 5, 6])
    states = [game.state()]
    for a in actions:
        game.step(a[:, 0], a[:, 1])
        states.append(game.state())
    env = ChaseEscapeEnv(**kw)
    for row, seed in enumerate((4, 5, 6)):
        env.reset(seed=seed)
        np.testing.assert_allclose(env.state(), states[0][row], atol=1e-6)
        for t, a in enumerate(actions):
            if not env.agents:
                break
            env.step({"chaser_0": a[row, 0], "escapee_0": a[row, 1]})
            np.testing.assert_allclose(env.state(), states[t + 1][row], atol=1e-5)
    env.close()
