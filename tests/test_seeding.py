"""reset(seed=s) replays bit-identically, on a fresh env and on one reused after other episodes."""

from __future__ import annotations

import numpy as np


def _episode(env, seed, steps):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs["chaser_0"]]
    for _ in range(steps):
        act = {a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents}
        obs, rew, *_ = env.step(act)
        out.append(np.append(obs["chaser_0"], rew["chaser_0"]))
        if not env.agents:
            break
    return out


def _same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def test_laikago_replays_identically_fresh_and_reused(make_env):
    fresh = _episode(make_env(chaser="laikago", scenario="learned"), seed=7, steps=400)
    reused_env = make_env(chaser="laikago", scenario="learned")
    for other in (1, 2, 3):  # different histories, including falls from random actions
        _episode(reused_env, seed=other, steps=400)
    assert _same(fresh, _episode(reused_env, seed=7, steps=400))


def test_different_seeds_differ(make_env):
    env = make_env(chaser="laikago", scenario="cone")
    assert not _same(_episode(env, 1, 50), _episode(env, 2, 50))


def test_unicycle_replays_identically(make_env):
    env = make_env(chaser="unicycle", scenario="zigzag")
    first = _episode(env, 11, 500)
    _episode(env, 12, 500)
    assert _same(first, _episode(env, 11, 500))
