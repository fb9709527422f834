"""Serial, process-pool and Ray executors give identical episodes; a killed worker loses nothing."""

from __future__ import annotations

import os
import signal
import tempfile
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
    episodes = 120  # episode by episode (batched=False): batched, they could all end before the kill
    expected = _returns(evaluate(ENV, policy, ESCAPEES, episodes=episodes, batched=False))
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
        got = _returns(evaluate(ENV, policy, ESCAPEES, episodes=episodes, executor=ex, batched=False))
    killer.join()
    ex.close()
    assert killed and ex.restarts >= 1
    assert got == expected


_FRESH_MACHINE_SCRIPT = """
import sys
if sys.argv[1] == "ray-first":
    import ray  # noqa: F401  (the driver's auth mode is fixed here, before chase_escape runs)
import numpy as np
from chase_escape import MLPPolicy, evaluate
from chase_escape.executors import RayExecutor, SerialExecutor

env = {"chaser": "unicycle", "scenario": "learned", "max_steps": 200}
chaser = MLPPolicy.random(5, 2, np.random.default_rng(0), scale=0.5)
serial = evaluate(env, chaser, ["flee", "circle"], episodes=4, executor=SerialExecutor())
ex = RayExecutor(workers=2, temp_dir=sys.argv[2])
try:
    ray_ev = evaluate(env, chaser, ["flee", "circle"], episodes=4, executor=ex)
finally:
    ex.close()
same = [e.returns for e in ray_ev.episodes] == [e.returns for e in serial.episodes]
print("SAME" if same else "DIFFERENT")
"""


@pytest.mark.parametrize("order", ["chase-escape-first", "ray-first"])
def test_ray_starts_on_a_fresh_machine(tmp_path, order):
    """A user with a fresh HOME and no RAY_* variables gets a working local Ray, whether or not
    their script imported ray first (Ray 2.61 fixes the auth mode at import)."""
    import subprocess
    import sys

    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env["HOME"] = str(home)
    proc = subprocess.run(
        [sys.executable, "-c", _FRESH_MACHINE_SCRIPT, order, str(tmp_path / "ray")],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip().splitlines()[-1] == "SAME"


_CLUSTER_SCRIPT = """
import sys
import numpy as np
from chase_escape import MLPPolicy, evaluate
from chase_escape.executors import RayExecutor, SerialExecutor

env = {"chaser": "unicycle", "scenario": "learned", "max_steps": 200}
chaser = MLPPolicy.random(5, 2, np.random.default_rng(0), scale=0.5)
serial = evaluate(env, chaser, ["flee", "circle"], episodes=6, executor=SerialExecutor())
ex = RayExecutor(address=sys.argv[1], workers=2)
try:
    nodes = len([n for n in ex._ray.nodes() if n["Alive"]])
    got = evaluate(env, chaser, ["flee", "circle"], episodes=6, executor=ex)
finally:
    ex.close()
print(nodes, [e.returns for e in got.episodes] == [e.returns for e in serial.episodes])
"""


def test_evaluate_and_the_cli_trainer_join_a_two_node_ray_cluster(tmp_path):
    """`ray start --head` plus a second local node, as a user would start them (fresh HOME, Ray's
    default token auth); `evaluate` joins by address and `chase-escape train` by RAY_ADDRESS."""
    import shutil
    import socket
    import subprocess
    import sys
    from pathlib import Path

    ray_cli = Path(sys.executable).with_name("ray")
    if not ray_cli.exists():
        ray_cli = shutil.which("ray")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")} | {"HOME": str(home)}
    address = f"127.0.0.1:{port}"
    temp = tempfile.mkdtemp(prefix="ce-cl-")  # short: Ray's socket paths must fit in 107 bytes

    def ray(*args):
        return subprocess.run([str(ray_cli), *args], env=env, capture_output=True, text=True, timeout=180)

    try:
        token = ray("get-auth-token", "--generate")  # Ray 2.61 refuses to start a head without one
        assert token.returncode == 0, token.stderr[-2000:]
        head = ray("start", "--head", f"--port={port}", "--num-cpus=1", "--include-dashboard=false",
                   f"--temp-dir={temp}", "--disable-usage-stats")  # fmt: skip
        assert head.returncode == 0, head.stderr[-2000:]
        node = ray("start", f"--address={address}", "--num-cpus=1", "--disable-usage-stats")
        assert node.returncode == 0, node.stderr[-2000:]
        proc = subprocess.run([sys.executable, "-c", _CLUSTER_SCRIPT, address], env=env, capture_output=True,
                              text=True, timeout=240)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert proc.stdout.split()[-2:] == ["2", "True"]  # two nodes; the same episodes as serial
        out = tmp_path / "run"
        train = subprocess.run(
            [sys.executable, "-m", "chase_escape.cli", "train", "--preset", "smoke", "--out", str(out),
             "--set", "executor=ray", "--no-report"],
            env=env | {"RAY_ADDRESS": address}, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert train.returncode == 0, train.stderr[-3000:]
        assert (out / "chaser.npz").exists()
    finally:
        ray("stop", "--force")
        shutil.rmtree(temp, ignore_errors=True)
