"""Copy finished experiment runs into ``docs/results/`` for a commit, and list their policies in
``docs/results/manifest.json``: the repository's release tooling, kept out of the installed package.

    python tools/export_results.py study runs/study docs/results/claim_study \
        --command "chase-escape study --robot agile --seeds 0-4 --out runs/study" --machine "2-core, no GPU"
    python tools/export_results.py budget-curve runs/bc docs/results/budget_curve --command ... --machine ...

A row that has not finished is left out, or with ``--in-progress`` copied with its resume state
(stop the experiment first) so that copying it back and rerunning the command continues it; its
policies get no manifest entry until it has finished. Copying ``DEST`` back to the run folder and
rerunning the experiment's command resumes it.
"""

from __future__ import annotations

import argparse
import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from chase_escape.core.checkpoint import atomic_write_bytes
from chase_escape_baselines.algorithms import read_run
from chase_escape_baselines.common.checkpoint_format import has_checkpoint
from chase_escape_baselines.experiments import reproduce

MANIFEST = Path(__file__).resolve().parents[1] / "docs" / "results" / "manifest.json"


#: what a run folder holds that a commit leaves out: the resume state (a row is exported once it has
#: finished, and a finished row never reads it again), TensorBoard logs, the one-process lock
EXPORT_SKIP = ("checkpoint.npz", "replay_buffer.npz", "tb", ".lock")
#: what an unfinished row's export leaves out: it keeps its resume state, so that it continues
IN_PROGRESS_SKIP = ("tb", ".lock")


def export_study(out: str | Path, dest: str | Path, command: str, machine: str,
                 in_progress: bool = False) -> list[dict[str, Any]]:  # fmt: skip
    """Copy the study's finished rows (its seeds' and its variants'), evaluations and aggregate
    from ``out`` into ``dest`` (for a commit; copying ``dest`` back to ``out`` and rerunning the
    study command resumes it), and return a manifest entry for every policy copied
    (``docs/results/manifest.json``).
    ``in_progress``: also copy each row that has a checkpoint but has not finished, resume state
    included (stop the study first), so that the rerun continues it instead of starting it over;
    its policies get no manifest entry until it has finished."""
    out, dest = Path(out), Path(dest)
    entries = []
    for folder in sorted(out.glob("seed*")):
        entries += export_run_folder(folder, dest / folder.name, "claim study", command, machine, in_progress)
    for folder in sorted(out.glob("variants/*/seed*")):
        name, preset = folder.parent.name, f"+ study.STUDY_OVERRIDES + study.VARIANTS[{folder.parent.name!r}]"
        entries += export_run_folder(folder, dest / folder.relative_to(out), f"claim study, variant {name}", command,
                                     machine, in_progress, preset)  # fmt: skip
    export_tables(out, dest, ("aggregate.json", "aggregate.md", "aggregate.png"))
    return entries


def export_tables(out: Path, dest: Path, names: Sequence[str]) -> None:
    """The export's evaluation files (``out/evaluations``, replacing ``dest``'s) and the tables
    ``names`` made from them, those that exist, copied into ``dest``."""
    if (out / "evaluations").is_dir():
        shutil.rmtree(dest / "evaluations", ignore_errors=True)
        shutil.copytree(out / "evaluations", dest / "evaluations")
    for name in names:
        if (out / name).exists():
            shutil.copy2(out / name, dest / name)


