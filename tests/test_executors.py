"""Serial, process-pool and Ray executors give identical episodes; a killed worker loses nothing."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from chase_escape import MLPPolicy, evaluate
from chase_escape.executors import ProcessExecutor, RayExecutor, SerialExecutor

ENV = {"chaser": "unicycle", "scenario": "learned"}
ESCAPEES = ["static", "flee", "circle", "random"]


def _returns(ev):
    return [(e.seed, e.escapee, e.returns["chaser_0"], e.returns["escapee_0"], e.length) for e in ev.episodes]


@pytest.fixture(scope="module")
def policy():
    return MLPPolicy.random(5, 2, np.random.default_rng(0), scale=0.5)


@pytest.fixture(scope="module")
def serial_result(policy):
    return _returns(evaluate(ENV, policy, ESCAPEES, episodes=12, executor=SerialExecutor()))


@pytest.mark.parametrize("workers", [1, 2])
def test_pool_matches_serial(policy, serial_result, workers):
    with ProcessExecutor(workers=workers) as ex:
        assert _returns(evaluate(ENV, policy, ESCAPEES, episodes=12, executor=ex)) == serial_result


def test_ray_matches_serial(policy, serial_result, tmp_path):
    ex = RayExecutor(workers=2, temp_dir=tmp_path / "ray")
    try:
        assert _returns(evaluate(ENV, policy, ESCAPEES, episodes=12, executor=ex)) == serial_result
    finally:
        ex.close()


def test_laikago_pool_matches_serial():
    kw = {"chaser": "laikago", "scenario": "learned", "max_steps": 200}
    chaser = MLPPolicy.random(27, 12, np.random.default_rng(1))
    serial = _returns(evaluate(kw, chaser, ["flee", "random"], episodes=4))
    with ProcessExecutor(workers=2) as ex:
        assert _returns(evaluate(kw, chaser, ["flee", "random"], episodes=4, executor=ex)) == serial


def test_killed_pool_worker_does_not_lose_the_evaluation(policy):
    episodes = 120
    expected = _returns(evaluate(ENV, policy, ESCAPEES, episodes=episodes))
    ex = ProcessExecutor(workers=2)
    killed = []

    def kill_one_worker():
        deadline = time.time() + 60
        while not ex.worker_pids() and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(1.5)  # workers are spawned and busy by now
        pid = ex.worker_pids()[0]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    killer = threading.Thread(target=kill_one_worker)
    killer.start()
    with pytest.warns(UserWarning, match="a worker died"):
        got = _returns(evaluate(ENV, policy, ESCAPEES, episodes=episodes, executor=ex))
    killer.join()
    ex.close()
    assert killed and ex.restarts >= 1
    assert got == expected
