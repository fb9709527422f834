"""Run folders are data, not code: resuming a folder someone else made runs none of its code.

Every checkpoint is arrays + JSON (``chase_escape_baselines.common.checkpoint_format``); pycma's state is
stored as numbers and written back into a strategy built from the run's own config; MATD3's
tensors load with ``torch.load(weights_only=True)``; SB3 resumes from the zip's tensors and JSON.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from chase_escape_baselines.actor_critic.trainer import MATD3Trainer, config_for
from chase_escape_baselines.algorithms import default_config, make_algorithm
from chase_escape_baselines.cmaes.cma import CMAES, cmaes_from_tree, cmaes_to_tree
from chase_escape_baselines.cmaes.presets import preset
from chase_escape_baselines.common import checkpoint_format
from chase_escape_baselines.common.base import RunError

CLI = [sys.executable, "-m", "chase_escape_baselines.cli"]  # the chase-escape command

SMOKE = preset("smoke")
MATD3_FAST = {"escapee_learns": False, "scenario": "cone", "learning_starts": 50, "max_steps": 40, "episodes": 3,
              "eval_every": 1000, "eval_episodes": 1, "checkpoint_seconds": 0}  # fmt: skip


class _Touch:
    """Unpickling this creates ``path``: what a hostile checkpoint could do instead."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


def _hostile_pickle(marker: Path) -> bytes:
    data = pickle.dumps({"state": _Touch(marker)})
    pickle.loads(data)  # the payload is real: unpickling it makes the marker
    assert marker.exists()
    marker.unlink()
    return data


def _cmaes_run(path: Path) -> None:
    trainer = make_algorithm("cmaes-adversarial", SMOKE, path)
    trainer.train(max_iterations=1)
    trainer.close()


def _matd3_run(path: Path) -> None:
    trainer = MATD3Trainer("matd3", config_for("matd3", **MATD3_FAST), path)
    trainer.train(max_iterations=1)
    trainer.close()


def _resume(kind: str, path: Path):
    if kind == "cmaes":
        return make_algorithm("cmaes-adversarial", SMOKE, path, resume=True)
    return MATD3Trainer("matd3", config_for("matd3", **MATD3_FAST), path, resume=True)


@pytest.mark.parametrize("kind", ["cmaes", "matd3"])
def test_a_hostile_checkpoint_is_refused_without_running_it(tmp_path, kind):
    run, marker = tmp_path / "run", tmp_path / "pwned"
    (_cmaes_run if kind == "cmaes" else _matd3_run)(run)
    good = (run / "checkpoint.npz").read_bytes()
    payload = _hostile_pickle(marker)

    # a pickled checkpoint as older versions wrote it: refused with what to do, never opened
    (run / "checkpoint.npz").unlink()
    (run / "checkpoint.pkl").write_bytes(payload)
    with pytest.raises(RunError, match="pickled checkpoint from an older chase_escape.*never unpickles"):
        _resume(kind, run)
    assert not marker.exists()

    # the same payload as an object array inside the .npz: numpy refuses it (allow_pickle=False)
    (run / "checkpoint.pkl").unlink()
    with np.load(io.BytesIO(good)) as npz:
        members = {k: npz[k] for k in npz.files}
    hostile = np.empty(1, dtype=object)
    hostile[0] = _Touch(marker)
    members["a0"] = hostile
    np.savez(run / "checkpoint.npz", **members)
    with pytest.raises(RunError, match="not a readable checkpoint"):
        _resume(kind, run)
    assert not marker.exists()

    # and the run's own checkpoint still resumes
    (run / "checkpoint.npz").write_bytes(good)
    _resume(kind, run).close()


