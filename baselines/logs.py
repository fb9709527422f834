"""What a user sees of a run: tqdm progress, metrics.jsonl / metrics.csv, TensorBoard, the learning curve.

The log rows live in the checkpointed trainer state. ``metrics.jsonl`` gets each row appended once
its iteration is checkpointed, and is rewritten from the checkpoint whenever a run (re)starts, so
after a resume it holds exactly the iterations the run has, none twice; ``metrics.csv`` and the
plot are rewritten at the end of each stage.
TensorBoard scalars go to ``run_dir/tb`` when ``torch.utils.tensorboard`` is importable.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from chase_escape.checkpoint import atomic_write_bytes

SCALARS = ("fitness_mean", "fitness_std", "fitness_best", "catches", "fall_rate", "sps",
           "eval_return_mean", "eval_catch_rate", "eval_fall_rate")  # fmt: skip


class RunLogger:
    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self._tb = None
        try:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(run_dir / "tb"))
        except Exception:  # noqa: BLE001 - TensorBoard is optional
            self._tb = None

    def progress(self, stage: Any, start: int) -> tqdm:
        desc = f"gen {stage.generation} {stage.kind} ({stage.scenario})"
        return tqdm(total=stage.iterations, initial=start, desc=desc, unit="it", dynamic_ncols=True)

    def iteration(self, row: dict[str, Any], bar: tqdm) -> None:
        with open(self.run_dir / "metrics.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        bar.update(1)
        bar.set_postfix(best=f"{row['fitness_best']:.2f}", mean=f"{row['fitness_mean']:.2f}",
                        sps=f"{row['sps']:.0f}")  # fmt: skip
        if self._tb is not None:
            step = row["total_steps"]
            for key in SCALARS:
                if key in row:
                    self._tb.add_scalar(f"{row['kind']}/{key}", row[key], step)
            self._tb.flush()

    def rewrite(self, log: list[dict[str, Any]]) -> None:
        """``metrics.jsonl`` from the checkpointed rows (drops a row appended after the last checkpoint)."""
        atomic_write_bytes(self.run_dir / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in log).encode())

    def flush(self, log: list[dict[str, Any]], plot: bool = False) -> None:
        self.rewrite(log)
        if log:
            keys = sorted({k for r in log for k in r if not isinstance(r[k], list)})
            buf = io.StringIO()
            writer = csv.DictWriter(buf, keys, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(log)
            atomic_write_bytes(self.run_dir / "metrics.csv", buf.getvalue().encode())
        if plot and log:
            from .plots import learning_curve

            learning_curve(log, self.run_dir / "learning_curve.png")
