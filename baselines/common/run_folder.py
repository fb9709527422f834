"""The run folder: the one owner every trainer uses for what a run leaves on disk.

:class:`RunFolder` takes the folder for this process (the ``flock`` and the ``run.json`` check of
:func:`chase_escape_baselines.common.base.open_run_dir`: a fresh run needs an empty folder, ``--resume``
the same algo and config), writes checkpoints atomically, keeps ``metrics.jsonl`` /
``metrics.csv`` equal to the checkpointed log, writes every metric to TensorBoard
(``run_dir/tb``, when ``torch.utils.tensorboard`` is importable), and makes the tqdm bars.

**Metric names** are the same for every trainer (CleanRL's scheme): ``charts/...`` for what the
training episodes measured (``charts/SPS``, ``charts/fitness_mean`` and
``charts/escapee_fitness_mean`` for CMA-ES populations, ``charts/episodic_return_chaser``,
``charts/catches``...), ``losses/...`` for learner losses, ``eval/...`` for the evaluations of the
current policy (``eval/chaser_return``, ``eval/catch_rate``, ``eval/fall_rate``, ``eval/catches``);
bookkeeping keys have no prefix (``total_steps``, the x-axis of every plot and of TensorBoard,
``total_seconds``, ``seconds``, ``steps``). Rows of runs saved before these names are renamed on
load (:func:`standard_row`), so old runs resume, plot and report as new ones.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from chase_escape.core.checkpoint import atomic_write_bytes

from . import checkpoint_format
from .base import load_checkpoint, open_run_dir
from .checkpoint_format import CHECKPOINT

#: Keys of rows written before the shared names, and their names now.
RENAMED = {
    "fitness_mean": "charts/fitness_mean", "fitness_std": "charts/fitness_std", "fitness_best": "charts/fitness_best",
    "catches": "charts/catches", "fall_rate": "charts/fall_rate", "sps": "charts/SPS", "SPS": "charts/SPS",
    "eval_return_mean": "eval/chaser_return", "eval_return_std": "eval/chaser_return_std",
    "eval_catch_rate": "eval/catch_rate", "eval_fall_rate": "eval/fall_rate", "eval_catches": "eval/catches",
}  # fmt: skip
PREFIXES = ("charts/", "losses/", "eval/")


def eval_metrics(summary: dict[str, Any]) -> dict[str, float]:
    """The ``eval/`` metrics of an evaluation summary (:func:`chase_escape.core.metrics.summarize`)."""
    return {"eval/chaser_return": summary["chaser_return_mean"], "eval/chaser_return_std": summary["chaser_return_std"],
            "eval/escapee_return": summary["escapee_return_mean"], "eval/catch_rate": summary["catch_rate"],
            "eval/fall_rate": summary["fall_rate"], "eval/catches": summary["mean_catches"]}  # fmt: skip


def standard_row(row: dict[str, Any]) -> dict[str, Any]:
    """``row`` with the metric names above (rows written under older names are renamed: ``RENAMED``);
    an escape stage's fitness is the
    escapees' (``charts/escapee_fitness_*``)."""
    escape = row.get("kind") == "escape"
    out = {}
    for key, value in row.items():
        if escape and key.startswith("fitness_"):
            out[f"charts/escapee_{key}"] = value
        else:
            out[RENAMED.get(key, key)] = value
    return out


def read_metrics(run_dir: str | Path) -> list[dict[str, Any]]:
    """A run folder's ``metrics.jsonl`` rows with the current metric names (:func:`standard_row`), ``[]``
    without one; it takes no lock, so finished folders can be read while others train."""
    path = Path(run_dir) / "metrics.jsonl"
    if not path.exists():
        return []
    return [standard_row(json.loads(line)) for line in path.read_text().splitlines() if line.strip()]


class RunFolder:
    """One run's folder, held by this process until :meth:`close` (module docstring)."""

    def __init__(self, run_dir: str | Path, algo: str, config: Any, resume: bool,
                 marker: str = CHECKPOINT) -> None:  # fmt: skip
        self.path = Path(run_dir)
        self._lock = open_run_dir(self.path, algo, config, resume, marker)
        self.algo = algo
        self._tb: Any = None
        self._tb_tried = False

    # --- checkpoints ---------------------------------------------------------------------------
    def save_checkpoint(self, tree: dict[str, Any]) -> None:
        """The trainer's state as plain data (:mod:`.checkpoint_format`), written atomically."""
        checkpoint_format.save(self.path / CHECKPOINT, {"algo": self.algo, "state": tree})

    def load_checkpoint(self) -> dict[str, Any]:
        """The checkpointed state tree (a clear ``RunError`` if unusable); its ``log`` rows renamed."""
        state = load_checkpoint(self.path, self.algo)
        if isinstance(state.get("log"), list):
            state["log"] = [standard_row(r) for r in state["log"]]
        return state

    # --- metrics -------------------------------------------------------------------------------
    def rewrite_metrics(self, log: list[dict[str, Any]]) -> None:
        """``metrics.jsonl`` from the checkpointed rows (drops rows appended after the last checkpoint,
        which a resumed run computes again)."""
        atomic_write_bytes(self.path / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in log).encode())

    def read_metrics(self) -> list[dict[str, Any]]:
        return read_metrics(self.path)

    def append_metrics(self, row: dict[str, Any]) -> None:
        """One row to ``metrics.jsonl`` and its prefixed metrics to TensorBoard at ``total_steps``."""
        with open(self.path / "metrics.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        tb = self._writer()
        if tb is not None:
            step = int(row.get("total_steps", 0))
            for key, value in row.items():
                if key.startswith(PREFIXES) and isinstance(value, (int, float)) and not isinstance(value, bool):
                    tb.add_scalar(key, value, step)
            tb.flush()

    def write_csv(self, log: list[dict[str, Any]]) -> None:
        if not log:
            return
        keys = sorted({k for r in log for k in r if not isinstance(r[k], list)})
        buf = io.StringIO()
        writer = csv.DictWriter(buf, keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(log)
        atomic_write_bytes(self.path / "metrics.csv", buf.getvalue().encode())

    def _writer(self) -> Any:
        if not self._tb_tried:
            self._tb_tried = True
            try:
                from torch.utils.tensorboard import SummaryWriter

                self._tb = SummaryWriter(str(self.path / "tb"))
            except Exception:  # noqa: BLE001 - TensorBoard is optional
                self._tb = None
        return self._tb

    # --- progress ------------------------------------------------------------------------------
    @staticmethod
    def progress(total: float, initial: float, desc: str, unit: str) -> tqdm:
        return tqdm(total=total, initial=initial, desc=desc, unit=unit, dynamic_ncols=True)

    def close(self) -> None:
        """Give the folder up (safe to call twice)."""
        if self._tb is not None:
            self._tb.close()
            self._tb = None
        self._lock.release()
