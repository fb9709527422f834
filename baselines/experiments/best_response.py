"""Exploitability: how easily fresh adversaries beat a trained chaser (a step of the seed study).

The standard robustness test of adversarial training, which none of the paper's tables has: for a
final chaser, train K fresh escapees against it alone with LearnToEscape (CMA-ES on the dot-bot's
2x64 MLP from random weights, ``escape`` mode so a fall does not end the rollout, the escapee's
reward ``d_t - d_{t-1}``), then chase each of them in the held-out test's episodes (the ``unseen``
scenario: a catch ends the episode, 20 s uncaught is an escape). A chaser that generalises is one a
fresh adversary cannot beat easily: its **best-response escape rate** (episodes not caught, falls
included) is low. The budget is a :class:`BestResponseConfig`, the same for every chaser.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from chase_escape.core.checkpoint import atomic_write_bytes
from chase_escape.core.scenarios import scenario_config
from chase_escape.policies.escapees import MLPEscapee, NamedEscapee
from chase_escape.policies.mlp import MLPPolicy
from chase_escape.robots import DotBot
from chase_escape.robots.world import SIM_TIMESTEP
from chase_escape.runtime.evaluation import evaluate, resolve_chaser

from ..cmaes.cma import CMAES
from ..cmaes.escape import learn_to_escape_step
from ..common.config import ConfigMixin

if TYPE_CHECKING:
    from .paper_tables import ChaserEntry


@dataclass(frozen=True)
class BestResponseConfig(ConfigMixin):
    """LearnToEscape's budget per chaser and the test that follows (the same for every chaser);
    ``--set FIELD=VALUE`` overrides a field."""

    escapees: int = 8  # K fresh escapees per chaser
    popsize: int = 16
    iterations: int = 100  # the study's training escapees' budget (20 left them far from their best)
    rollouts: int = 1  # training rollouts per candidate
    train_seconds: float = 4.0  # one escape-mode rollout
    d_min: float = 0.75  # catch distance in training (harder for the escapee than the test's)
    sigma0: float = 0.1
    hidden: tuple[int, ...] = (64, 64)
    forward: bool = False  # forward speeds only (CMAESConfig.escapee_forward): the study's escapees' reading
    test_episodes: int = 20  # chase episodes against each escapee (the unseen test's, 20 s)
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("escapees", "popsize", "iterations", "rollouts", "test_episodes"):
            if not getattr(self, name) >= (2 if name == "popsize" else 1):
                raise ValueError(f"{name}: expected an integer >= {2 if name == 'popsize' else 1}, "
                                 f"got {getattr(self, name)!r}")  # fmt: skip


#: the study's budget; the Laikago's: a 4-s Laikago rollout takes about 0.18 s of 2 cores, so the
#: study's budget would take 38 min per chaser, and half its escapees for a quarter of its
#: iterations take 6-9 min beside a training run (a weaker adversary: its escape rate is a lower
#: bound of the study's); a smoke size for tests
PRESETS = {"study": BestResponseConfig(), "laikago": BestResponseConfig(escapees=4, iterations=25),
           "smoke": BestResponseConfig(escapees=2, popsize=8, iterations=6, test_episodes=10)}  # fmt: skip


def _escapee(params: np.ndarray | None, cfg: BestResponseConfig, k: int) -> MLPPolicy:
    meta = {"robot": "dotbot", "role": "escapee", "d_min": cfg.d_min, "best_response": k}
    output = "tanh_forward" if cfg.forward else "tanh"
    return MLPPolicy(DotBot.obs_dim, DotBot.action_dim, cfg.hidden, params, meta, output)


def train_best_responses(
    chaser: Any,
    env_kwargs: dict[str, Any],
    cfg: BestResponseConfig,
    executor: Any,
    on_iteration: Callable[[int, list[MLPPolicy]], Any] | None = None,
) -> list[MLPPolicy]:
    """K escapees trained against ``chaser`` alone (module docstring). ``env_kwargs``: the chaser's
    robot and control rate (``chaser``, ``action_repeat``); the scenario is ``learned``.
    ``on_iteration(i, escapees)`` sees the CMA means after each iteration ``i`` (from 1)."""
    repeat = int(env_kwargs.get("action_repeat", 1))
    env_kw = {**env_kwargs, "scenario": "learned", "mode": "escape",
              "max_steps": max(1, round(cfg.train_seconds / (SIM_TIMESTEP * repeat)))}  # fmt: skip
    chaser = resolve_chaser(chaser)
    rng = np.random.default_rng(cfg.seed)
    dim = _escapee(None, cfg, 0).num_params
    cmas = [CMAES(rng.normal(0.0, cfg.sigma0, dim), cfg.sigma0, cfg.popsize, int(rng.integers(2**31)))
            for _ in range(cfg.escapees)]  # fmt: skip
    for iteration in range(1, cfg.iterations + 1):
        seeds = [[int(rng.integers(2**31)) for _ in range(cfg.rollouts)] for _ in cmas]
        escapee = lambda k, x: NamedEscapee(f"br{k}", MLPEscapee(_escapee(x, cfg, k)))  # noqa: E731
        learn_to_escape_step(cmas, seeds, [cfg.d_min] * len(cmas), chaser, env_kw, escapee, executor)
        if on_iteration is not None:
            on_iteration(iteration, [_escapee(cma.mean, cfg, k) for k, cma in enumerate(cmas)])
    return [_escapee(cma.mean, cfg, k) for k, cma in enumerate(cmas)]


def escape_rate(chaser: Any, env_kwargs: dict[str, Any], escapees: list[Any], episodes: int, executor: Any,
                seed: int = 4_000_000) -> dict[str, Any]:  # fmt: skip
    """Chase each escapee for ``episodes`` held-out-test episodes (``unseen``: a catch ends it, 20 s
    is an escape); the share not caught (falls count: the escapee got away), per escapee and pooled."""
    repeat = int(env_kwargs.get("action_repeat", 1))
    steps = scenario_config("unseen").max_steps  # the held-out test's 20 s, at the chaser's control rate
    test_kw = {**env_kwargs, "scenario": "unseen", "mode": "chase", "max_steps": max(1, steps // repeat)}
    per = []
    for k, escapee in enumerate(escapees):
        spec = escapee if not isinstance(escapee, MLPPolicy) else NamedEscapee(f"br{k}", MLPEscapee(escapee))
        summary = evaluate(test_kw, chaser, spec, episodes, seed + 1000 * k, executor).summary
        per.append({"catch_rate": summary["catch_rate"], "fall_rate": summary["fall_rate"],
                    "not_caught": 100.0 - summary["catch_rate"]})  # fmt: skip
    return {"escape_rate": float(np.mean([p["not_caught"] for p in per])), "per_escapee": per}


def exploitability(chaser: Any, env_kwargs: dict[str, Any], cfg: BestResponseConfig, executor: Any) -> dict[str, Any]:
    """:func:`train_best_responses`, then :func:`escape_rate` against them, with the budget used."""
    escapees = train_best_responses(chaser, env_kwargs, cfg, executor)
    result = escape_rate(chaser, env_kwargs, escapees, cfg.test_episodes, executor)
    result["budget"] = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(cfg).items()}
    return result


def entry_exploitability(entry: ChaserEntry, robot: str, cfg: BestResponseConfig, executor: Any) -> dict[str, Any]:
    """:func:`exploitability` of a table row: its policy on ``robot`` at the control rate it was
    trained at."""
    kwargs = entry.env_kwargs("sine", robot)
    return exploitability(entry.spec, {"chaser": kwargs["chaser"], "action_repeat": kwargs["action_repeat"]},
                          cfg, executor)  # fmt: skip


def best_response_table(chasers: Sequence[ChaserEntry], robot: str, cfg: BestResponseConfig, out: str | Path,
                        executor: Any) -> dict[str, Any]:  # fmt: skip
    """``chase-escape best-response``: each chaser's :func:`entry_exploitability`, one row after
    another, with the same budget and seeds for every row. ``<out>/best_response.json`` and ``.md``
    are rewritten atomically after each row, so a stopped run loses at most the row in progress and
    a rerun measures only the rows not yet in the file (a file made with another budget or robot,
    or a label that names another policy, is refused). Each row keeps its wall-clock."""
    out = Path(out)
    path = out / "best_response.json"
    budget = json.loads(json.dumps(asdict(cfg)))  # as the file holds it (tuples as lists), to compare
    result: dict[str, Any] = {"robot": robot, "budget": budget, "rows": {}}
    if path.exists():
        saved = json.loads(path.read_text())
        for key in ("robot", "budget"):
            if saved.get(key) != result[key]:
                raise ValueError(f"{path}: measured with {key} {saved.get(key)!r}, asked for {result[key]!r}; "
                                 "give another --out or the same settings")  # fmt: skip
        result = saved
    for entry in chasers:
        done = result["rows"].get(entry.label)
        if done is not None:
            if done["spec"] != entry.spec:
                raise ValueError(f"chaser {entry.label!r}: {path} holds it as {done['spec']!r}, asked for "
                                 f"{entry.spec!r}; give it another label or another --out")  # fmt: skip
            continue
        start = time.monotonic()
        measured = entry_exploitability(entry, robot, cfg, executor)
        falls = [e["fall_rate"] for e in measured["per_escapee"]]
        result["rows"][entry.label] = {"spec": entry.spec, "escape_rate": measured["escape_rate"],
                                       "fall_rate": float(np.mean(falls)), "per_escapee": measured["per_escapee"],
                                       "wall_clock_s": round(time.monotonic() - start, 1)}  # fmt: skip
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, json.dumps(result, indent=1).encode())
        atomic_write_bytes(out / "best_response.md", (best_response_markdown(result) + "\n").encode())
    return result


def best_response_markdown(result: dict[str, Any]) -> str:
    """The rows of :func:`best_response_table` as a table, their budget under it."""
    lines = ["| chaser | best-response escape % (lower is better) | falls % | not caught, per escapee % |",
             "|---|---|---|---|"]  # fmt: skip
    for label, row in result["rows"].items():
        per = ", ".join(f"{e['not_caught']:.0f}" for e in row["per_escapee"])
        lines.append(f"| {label} | {row['escape_rate']:.1f} | {row['fall_rate']:.1f} | {per} |")
    b = result["budget"]
    lines.append(f"\n{result['robot']}; per chaser {b['escapees']} fresh escapees, CMA-ES population "
                 f"{b['popsize']}, {b['iterations']} iterations of {b['train_seconds']:g}-s escape-mode rollouts "
                 f"(catch at {b['d_min']} m), then {b['test_episodes']} held-out-test episodes against each; "
                 f"seed {b['seed']}.")  # fmt: skip
    return "\n".join(lines)


__all__ = [
    "PRESETS",
    "BestResponseConfig",
    "best_response_markdown",
    "best_response_table",
    "entry_exploitability",
    "escape_rate",
    "exploitability",
    "train_best_responses",
]
