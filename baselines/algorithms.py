"""The registry of training algorithms: what ``chase-escape train``, ``grid`` and ``eval --run`` use.

Each entry names a family (``cmaes``, ``actor-critic`` or ``sb3``), builds its trainer as
``cls(config, run_dir, resume=False)`` (the contract in :mod:`chase_escape_baselines.common.base`), and declares its
config class and named presets. Trainers are imported only when built, so listing the algorithms
needs neither torch nor cma.
"""

from __future__ import annotations

import importlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .common.base import Algorithm, RunError

if TYPE_CHECKING:
    from .common.config import ConfigMixin

#: Per family, where its trainer and config classes live ("module:attr", imported when first used).
_FAMILIES = {
    "cmaes": (".cmaes.trainer:CMAESTrainer", ".cmaes.config:CMAESConfig"),
    "actor-critic": (".actor_critic.trainer:MATD3Trainer", ".actor_critic.trainer:MATD3Config"),
    "sb3": (".sb3.trainer:SB3Trainer", ".sb3.trainer:SB3Config"),
}


def _load(ref: str) -> Any:
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module, __package__), attr)


@dataclass(frozen=True)
class AlgorithmSpec:
    name: str
    family: str  # a key of _FAMILIES
    default_preset: str

    def trainer_class(self) -> type:
        return _load(_FAMILIES[self.family][0])

    def config_class(self) -> type[ConfigMixin]:
        return _load(_FAMILIES[self.family][1])

    def presets(self) -> dict[str, Any]:
        """The named starting configs of this algorithm."""
        if self.family == "cmaes":
            from .cmaes.presets import PRESETS

            return dict(PRESETS)
        if self.family == "actor-critic":
            from .actor_critic.trainer import config_for

            return {"default": config_for(self.name)}  # MADDPG: MATD3 with its three settings changed
        return {"default": self.config_class()()}

    def build(self, config: Any, run_dir: str | Path, resume: bool = False) -> Algorithm:
        return self.trainer_class()(self.name, config, run_dir, resume=resume)


#: not in the paper: ``cmaes-straight``, the top-speed test's chaser (scenarios.Straight), and
#: ``cmaes-turn``, the Laikago locomotion prior's (scenarios.Turn)
CMAES_ALGORITHMS = (
    "cmaes-adversarial",
    "cmaes-single",
    "cmaes-cone",
    "cmaes-circular",
    "cmaes-zigzag",
    "cmaes-straight",
    "cmaes-turn",
)
ACTOR_CRITIC_ALGORITHMS = ("maddpg", "matd3")
SB3_ALGORITHMS = ("sb3-ppo", "sb3-sac")
ALGORITHMS: dict[str, AlgorithmSpec] = {
    **{n: AlgorithmSpec(n, "cmaes", "demo") for n in CMAES_ALGORITHMS},
    **{n: AlgorithmSpec(n, "actor-critic", "default") for n in ACTOR_CRITIC_ALGORITHMS},
    **{n: AlgorithmSpec(n, "sb3", "default") for n in SB3_ALGORITHMS},
}


def algorithm(name: str) -> AlgorithmSpec:
    if name not in ALGORITHMS:
        raise ValueError(f"--algo: expected one of {sorted(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name]


def default_config(name: str, preset: str | None = None) -> Any:
    """The config an algorithm starts from: its ``preset`` (``None``: its default one); ``--set``
    then overrides fields. An algorithm's unknown preset is an error naming the ones it has."""
    spec = algorithm(name)
    presets = spec.presets()
    key = spec.default_preset if preset is None else preset
    if key not in presets:
        raise ValueError(f"--preset: {name} has the presets {sorted(presets)}, got {preset!r}")
    return presets[key]


def make_algorithm(name: str, config: Any, run_dir: str | Path, resume: bool = False) -> Algorithm:
    return algorithm(name).build(config, run_dir, resume=resume)


def read_run(run_dir: str | Path) -> tuple[AlgorithmSpec, Any]:
    """The algorithm and the config a run folder was trained with (from its ``run.json``)."""
    path = Path(run_dir) / "run.json"
    try:
        run = json.loads(path.read_text())
        spec = algorithm(run["algo"])
        config = spec.config_class().from_json(json.dumps(run["config"]))
    except FileNotFoundError:
        raise RunError(f"{run_dir}: no run.json, not a training run folder") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise RunError(f"{path}: not a run.json this package can read ({exc})") from None
    return spec, config
