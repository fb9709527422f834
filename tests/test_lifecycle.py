"""Many create / reset / close cycles leak neither PyBullet connections nor memory."""

from __future__ import annotations

import resource

import numpy as np
import pybullet as p
import pytest

import chase_escape


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _cycle(chaser):
    env = chase_escape.parallel_env(chaser=chaser, scenario="cone")
    env.reset(seed=0)
    env.step({"chaser_0": np.zeros(env.action_space("chaser_0").shape), "escapee_0": np.zeros(2)})
    client = env.world.client
    env.close()
    env.close()  # twice is harmless
    return client


@pytest.mark.slow
def test_create_close_cycles_release_clients_and_memory():
    for _ in range(5):  # warm-up: imports, allocator pools
        _cycle("laikago")
    before = _rss_mb()
    clients = {_cycle("laikago") for _ in range(40)}
    growth = _rss_mb() - before
    assert all(not p.isConnected(c) for c in clients)
    assert len(clients) <= 2  # closed slots are reused, none pile up
    assert growth < 30, f"RSS grew by {growth:.1f} MB over 40 cycles"


def test_closed_env_refuses_to_step():
    env = chase_escape.parallel_env(chaser="unicycle")
    env.reset(seed=0)
    env.close()
    try:
        env.step({"chaser_0": np.zeros(2), "escapee_0": np.zeros(2)})
    except RuntimeError as err:
        assert "closed" in str(err)
    else:
        raise AssertionError("step() after close() should raise")
