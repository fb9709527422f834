"""PettingZoo's own checkers on every scenario x chaser robot, and the AEC view."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import chase_escape
from chase_escape.core.scenarios import SCENARIOS
from chase_escape.robots import CHASERS

# ``straight`` and ``turn`` are ``Cone``s with other radii and angles: ``cone``'s code paths
CASES = [(c, s) for c in sorted(CHASERS) for s in sorted(set(SCENARIOS) - {"straight", "turn"})]


@pytest.mark.parametrize("chaser,scenario", CASES)
def test_parallel_api(make_env, chaser, scenario):
    env = make_env(chaser=chaser, scenario=scenario, max_steps=300)
    parallel_api_test(env, num_cycles=400)


@pytest.mark.parametrize("chaser,scenario", CASES)
def test_parallel_seed(chaser, scenario):
    envs = []

    def env_fn():
        envs.append(chase_escape.parallel_env(chaser=chaser, scenario=scenario, max_steps=200))
        return envs[-1]

    parallel_seed_test(env_fn, num_cycles=200)
    for env in envs:
        env.close()


def test_aec_view_passes_api_test():
    aec = chase_escape.env(chaser="unicycle", scenario="learned", max_steps=100)
    api_test(aec, num_cycles=150)
    aec.close()


def test_agents_and_spaces(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    assert env.possible_agents == ["chaser_0", "escapee_0"]
    assert env.observation_space("chaser_0").shape == (27,)
    assert env.action_space("chaser_0").shape == (12,)
    assert env.observation_space("escapee_0").shape == (3,)
    assert env.action_space("escapee_0").shape == (2,)
    for agent in env.possible_agents:
        space = env.action_space(agent)
        assert np.all(space.low == -1) and np.all(space.high == 1)
    obs, _ = env.reset(seed=0)
    assert env.state().shape == env.state_space.shape == (41,)
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())


def test_unicycle_spaces(make_env):
    env = make_env(chaser="unicycle")
    assert env.observation_space("chaser_0").shape == (5,)
    assert env.action_space("chaser_0").shape == (2,)
    env.reset(seed=0)
    assert env.state().shape == (9,)


# --- finite observation and state boxes (chase_escape.envs.bounds) -----------------------------------
def test_unicycle_boxes_are_the_twist_limits_and_the_episode_reach():
    env = chase_escape.parallel_env(chaser="unicycle", scenario="cone", max_steps=50)
    reach = 3.0 + (3.0 + 2.0) * 50 * 0.002  # farthest placement + both top speeds x 0.1 s
    box = env.observation_space("chaser_0")
    np.testing.assert_allclose(box.low, [0.0, -1.5, -reach, -reach, -reach - 2.0], rtol=1e-6)
    np.testing.assert_allclose(box.high, [3.0, 1.5, reach, reach, reach + 2.0], rtol=1e-6)
    e_box = env.observation_space("escapee_0")
    np.testing.assert_allclose(e_box.high, [reach, reach, np.pi], rtol=1e-6)
    travel = 3.0 * 50 * 0.002
    np.testing.assert_allclose(env.state_space.high, [travel, travel, np.pi, 3.0, 1.5, reach + travel,
                                                      reach + travel, np.pi, 1.0], rtol=1e-6)  # fmt: skip


def test_zigzag_reach_covers_the_next_vertex_from_a_catch():
    env = chase_escape.parallel_env(chaser="unicycle", scenario="zigzag", max_steps=10, d_min=0.5)
    reach = np.hypot(2.5, 4.0) + 0.5 + 5.0 * 10 * 0.002
    np.testing.assert_allclose(env.observation_space("escapee_0").high[0], reach, rtol=1e-6)


@pytest.mark.parametrize("chaser", ["unicycle", "agile", "laikago"])
def test_pettingzoo_checks_take_the_finite_boxes_without_an_infinity_warning(chaser, recwarn):
    from pettingzoo.test import api_test, state_test

    kw = dict(chaser=chaser, scenario="learned", max_steps=40)
    api_test(chase_escape.env(**kw), num_cycles=50)
    state_test(chase_escape.env(**kw), chase_escape.parallel_env(**kw), num_cycles=50)
    assert not [w for w in recwarn if "infinity" in str(w.message)]


def test_observations_are_clipped_into_their_box_and_never_changed_inside_it():
    env = chase_escape.parallel_env(chaser="laikago", scenario="learned", max_steps=200, mode="escape")
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    while env.agents:  # random joint targets: hard falls, where the soft joint limits overshoot
        obs, *_ = env.step({"chaser_0": rng.uniform(-1, 1, 12), "escapee_0": rng.uniform(-1, 1, 2)})
        for agent, o in obs.items():
            assert env.observation_space(agent).contains(o)
        assert env.state_space.contains(env.state())
    game = env.game  # the clip is the identity inside the box: the adapter returns the game's values
    np.testing.assert_array_equal(obs["escapee_0"], game.observations()[1])


def test_no_pybullet_banner_on_import_on_an_env_or_on_the_clis_help():
    import subprocess
    import sys

    code = "import chase_escape; chase_escape.parallel_env(chaser='laikago').reset(seed=0); print('ok')"
    made = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert (made.stdout, made.stderr) == ("ok\n", "")
    help_ = subprocess.run([sys.executable, "-m", "chase_escape_baselines.cli", "--help"], capture_output=True,
                           text=True, check=True)  # fmt: skip
    assert help_.stdout.startswith("usage: chase-escape") and "pybullet" not in help_.stdout + help_.stderr


def test_evaluate_and_the_cli_honour_a_saved_policys_robot_and_action_repeat(tmp_path):
    import json

    import numpy as np

    from chase_escape import MLPPolicy, evaluate
    from chase_escape_baselines import cli

    policy = MLPPolicy.random(
        5, 2, np.random.default_rng(0), 0.5, metadata={"robot": "agile", "role": "chaser", "action_repeat": 5}
    )
    policy.save(tmp_path / "chaser.npz")
    spec = f"mlp:{tmp_path / 'chaser.npz'}"
    ours = evaluate({"scenario": "learned", "max_steps": 40}, spec, "flee", 3, 0).summary
    cli.main(["eval", "--chaser", "agile", "--chaser-policy", str(tmp_path / "chaser.npz"), "--escapee", "flee",
              "--episodes", "3", "--max-steps", "40", "--executor", "serial",
              "--json", str(tmp_path / "e.json")])  # fmt: skip
    assert json.loads((tmp_path / "e.json").read_text())["summary"] == json.loads(json.dumps(ours))
    at_5 = evaluate({"chaser": "agile", "scenario": "learned", "max_steps": 40, "action_repeat": 5}, spec, "flee", 3, 0)
    at_1 = evaluate({"chaser": "agile", "scenario": "learned", "max_steps": 40, "action_repeat": 1}, spec, "flee", 3, 0)
    assert ours == at_5.summary and ours != at_1.summary  # the policy's own rate, unless the caller sets one


def test_cli_import_finds_a_module_of_the_working_directory(tmp_path):
    import subprocess
    import sys

    (tmp_path / "mypkg").mkdir()
    (tmp_path / "mypkg" / "__init__.py").write_text("")
    (tmp_path / "mypkg" / "escapees.py").write_text(
        "import chase_escape\n\n@chase_escape.register_escapee('from_cwd')\n"
        "def make(obs, info=None):\n    return [1.0, 0.0]\n"
    )
    cli = [sys.executable, "-c", "import sys; from chase_escape_baselines.cli import main; sys.exit(main())"]
    listed = subprocess.run([*cli, "escapees", "--import", "mypkg.escapees"], cwd=tmp_path, capture_output=True,
                            text=True)  # fmt: skip
    assert listed.returncode == 0 and "from_cwd" in listed.stdout.split()
    missing = subprocess.run([*cli, "escapees", "--import", "mypkg.nothere"], cwd=tmp_path, capture_output=True,
                             text=True)  # fmt: skip
    assert missing.returncode == 2 and "--import mypkg.nothere: no module named 'mypkg.nothere'" in missing.stderr
