"""The algorithm contract every trainer follows, and the registry ``chase-escape train`` reads.

An algorithm is built as ``cls(config, run_dir, resume=False)`` and offers:

- ``train(max_iterations=None, callback=None) -> bool``: run (or continue) training, checkpointing
  after every iteration; ``callback(row) -> bool`` sees each iteration's log row and stops
  training by returning ``False`` (the SB3 callback contract); returns whether training finished;
- ``policies() -> dict``: the current policies (``"chaser"`` and, where there are any, the
  escapee ``"ensemble"`` and ``"heldout"`` sets);
- ``run_dir``: where the checkpoint, logs, plots and ``.npz`` policies live.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from chase_escape.checkpoint import atomic_write_bytes


class Algorithm(Protocol):
    run_dir: Path

    def train(self, max_iterations: int | None = None, callback: Callable[[dict], bool] | None = None) -> bool: ...

    def policies(self) -> dict[str, Any]: ...


def open_run_dir(run_dir: Path, algo: str, config: Any, resume: bool, marker: str = "checkpoint.pkl") -> None:
    """Check a run folder before training: ``resume`` needs ``marker`` and the same algo and config
    (``run.json``); a fresh run needs a folder without ``marker``, and gets its ``run.json``."""
    if resume:
        if not (run_dir / marker).exists():
            raise FileNotFoundError(f"--resume: no {marker} in {run_dir}")
        saved = json.loads((run_dir / "run.json").read_text())
        if saved["algo"] != algo or type(config).from_json(json.dumps(saved["config"])) != config:
            raise ValueError(
                f"--resume: {run_dir} holds a run with another algo or config; "
                "resume it with the same --algo, --preset and --set"
            )
        return
    if (run_dir / marker).exists():
        raise FileExistsError(f"{run_dir} already holds a run; pass --resume or choose another --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    run = {"algo": algo, "config": json.loads(config.to_json())}
    atomic_write_bytes(run_dir / "run.json", json.dumps(run, indent=1).encode())


def _cmaes(name: str):
    def build(config: Any, run_dir: str | Path, resume: bool = False) -> Algorithm:
        from .adversarial import CMAESTrainer

        return CMAESTrainer(name, config, run_dir, resume=resume)

    return build


def _matd3(name: str):
    def build(config: Any, run_dir: str | Path, resume: bool = False) -> Algorithm:
        from .matd3 import MATD3Trainer

        return MATD3Trainer(name, config, run_dir, resume=resume)

    return build


def _sb3(name: str):
    def build(config: Any, run_dir: str | Path, resume: bool = False) -> Algorithm:
        from .sb3 import SB3Trainer

        return SB3Trainer(name, config, run_dir, resume=resume)

    return build


CMAES_ALGORITHMS = ("cmaes-adversarial", "cmaes-single", "cmaes-cone", "cmaes-circular", "cmaes-zigzag")
ACTOR_CRITIC_ALGORITHMS = ("maddpg", "matd3")
SB3_ALGORITHMS = ("sb3-ppo", "sb3-sac")
ALGORITHMS: dict[str, Callable[..., Algorithm]] = {
    **{name: _cmaes(name) for name in CMAES_ALGORITHMS},
    **{name: _matd3(name) for name in ACTOR_CRITIC_ALGORITHMS},
    **{name: _sb3(name) for name in SB3_ALGORITHMS},
}


def default_config(name: str, preset: str = "demo") -> Any:
    """The config an algorithm starts from: a CMA-ES preset, MATD3's defaults (MADDPG's settings
    for ``maddpg``) or SB3's; ``--set`` then overrides fields."""
    if name in SB3_ALGORITHMS:
        from .sb3 import SB3Config

        return SB3Config()
    if name in ACTOR_CRITIC_ALGORITHMS:
        from .matd3 import config_for

        return config_for(name)
    from .presets import preset as cmaes_preset

    return cmaes_preset(preset)


def make_algorithm(name: str, config: Any, run_dir: str | Path, resume: bool = False) -> Algorithm:
    if name not in ALGORITHMS:
        raise ValueError(f"--algo: expected one of {sorted(ALGORITHMS)}, got {name!r}")
    return ALGORITHMS[name](config, run_dir, resume=resume)
