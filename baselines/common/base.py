"""The algorithm contract every trainer follows, and the run folder they share (lock, run.json,
checkpoint loading); the registry of algorithms is :mod:`chase_escape_baselines.algorithms`.

An algorithm is built as ``cls(config, run_dir, resume=False)`` and offers what the CLI, the
grid and the reports use, and nothing else of it:

- ``train(max_iterations=None, callback=None) -> bool``: run (or continue) training, checkpointing
  as it goes; ``callback(row) -> bool`` sees each iteration's log row and stops training by
  returning ``False`` (the SB3 callback contract); returns whether training finished;
- ``policies() -> dict``: the current policies (``"chaser"`` and, where there are any, the
  escapee ``"ensemble"`` and ``"heldout"`` sets, or the learned ``"escapee"``);
- ``state.steps``, ``state.seconds``, ``state.log``: env steps, training seconds and the log rows,
  whose metrics have the same names for every algorithm (``charts/``, ``losses/``, ``eval/``:
  :mod:`chase_escape_baselines.common.run_folder`);
- ``algo``, ``cfg``, ``run_dir`` and ``close()``; the run folder itself belongs to a
  :class:`~chase_escape_baselines.common.run_folder.RunFolder` (lock, ``run.json``, atomic checkpoints,
  metrics files, TensorBoard, progress bars), the same for every trainer.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from chase_escape.core.checkpoint import atomic_write_bytes

from . import checkpoint_format
from .checkpoint_format import CHECKPOINT, OLD_CHECKPOINT, OLD_PICKLE_MESSAGE, CheckpointError


class TrainingState(Protocol):
    steps: int
    seconds: float
    log: list[dict[str, Any]]


class Algorithm(Protocol):
    algo: str
    cfg: Any
    run_dir: Path
    state: TrainingState

    def train(self, max_iterations: int | None = None, callback: Callable[[dict], bool] | None = None) -> bool: ...

    def policies(self) -> dict[str, Any]: ...

    def close(self) -> None: ...


class RunError(Exception):
    """A run folder or checkpoint that cannot be used as asked; the message says what to do."""


#: Config fields a resumed run may change: results are identical on every executor and worker count.
RESUME_MAY_CHANGE = ("executor", "workers")


class RunLock:
    """This process's exclusive hold on a run folder (``flock`` on ``run_dir/.lock``, released by
    :meth:`release` or by the process's death, even SIGKILL)."""

    def __init__(self, run_dir: Path) -> None:
        import fcntl

        self.path = run_dir / ".lock"
        self._file = open(self.path, "a+")  # noqa: SIM115 - held for the trainer's lifetime
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            owner = self._file.read().strip() or "another process"
            self._file.close()
            raise RunError(
                f"{run_dir} is being trained by {owner}; wait for it to stop or choose another --out"
            ) from None
        self._file.seek(0)
        self._file.truncate()
        self._file.write(f"pid {os.getpid()}")
        self._file.flush()

    def release(self) -> None:
        if not self._file.closed:
            self._file.close()


def open_run_dir(run_dir: Path, algo: str, config: Any, resume: bool, marker: str = CHECKPOINT) -> RunLock:
    """Take a run folder for this process and check it before training.

    A fresh run needs a folder with no run in it (a ``run.json`` with the same algo and config but
    no ``marker`` is a run that died before its first checkpoint, and starts over); ``resume``
    needs ``marker`` and a ``run.json`` of the same algo and config (``executor`` and ``workers``
    may differ). Returns the lock the trainer holds until it closes.
    """
    run_dir = Path(run_dir)
    if resume and not (run_dir / marker).exists():
        if (run_dir / OLD_CHECKPOINT).exists():
            raise RunError(OLD_PICKLE_MESSAGE.format(path=run_dir / OLD_CHECKPOINT))
        raise RunError(f"--resume: {run_dir} has no {marker} (no checkpoint yet): start it without --resume")
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        lock = RunLock(run_dir)
    except RunError:
        raise
    except OSError as exc:
        raise RunError(f"--out {run_dir}: cannot use it as a run folder ({exc.strerror or exc})") from None
    try:
        saved = _read_run_json(run_dir)
        has_marker = (run_dir / marker).exists() or (run_dir / OLD_CHECKPOINT).exists()
        if resume:
            if saved is None or saved["algo"] != algo or not _same_run(saved["config"], config):
                held = "no run.json" if saved is None else f"a {saved['algo']} run with another config"
                raise RunError(f"--resume: {run_dir} holds {held}; resume it with the same --algo, --preset and --set")
        else:
            if saved is not None and (has_marker or saved["algo"] != algo or not _same_run(saved["config"], config)):
                raise RunError(
                    f"{run_dir} already holds a {saved['algo']} run; "
                    "pass --resume to continue it or choose another --out"
                )
            if saved is None and any((run_dir / f).exists() for f in (marker, OLD_CHECKPOINT, "model.zip")):
                raise RunError(f"{run_dir} holds a checkpoint but no run.json; choose another --out")
            run = {"algo": algo, "config": json.loads(config.to_json())}
            atomic_write_bytes(run_dir / "run.json", json.dumps(run, indent=1).encode())
    except BaseException:
        lock.release()
        raise
    return lock


def _read_run_json(run_dir: Path) -> dict[str, Any] | None:
    path = run_dir / "run.json"
    if not path.exists():
        return None
    try:
        saved = json.loads(path.read_text())
        if not isinstance(saved, dict) or "algo" not in saved or "config" not in saved:
            raise ValueError("no algo / config")
    except (ValueError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: not a run.json of this package ({exc}); choose another --out") from None
    return saved


def _same_run(saved_config: dict[str, Any], config: Any) -> bool:
    """Whether a saved config is ``config`` up to the fields a resume may change (fields added to
    the config class since the run was saved take their defaults, as when it was trained)."""
    try:
        saved = type(config).from_json(json.dumps(saved_config))
    except (TypeError, ValueError, KeyError):  # another algorithm's config, or a newer one
        return False
    movable = {f: getattr(config, f) for f in RESUME_MAY_CHANGE if hasattr(config, f)}
    return dataclasses.replace(saved, **movable) == config


def load_checkpoint(run_dir: Path, algo: str) -> dict[str, Any]:
    """The state tree of ``run_dir``'s checkpoint (:mod:`.checkpoint_format`: arrays and JSON, no
    code runs), with a clear :class:`RunError` for a truncated, empty or foreign file, one written
    by another algorithm, or a pickled checkpoint of an older version (refused, never opened)."""
    path = Path(run_dir) / CHECKPOINT
    old = Path(run_dir) / OLD_CHECKPOINT
    if not path.exists() and old.exists():
        raise RunError(OLD_PICKLE_MESSAGE.format(path=old))
    try:
        saved = checkpoint_format.load(path)
    except FileNotFoundError:
        raise RunError(f"{path}: no checkpoint to resume") from None
    except CheckpointError as exc:
        raise RunError(f"{exc}: the file is truncated, empty or not from this package: restore it or start a new "
                       "run with another --out") from None  # fmt: skip
    if not (isinstance(saved, dict) and isinstance(saved.get("state"), dict) and isinstance(saved.get("algo"), str)):
        raise RunError(f"{path}: not a trainer checkpoint of this package")
    if saved["algo"] != algo:
        raise RunError(f"{path}: a {saved['algo']} checkpoint, but this run is {algo}")
    return saved["state"]
