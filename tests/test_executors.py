"""Serial, process-pool and Ray executors give identical episodes; a killed worker loses nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import threading
import time

import numpy as np
import pytest

from chase_escape import MLPPolicy, evaluate
from chase_escape.runtime.executors import ProcessExecutor, RayExecutor, SerialExecutor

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


@pytest.mark.slow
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


@pytest.mark.slow
def test_killed_pool_worker_does_not_lose_the_evaluation(policy):
    # episode by episode (batched=False; batched, they could all end before the kill): 480 of 500
    # steps take the workers several seconds after their start-up, and the kill comes 1.5 s in
    episodes, env = 480, {**ENV, "max_steps": 500}
    expected = _returns(evaluate(env, policy, ESCAPEES, episodes=episodes, batched=False))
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
        got = _returns(evaluate(env, policy, ESCAPEES, episodes=episodes, executor=ex, batched=False))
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
from chase_escape.runtime.executors import RayExecutor, SerialExecutor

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


@pytest.mark.slow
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
from chase_escape.runtime.executors import RayExecutor, SerialExecutor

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


class _RayProcesses:
    """``ray start ... --block`` processes this test started, each the leader of a session of its
    own: stopping one (SIGTERM, which makes Ray drain and stop the processes it started; then
    SIGKILL to whatever is left in that session) touches nothing else on the machine. Never
    ``ray stop``, which stops every Ray process of the user."""

    def __init__(self, ray_cli: str, env: dict[str, str]) -> None:
        self.ray_cli, self.env = ray_cli, env
        self.started: list[subprocess.Popen] = []

    def run(self, *args: str, timeout: float = 180) -> subprocess.CompletedProcess:
        return subprocess.run([self.ray_cli, *args], env=self.env, capture_output=True, text=True, timeout=timeout)

    def start(self, *args: str) -> subprocess.Popen:
        cmd = [self.ray_cli, "start", *args, "--block", "--disable-usage-stats"]
        proc = subprocess.Popen(cmd, env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)  # fmt: skip
        self.started.append(proc)
        return proc

    def wait_for_nodes(self, address: str, nodes: int, timeout: float = 180) -> None:
        deadline = time.time() + timeout
        while time.time() < deadline:
            status = self.run("status", f"--address={address}", timeout=60)
            active = status.stdout.split("Active:")[-1].split("Pending:")[0] if "Active:" in status.stdout else ""
            if status.returncode == 0 and active.count("node_") >= nodes:
                return
            time.sleep(1.0)
        raise AssertionError(f"{address}: {nodes} Ray nodes did not come up; last status: {status.stderr[-1500:]}")

    def stop(self, proc: subprocess.Popen) -> None:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=90)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the session's stragglers, if any
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)

    def stop_all(self) -> None:
        for proc in reversed(self.started):
            self.stop(proc)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_evaluate_and_the_cli_trainer_join_a_two_node_ray_cluster(tmp_path):
    """`ray start --head` plus a second local node, as a user would start them (fresh HOME, Ray's
    default token auth); `evaluate` joins by address and `chase-escape train` by RAY_ADDRESS.
    A Ray head that the test did not start (the user's own, its own temp dir) survives the test's
    cleanup and still answers."""
    import shutil
    import sys
    from pathlib import Path

    ray_cli = Path(sys.executable).with_name("ray")
    ray_cli = str(ray_cli) if ray_cli.exists() else shutil.which("ray")
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")} | {"HOME": str(home)}
    users = _RayProcesses(ray_cli, env)  # stands in for a user's cluster beside the suite
    ours = _RayProcesses(ray_cli, env)
    port, user_port = _free_port(), _free_port()
    address, user_address = f"127.0.0.1:{port}", f"127.0.0.1:{user_port}"
    temp, user_temp = tempfile.mkdtemp(prefix="ce-cl-"), tempfile.mkdtemp(prefix="ce-us-")  # short socket paths
    try:
        token = ours.run("get-auth-token", "--generate")  # Ray 2.61 refuses to start a head without one
        assert token.returncode == 0, token.stderr[-2000:]
        users.start("--head", f"--port={user_port}", "--num-cpus=1", "--include-dashboard=false",
                    f"--temp-dir={user_temp}")  # fmt: skip
        ours.start("--head", f"--port={port}", "--num-cpus=1", "--include-dashboard=false", f"--temp-dir={temp}")
        ours.wait_for_nodes(address, 1)
        ours.start(f"--address={address}", "--num-cpus=1")
        ours.wait_for_nodes(address, 2)
        proc = subprocess.run([sys.executable, "-c", _CLUSTER_SCRIPT, address], env=env, capture_output=True,
                              text=True, timeout=240)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert proc.stdout.split()[-2:] == ["2", "True"]  # two nodes; the same episodes as serial
        out = tmp_path / "run"
        train = subprocess.run(
            [sys.executable, "-m", "chase_escape_baselines.cli", "train", "--preset", "smoke", "--out", str(out),
             "--set", "executor=ray", "--no-report"],
            env=env | {"RAY_ADDRESS": address}, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert train.returncode == 0, train.stderr[-3000:]
        assert (out / "chaser.npz").exists()
        ours.stop_all()
        assert all(p.poll() is not None for p in ours.started)
        assert ours.run("status", f"--address={address}", timeout=60).returncode != 0  # ours is gone
        users.wait_for_nodes(user_address, 1, timeout=60)  # the user's head still answers
        assert users.started[0].poll() is None
    finally:
        ours.stop_all()
        users.stop_all()
        shutil.rmtree(temp, ignore_errors=True)
        shutil.rmtree(user_temp, ignore_errors=True)
