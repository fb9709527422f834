"""Hyper-parameter grid search (the paper grid-searched MADDPG and MATD3), through the executors.

Every point of the grid is a full training run in its own folder under ``out``, named by the
point's values (``trial_<hash>``), so an interrupted search can be re-run: a finished trial of the
same algo, preset and values is read back, not trained again, and a search with other values
trains its own trials beside the old ones. Each trial is evaluated at the end with
the algorithm's own evaluation; the table, sorted by the final chaser return, is written as
``results.csv`` and ``results.md``.

    chase-escape grid --algo matd3 --grid actor_lr=1e-3,3e-4 --grid tau=0.005,0.01 \\
        --set episodes=60 --out runs/grid_matd3
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from chase_escape.core.checkpoint import atomic_write_bytes

from ..algorithms import algorithm, default_config, make_algorithm
from ..common.checkpoint_format import has_checkpoint

EVAL_KEY = "eval/chaser_return"  # what the table is sorted by, the same name for every trainer


def grid_points(grid: dict[str, list[str]]) -> list[list[str]]:
    """Every combination, as ``FIELD=VALUE`` lists."""
    keys = list(grid)
    return [[f"{k}={v}" for k, v in zip(keys, values)] for values in itertools.product(*(grid[k] for k in keys))]


def trial_folder(algo: str, preset: str, assignments: list[str]) -> str:
    """The folder of one grid point: a hash of what defines the trial."""
    key = json.dumps([algo, preset, list(assignments)]).encode()
    return f"trial_{hashlib.sha1(key).hexdigest()[:12]}"


def run_trial(job: tuple[str, str, list[str], str]) -> dict[str, Any]:
    """Train one grid point to the end (or resume it) and return its row of the results table."""
    algo, preset, assignments, run_dir = job
    result_file = Path(run_dir) / "trial.json"
    if result_file.exists():
        row = json.loads(result_file.read_text())
        if row.get("job") == [algo, preset, list(assignments)]:
            return row
    cfg = default_config(algo, preset).override(assignments)
    resume = has_checkpoint(run_dir) or (Path(run_dir) / "model.zip").exists()
    trainer = make_algorithm(algo, cfg, run_dir, resume=resume)
    try:
        trainer.train()
        # every trainer's rows share the eval/ names (run_folder): the last evaluation is the result
        last: dict[str, Any] = next((r for r in reversed(trainer.state.log) if EVAL_KEY in r), {})
        row = {"job": [algo, preset, list(assignments)], "point": dict(a.split("=", 1) for a in assignments),
               "metrics": {k: v for k, v in last.items() if k.startswith("eval/")}, "run": str(run_dir)}  # fmt: skip
    finally:
        trainer.close()
    atomic_write_bytes(result_file, json.dumps(row).encode())
    return row


def grid_search(
    algo: str,
    grid: dict[str, list[str]],
    out: str | Path,
    executor: Any,
    base: Sequence[str] = (),
    preset: str | None = None,
) -> list[dict[str, Any]]:
    out = Path(out)
    preset = preset or algorithm(algo).default_preset  # a trial's folder names the preset it used
    points = grid_points(grid)
    jobs = [(algo, preset, [*base, *p], str(out / trial_folder(algo, preset, [*base, *p]))) for p in points]
    trials = executor.call(run_trial, jobs)
    rows = [{**{k: t["point"][k] for k in grid}, **t["metrics"], "run": t["run"]} for t in trials]
    rows.sort(key=lambda r: -r.get(EVAL_KEY, float("-inf")))
    cols = [*grid, *sorted({k for t in trials for k in t["metrics"]}), "run"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, cols, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(out / "results.csv", buf.getvalue().encode())
    md = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    md += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    atomic_write_bytes(out / "results.md", ("\n".join(md) + "\n").encode())
    return rows


def _fmt(v: Any) -> str:
    return f"{v:.3f}" if isinstance(v, float) else str(v)