def export_run_folder(folder: Path, target: Path, name: str, command: str, machine: str, in_progress: bool = False,
                      preset: str = "+ study.STUDY_OVERRIDES") -> list[dict[str, Any]]:  # fmt: skip
    """One ``reproduce`` folder's part of :func:`export_study`: its finished rows without their resume
    state (and, ``in_progress``, its unfinished rows with it) copied to ``target``, and a manifest
    entry named ``"<name>, seed <s>, <row>: <file>"`` for each policy of a finished row (its preset:
    the robot's, then ``preset``)."""
    # a seed whose first row is still training has no reproduce.json yet
    record = folder / "reproduce.json"
    status = json.loads(record.read_text()) if record.exists() else {"runs": {}}
    if record.exists() or in_progress:
        target.mkdir(parents=True, exist_ok=True)
    if record.exists():
        # each row's folder as the commit holds it, not this machine's run folder
        rows = {row: {**run, "folder": str(target / row)} for row, run in status["runs"].items()}
        exported = {**status, "runs": rows}
        atomic_write_bytes(target / "reproduce.json", json.dumps(exported, indent=1).encode())
    if in_progress:
        for row in sorted(
            {*reproduce.CMAES_ROWS, *reproduce.ACTOR_CRITIC_ROWS}
            - {r for r, run in status["runs"].items() if run.get("finished")}
        ):
            if has_checkpoint(folder / row):
                shutil.rmtree(target / row, ignore_errors=True)
                shutil.copytree(folder / row, target / row, ignore=shutil.ignore_patterns(*IN_PROGRESS_SKIP))
    entries = []
    for row, run in status["runs"].items():
        if not run.get("finished"):
            continue
        shutil.rmtree(target / row, ignore_errors=True)
        shutil.copytree(folder / row, target / row, ignore=shutil.ignore_patterns(*EXPORT_SKIP))
        if row in reproduce.ACTOR_CRITIC_ROWS:  # their defaults, not the CMA-ES preset, and their gradient updates
            settings = status.get("actor_critic_overrides", [])
            mode = read_run(folder / row)[1].mode if (folder / row / "run.json").exists() else None
            row_preset = (f"{run['algo']} defaults" + (f", {mode} mode" if mode else "")
                          + (f" + {', '.join(settings)}" if settings else ""))  # fmt: skip
            extra = {"updates": run["updates"]} if "updates" in run else {}
        else:
            row_preset, extra = f"{status['robot']} {preset}", {}
        for npz in sorted((target / row).rglob("*.npz")):
            role = "escapee" if npz.parent.name in ("ensemble", "heldout") or "escapee" in npz.name else "chaser"
            robot = "dotbot" if role == "escapee" else status["robot"]
            entries.append({"name": f"{name}, seed {status['seed']}, {row}: {npz.relative_to(target / row)}",
                            "path": str(npz), "role": role, "robot": robot,
                            "trainer": run["algo"], "preset": row_preset,
                            "command": command, "env_steps": run["env_steps"], **extra,
                            "wall_clock_s": run["wall_clock_s"], "machine": machine})  # fmt: skip
    return entries


def export_budget_curve(out: str | Path, dest: str | Path, command: str, machine: str,
                        in_progress: bool = False) -> list[dict[str, Any]]:  # fmt: skip
    """Copy the curve's finished rows, evaluations and ``budget_curve.*`` from ``out`` into ``dest``
    (for a commit; copying ``dest`` back to ``out`` and rerunning the command resumes it), as
    :func:`export_study` does for the study; manifest entries named ``"budget curve <x>x, seed <s>,
    <row>: <file>"``."""
    out, dest = Path(out), Path(dest)
    entries = []
    for scale_folder in sorted(out.glob("scale*")):
        scale = scale_folder.name.removeprefix("scale")
        for folder in sorted(scale_folder.glob("seed*")):
            entries += export_run_folder(folder, dest / scale_folder.name / folder.name, f"budget curve {scale}x",
                                         command, machine, in_progress)  # fmt: skip
    export_tables(out, dest, ("budget_curve.json", "budget_curve.md", "budget_curve.png"))
    return entries


def add_to_manifest(entries: list[dict[str, Any]], manifest: str | Path = MANIFEST) -> None:
    """Add ``entries`` to the manifest, replacing those of the same paths."""
    book = json.loads(Path(manifest).read_text())
    listed = {e["path"]: e for e in book["policies"]}
    listed.update({e["path"]: e for e in entries})
    book["policies"] = list(listed.values())
    Path(manifest).write_text(json.dumps(book, indent=1) + "\n")


EXPORTS = {"study": export_study, "budget-curve": export_budget_curve}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=sorted(EXPORTS))
    parser.add_argument("out", help="the experiment's run folder")
    parser.add_argument("dest", help="where to copy it (under docs/results/)")
    parser.add_argument("--command", required=True, help="the command that made the runs (for the manifest)")
    parser.add_argument("--machine", required=True, help="the machine they ran on (for the manifest)")
    parser.add_argument("--in-progress", action="store_true", help="also copy unfinished rows with their resume state")
    parser.add_argument("--manifest", default=str(MANIFEST))
    args = parser.parse_args(argv)
    entries = EXPORTS[args.what](args.out, args.dest, args.command, args.machine, args.in_progress)
    add_to_manifest(entries, args.manifest)
    print(f"{len(entries)} policies exported to {args.dest} and listed in {args.manifest}")


if __name__ == "__main__":
    main()