@pytest.mark.slow
def test_the_cli_refuses_an_old_pickled_checkpoint_in_one_line(tmp_path):
    run, marker = tmp_path / "run", tmp_path / "pwned"
    _cmaes_run(run)
    (run / "checkpoint.npz").unlink()
    (run / "checkpoint.pkl").write_bytes(_hostile_pickle(marker))
    proc = subprocess.run([*CLI, "train", "--preset", "smoke", "--out", str(run),
                           "--resume", "--no-report"], capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("chase-escape: error:") and "pip install chase_escape==0.1.0" in last
    assert not marker.exists()
    # without --resume the folder is not silently restarted over the old run
    proc = subprocess.run([*CLI, "train", "--preset", "smoke", "--out", str(run),
                           "--no-report"], capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 2 and "pass --resume" in proc.stderr
    assert not marker.exists()


@pytest.mark.slow
def test_a_hostile_sb3_model_zip_is_resumed_without_unpickling(tmp_path):
    """SB3's own ``load`` would cloudpickle.loads the zip's ``data`` entries; the trainer reads tensors
    and JSON counters only."""
    import cloudpickle

    run, marker = tmp_path / "sac", tmp_path / "pwned"
    cfg = default_config("sb3-sac").override(["total_steps=200", "chunk_steps=100", "eval_episodes=1"])
    trainer = make_algorithm("sb3-sac", cfg, run)
    trainer.train(max_iterations=1)
    buffer_pos = trainer.model.replay_buffer.pos
    trainer.close()
    assert (run / "replay_buffer.npz").exists() and not list(run.glob("*.pkl"))
    with zipfile.ZipFile(run / "model.zip") as z:
        files = {n: z.read(n) for n in z.namelist()}
    data = json.loads(files["data"])
    evil = {":type:": "<class 'object'>", ":serialized:": base64.b64encode(cloudpickle.dumps(_Touch(marker))).decode()}
    for key in ("observation_space", "action_space", "policy_class", "lr_schedule", "_last_obs"):
        data[key] = evil
    files["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(run / "model.zip", "w") as z:
        for name, blob in files.items():
            z.writestr(name, blob)
    resumed = make_algorithm("sb3-sac", cfg, run, resume=True)
    assert not marker.exists()
    assert resumed.steps == 100 and resumed.model.replay_buffer.pos == buffer_pos
    assert resumed.train() is True and resumed.steps == 200
    resumed.close()
    assert not marker.exists()


# --- pycma's state as numbers ------------------------------------------------------------------
def _sphere(x: np.ndarray) -> np.ndarray:
    return -np.sum((x - 1.0) ** 2, axis=1) + np.sin(3 * x[:, 0])


@pytest.mark.parametrize("options", [{}, {"mirrored": True, "mean_lr": 0.5}, {"diagonal": False}])
@pytest.mark.parametrize("before", [0, 1, 9])
def test_cmaes_continues_bit_for_bit_from_its_plain_data(options, before):
    a = CMAES(np.full(12, 0.3), 0.2, 8, seed=5, **options)
    for _ in range(before):
        x = a.ask()
        a.tell(_sphere(x))
    tree = checkpoint_format.decode(checkpoint_format.encode(cmaes_to_tree(a)))
    b = cmaes_from_tree(tree)
    fresh = CMAES(np.full(12, 0.3), 0.2, 8, seed=5, **options)
    diverged = False
    for _ in range(25):
        xa, xb, xf = a.ask(), b.ask(), fresh.ask()
        assert np.array_equal(xa, xb)
        diverged |= before > 0 and not np.array_equal(xa, xf)
        for es, x in ((a, xa), (b, xb), (fresh, xf)):
            es.tell(_sphere(x))
    assert np.array_equal(a.mean, b.mean) and a.sigma == b.sigma
    assert diverged == (before > 0)  # the restored numbers are what makes it continue


def test_cmaes_state_writes_only_numbers_into_pycma_objects():
    es = CMAES(np.zeros(4), 0.1, 6, seed=0)
    tree = cmaes_to_tree(es)
    for bad_path, value in (([".__class__"], 1.0), ([".opts", "[verbose"], 1), ([".sigma"], "os.system('x')")):
        with pytest.raises(ValueError, match="not a CMA-ES state entry"):
            cmaes_from_tree({**tree, "leaves": [[bad_path, value]]})


def test_the_checkpoint_format_keeps_plain_data_and_refuses_objects(tmp_path):
    tree = {"a": np.arange(3, dtype=np.float32), "n": np.float32(0.1), "i": 3, "big": 2**100, "s": "x",
            "none": None, "nested": [{"b": True}, [1.5, float("nan")]], "t": (1, 2)}  # fmt: skip
    checkpoint_format.save(tmp_path / "c.npz", tree)
    back = checkpoint_format.load(tmp_path / "c.npz")
    assert back["a"].dtype == np.float32 and np.array_equal(back["a"], tree["a"])
    assert type(back["n"]) is np.float32 and back["n"] == tree["n"]
    assert back["big"] == 2**100 and back["s"] == "x" and back["none"] is None and back["t"] == [1, 2]
    assert back["nested"][0] == {"b": True} and np.isnan(back["nested"][1][1])
    for bad in ({"f": len}, {"o": object()}, {1: "int key"}, {"x": np.array([object()])}):
        with pytest.raises(TypeError, match="checkpoint:"):
            checkpoint_format.encode(bad)
    newer = json.dumps({"format": checkpoint_format.FORMAT, "version": 9, "state": {}}).encode()
    np.savez(tmp_path / "newer.npz", __tree__=np.frombuffer(newer, dtype=np.uint8))
    with pytest.raises(checkpoint_format.CheckpointError, match="format version 9"):
        checkpoint_format.load(tmp_path / "newer.npz")
