"""The paper's evaluations (Sec. V) for any saved chasers: Table I, Table II (both halves), Fig. 6.

- :func:`cross_eval` (Table I): every chaser in every training environment (Cone, Circular,
  Zigzag, Adversary), the mean Eq. 1 reward over ``episodes`` episodes per entry, normalised per
  column by the diagonal entry (the chaser trained in that environment, tested in it), and each
  row's average of its normalised entries. Rows with no training environment of their own
  (MADDPG, MATD3, scripted pursuit, ``pi_single``) are normalised by the same diagonal entries.
- :func:`sine_test` (Table II, top): ``episodes`` sine curves ``y = A sin(w (x - 2))``,
  ``A ~ U[2, 4]``, ``w ~ U[0.1 pi, pi]``, drawn from the fixed seeds ``seed, seed + 1, ...`` (the
  ``sine`` scenario, targets at the paper's 2 m/s or at ``target_speed``); fall / catch /
  escape %, distance, speed, heading error; and Fig. 6-style trajectory plots
  (:func:`plot_sine_trajectories`).
- :func:`unseen_test` (Table II, bottom): ``episodes`` episodes, each against one held-out
  adversary drawn at random and placed at random in front of the chaser (the ``unseen``
  scenario: the ``learned`` cone placement, a catch ends the episode).

A chaser is a :class:`ChaserEntry`: a label and a policy spec (a saved ``.npz`` of any trainer
here, a run folder, or ``pursuit``), read by :func:`chaser_entry`. Every entry of a column plays
the same seeds against the same escapees (common random numbers), through an executor, with a
tqdm progress bar per table. Episode lengths are the scenarios' own, in simulation time
(2000 x 0.002 s = 4 s in the training environments, 10000 steps = 20 s on the sine curves), so a
policy acting every ``action_repeat`` simulation steps gets ``max_steps / action_repeat`` steps.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.core.checkpoint import atomic_write_bytes
from chase_escape.core.metrics import summarize
from chase_escape.core.scenarios import Sine, scenario_config
from chase_escape.robots import CHASERS, KINEMATIC_CHASERS, chaser_spec
from chase_escape.runtime.evaluation import evaluation_tasks

#: Table I's columns: the training environments, by the name of their scenario
TRAINING_ENVIRONMENTS = {"Cone": "cone", "Circular": "circular", "Zigzag": "zigzag", "Adversary": "learned"}
#: Table II's columns: the summary keys, their headers and their number formats
TABLE_II = (("fall_rate", "Fall", "{:.0f}"), ("catch_rate", "Catch", "{:.0f}"), ("escape_rate", "Escape", "{:.0f}"),
            ("mean_distance", "Distance", "{:.2f}"), ("mean_speed", "Speed", "{:.2f}"),
            ("mean_heading_error", "θ", "{:.2f}"))  # fmt: skip
CROSS_EVAL_SEED, SINE_SEED, UNSEEN_SEED = 2_000_000, 0, 3_000_000
#: the chasers scripted ``pursuit`` can drive: the kinematic ones take its speed and turn command
#: (the Laikago takes 12 joint targets)
SCRIPTED_PURSUIT_ROBOTS = tuple(name for name, cfg in CHASERS.items() if cfg in KINEMATIC_CHASERS)


@dataclass(frozen=True)
class ChaserEntry:
    """One row of the tables: ``label``, the policy ``spec`` the rollout API takes, its robot and
    the simulation steps per policy step it was trained with."""

    label: str
    spec: str
    robot: str | None
    action_repeat: int = 1
    source: str = ""
    action_scale: float | None = None  # the Laikago's, where the policy was trained with it

    def env_kwargs(self, scenario: str, robot: str) -> dict[str, Any]:
        steps = scenario_config(scenario).max_steps
        chaser = chaser_spec(robot, self.action_scale if robot == self.robot else None)
        return {"chaser": chaser, "scenario": scenario, "action_repeat": self.action_repeat,
                "max_steps": max(1, steps // self.action_repeat)}  # fmt: skip


def chaser_entry(item: str) -> ChaserEntry:
    """``LABEL=SPEC`` or ``SPEC``; SPEC a policy ``.npz``, a run folder (its ``chaser.npz``),
    ``pursuit`` or another registered chaser name. A bad spec is a ``ValueError`` naming it."""
    from chase_escape.policies.actors import list_chasers

    label, sep, spec = item.partition("=")
    if not sep:
        label, spec = "", item
    if spec == "pursuit":
        return ChaserEntry(label or "pursuit", "pursuit", None, 1, "scripted pure pursuit")
    if spec in list_chasers():
        return ChaserEntry(label or spec, spec, None, 1, f"registered chaser {spec!r}")
    path = Path(spec)
    if path.is_dir():
        path = path / "chaser.npz"
    if not path.is_file():
        raise ValueError(f"chaser {item!r}: expected a policy .npz, a run folder with chaser.npz or 'pursuit', "
                         f"found no file {path}")  # fmt: skip
    from chase_escape.policies.gaits import load_policy

    policy = load_policy(path, role="chaser")
    meta = policy.metadata
    return ChaserEntry(label or path.parent.name, f"mlp:{path}", meta.get("robot"),
                       int(meta.get("action_repeat", 1)), str(path), meta.get("action_scale"))  # fmt: skip


def table_robot(chasers: Sequence[ChaserEntry], robot: str | None = None) -> str:
    """The chaser robot every row is tested on: ``robot``, else the one every saved policy names;
    a ``ValueError`` before any episode runs where a row cannot drive it (``pursuit`` on the Laikago)."""
    named = {c.robot for c in chasers if c.robot is not None}
    if robot is None:
        if len(named) != 1:
            raise ValueError(f"--robot: the chasers were trained on {sorted(named) or 'no saved robot'}; "
                             "name the robot to test them on")  # fmt: skip
        robot = named.pop()
    if robot not in SCRIPTED_PURSUIT_ROBOTS and any(c.spec == "pursuit" for c in chasers):
        raise ValueError(f"chaser 'pursuit': scripted pure pursuit commands a speed and a turn rate, which only the "
                         f"kinematic chasers ({', '.join(SCRIPTED_PURSUIT_ROBOTS)}) take; the {robot} has no "
                         "scripted controller here: leave the row out")  # fmt: skip
    return robot


def escapee_set(items: Sequence[str]) -> list[str]:
    """Escapee specs from names, ``mlp:`` paths, ``.npz`` paths and folders of ``.npz`` files (a
    run's ``ensemble/`` or ``heldout/``); an empty folder is a ``ValueError`` naming it."""
    out: list[str] = []
    for item in items:
        path = Path(item.removeprefix("mlp:"))
        if path.is_dir():
            found = sorted(path.glob("*.npz"))
            if not found:
                raise ValueError(f"escapees {item!r}: expected .npz policies in this folder, found none")
            out += [f"mlp:{p}" for p in found]
        elif path.suffix == ".npz":
            out.append(f"mlp:{path}")
        else:
            out.append(item)
    if not out:
        raise ValueError("escapees: expected at least one escapee (a name, an .npz or a folder of them)")
    return out


def _run_entries(entries: list[tuple[Any, list]], executor: Any, desc: str) -> dict[Any, list]:
    """Map every entry's tasks through ``executor``, a tqdm bar counting episodes."""
    from tqdm.auto import tqdm

    results = {}
    with tqdm(total=sum(len(t) for _, t in entries), desc=desc, unit="ep", dynamic_ncols=True) as bar:
        for key, tasks in entries:
            results[key] = executor.map(tasks)
            bar.update(len(tasks))
    return results


def normalise(raw: dict[str, dict[str, float]], diagonal: dict[str, str]) -> dict[str, Any]:
    """Table I's normalisation: ``raw[row][col] / raw[diagonal[col]][col]``, and each row's average
    over the columns. A column whose diagonal entry is missing or not positive (a ratio of it would
    flip or explode) is left out of the normalised table and of the averages, and named in
    ``"unnormalised"``."""
    cols = list(next(iter(raw.values())))
    scale = {}
    for col in cols:
        ref = diagonal.get(col)
        value = raw.get(ref, {}).get(col) if ref is not None else None
        if value is not None and value > 0:
            scale[col] = value
    table = {row: {col: v / scale[col] for col, v in entries.items() if col in scale} for row, entries in raw.items()}
    average = {row: float(np.mean(list(e.values()))) if e else math.nan for row, e in table.items()}
    return {"normalised": table, "average": average, "unnormalised": [c for c in cols if c not in scale]}


def default_diagonal(rows: Sequence[str]) -> dict[str, str]:
    """Which row is each column's own: the row labelled as the column (``cone`` or ``pi_cone`` for
    Cone, ``adversary`` / ``pi_adversary`` for Adversary), case ignored."""
    out = {}
    for col in TRAINING_ENVIRONMENTS:
        for row in rows:
            if row.lower().removeprefix("pi_") == col.lower():
                out[col] = row
    return out


def cross_eval(chasers: Sequence[ChaserEntry], adversaries: Sequence[str], episodes: int = 100,
               executor: Any = None, robot: str | None = None, diagonal: dict[str, str] | None = None,
               seed: int = CROSS_EVAL_SEED) -> dict[str, Any]:  # fmt: skip
    """Table I (module docstring); ``adversaries``: the escapees of the Adversary column."""
    robot = table_robot(chasers, robot)
    entries = []
    for c in chasers:
        for col, scenario in TRAINING_ENVIRONMENTS.items():
            escapees = list(adversaries) if scenario == "learned" else None
            entries.append(((c.label, col), evaluation_tasks(c.env_kwargs(scenario, robot), c.spec, escapees,
                                                             episodes, seed)))  # fmt: skip
    results = _run_entries(entries, _executor(executor), "Table I (cross evaluation)")
    raw: dict[str, dict[str, float]] = {}
    rates: dict[str, dict[str, dict[str, float]]] = {}
    for (row, col), eps in results.items():
        s = summarize(eps)
        raw.setdefault(row, {})[col] = s["chaser_return_mean"]
        rates.setdefault(row, {})[col] = {k: s[k] for k in ("catch_rate", "fall_rate", "mean_catches")}
    diagonal = diagonal if diagonal is not None else default_diagonal(list(raw))
    return {"robot": robot, "episodes": episodes, "seed": seed, "adversaries": list(adversaries),
            "chasers": [c.__dict__ for c in chasers], "raw": raw, "diagonal": diagonal, "rates": rates,
            **normalise(raw, diagonal)}  # fmt: skip


def table_ii(chasers: Sequence[ChaserEntry], scenario: str, escapees: Any, episodes: int, executor: Any,
             robot: str | None, seed: int, desc: str, target_speed: float | None = None) -> dict[str, Any]:  # fmt: skip
    robot = table_robot(chasers, robot)
    entries = [(c.label, evaluation_tasks(_table_kwargs(c, scenario, robot, target_speed), c.spec, escapees,
                                          episodes, seed)) for c in chasers]  # fmt: skip
    results = _run_entries(entries, _executor(executor), desc)
    speed = {} if target_speed is None else {"target_speed": target_speed}
    return {"robot": robot, "scenario": scenario, **speed, "episodes": episodes, "seed": seed,
            "escapees": escapees, "chasers": [c.__dict__ for c in chasers],
            "rows": {label: summarize(eps) for label, eps in results.items()}}  # fmt: skip


def _table_kwargs(chaser: ChaserEntry, scenario: str, robot: str, target_speed: float | None) -> dict[str, Any]:
    """``chaser``'s env keywords in ``scenario``; the sine targets at ``target_speed`` where given
    (the episodes as long as the paper's)."""
    kwargs = chaser.env_kwargs(scenario, robot)
    if target_speed is None:
        return kwargs
    if scenario != "sine":
        raise ValueError(f"target_speed: only the sine test takes a target speed, not {scenario!r}")
    if not (isinstance(target_speed, (int, float)) and math.isfinite(target_speed) and target_speed > 0):
        raise ValueError(f"target_speed: expected a positive number of m/s, got {target_speed!r}")
    return {**kwargs, "scenario": Sine(speed=float(target_speed))}


def sine_test(chasers: Sequence[ChaserEntry], episodes: int = 100, executor: Any = None, robot: str | None = None,
              seed: int = SINE_SEED, target_speed: float | None = None) -> dict[str, Any]:  # fmt: skip
    """Table II, top: the sine-curve targets (module docstring), at ``target_speed`` m/s if given
    (the study's fast sine test: 2.3 m/s) instead of the paper's 2."""
    return table_ii(chasers, "sine", None, episodes, executor, robot, seed, "Table II (sine curves)", target_speed)


def unseen_test(chasers: Sequence[ChaserEntry], escapees: Sequence[str], episodes: int = 100, executor: Any = None,
                robot: str | None = None, seed: int = UNSEEN_SEED) -> dict[str, Any]:  # fmt: skip
    """Table II, bottom: one held-out adversary per episode, drawn at random (module docstring)."""
    return table_ii(chasers, "unseen", list(escapees), episodes, executor, robot, seed, "Table II (unseen adversaries)")


def _executor(executor: Any) -> Any:
    from chase_escape.runtime.executors import SerialExecutor

    return executor or SerialExecutor()


# --- tables and figures --------------------------------------------------------------------------
def _bold_best(values: dict[str, float], larger: bool, fmt: str) -> dict[str, str]:
    finite = {k: v for k, v in values.items() if math.isfinite(v)}
    best = (max if larger else min)(finite.values()) if finite else None
    return {k: (f"**{fmt.format(v)}**" if best is not None and fmt.format(v) == fmt.format(best) else fmt.format(v))
            for k, v in values.items()}  # fmt: skip


def cross_eval_markdown(result: dict[str, Any]) -> str:
    """Table I as markdown: normalised entries (raw mean rewards beside them), row averages; the
    best of each column in bold."""
    cols = list(TRAINING_ENVIRONMENTS)
    rows = list(result["raw"])
    norm, raw = result["normalised"], result["raw"]
    cells = {}
    for col in cols:
        if col in result["unnormalised"]:
            cells[col] = {r: f"n/a ({raw[r][col]:.2f})" for r in rows}
            continue
        bold = _bold_best({r: norm[r][col] for r in rows}, True, "{:.2f}")
        cells[col] = {r: f"{bold[r]} ({raw[r][col]:.2f})" for r in rows}
    avg = _bold_best(result["average"], True, "{:.2f}")
    lines = ["| chaser | " + " | ".join(cols) + " | Average |", "|---" * (len(cols) + 2) + "|"]
    lines += [f"| {r} | " + " | ".join(cells[c][r] for c in cols) + f" | {avg[r]} |" for r in rows]
    diag = ", ".join(f"{c}: {r}" for c, r in result["diagonal"].items())
    lines.append("")
    lines.append(f"Normalised mean Eq. 1 reward (raw mean in brackets), {result['episodes']} episodes per entry, "
                 f"robot {result['robot']}; each column divided by its own chaser's entry "
                 f"({diag or 'none'}).")  # fmt: skip
    return "\n".join(lines)


def table_ii_markdown(result: dict[str, Any]) -> str:
    """Table II as markdown; the best of each column in bold (smaller fall, escape, distance, theta;
    larger catch, speed)."""
    rows = result["rows"]
    larger = {"catch_rate", "mean_speed"}
    cells = {key: _bold_best({r: s[key] for r, s in rows.items()}, key in larger, fmt) for key, _, fmt in TABLE_II}
    lines = ["| chaser | " + " | ".join(h for _, h, _ in TABLE_II) + " |", "|---" * (len(TABLE_II) + 1) + "|"]
    lines += [f"| {r} | " + " | ".join(cells[k][r] for k, _, _ in TABLE_II) + " |" for r in rows]
    lines.append("")
    speed = f", targets at {result['target_speed']:g} m/s" if "target_speed" in result else ""
    lines.append(f"{result['episodes']} episodes per chaser ({result['scenario']}{speed}), robot {result['robot']}; "
                 "rates in %, distance in m, speed in m/s, θ in rad.")  # fmt: skip
    return "\n".join(lines)


def plot_sine_trajectories(chasers: Sequence[ChaserEntry], seeds: Sequence[int], path: str | Path,
                           robot: str | None = None, executor: Any = None,
                           target_speed: float | None = None) -> Path:  # fmt: skip
    """Fig. 6: one panel per sine curve (seed), every chaser's track on it; the target's path
    dotted; a dot where the chaser caught the target, a cross where it fell or the target escaped."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from chase_escape.core.records import EpisodeSpec
    from chase_escape.runtime.executors import EpisodeTask

    robot = table_robot(chasers, robot)
    tasks = [
        EpisodeTask(_table_kwargs(c, "sine", robot, target_speed), EpisodeSpec(c.spec, None, int(s)), record=True)
        for s in seeds
        for c in chasers
    ]
    episodes = _executor(executor).map(tasks)
    fig, axes = plt.subplots(1, len(seeds), figsize=(4.2 * len(seeds), 3.6), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, s in enumerate(seeds):
        ax = axes[0, k]
        eps = episodes[k * len(chasers) : (k + 1) * len(chasers)]
        longest = max(eps, key=lambda e: e.length)
        target = np.array([p[:2] for p in longest.trajectory["escapee_pose"]])
        ax.plot(target[:, 0], target[:, 1], ":", color="0.4", label="target")
        for j, (c, e) in enumerate(zip(chasers, eps)):
            track = np.array([p[:2] for p in e.trajectory["chaser_pose"]])
            color = colors[j % len(colors)]
            ax.plot(track[:, 0], track[:, 1], "-", color=color, lw=1.4, label=c.label)
            ax.plot(*track[-1], "o" if e.outcome == "catch" else "x", color=color, ms=7, mew=2)
        ax.set_title(f"sine seed {s}")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
    axes[0, 0].set_ylabel("y (m)")
    axes[0, -1].legend(fontsize=7, loc="best")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def save_table(name: str, result: dict[str, Any], out: str | Path, note: str = "") -> tuple[str, Path]:
    """``<out>/<name>.json`` and ``<out>/<name>.md`` (the table of ``cross_eval`` or of a Table II
    test, then ``note``), written atomically; returns ``(markdown, JSON path)``."""
    markdown = (cross_eval_markdown(result) if name == "cross_eval" else table_ii_markdown(result)) + note
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    js = out / f"{name}.json"
    atomic_write_bytes(js, json.dumps(result, indent=1, default=str).encode())
    atomic_write_bytes(out / f"{name}.md", (markdown + "\n").encode())
    return markdown, js
