"""Typed trainer configurations (CleanRL style: one frozen dataclass, a help string per field).

Every field can be set from the CLI with ``--set FIELD=VALUE`` (tuples as ``1000,1000,2000``); the
resolved config is saved in the run folder's ``run.json``. Each family keeps its config beside
its trainer (``cmaes/config.py``, ``actor_critic/trainer.py``, ``sb3/trainer.py``). The env's
fields (robot, episode length, catch distance, reward weights, control rate, physics) are one
:class:`EnvConfig` that
every trainer's config extends, so ``--set d_min=0.6`` means the same for CMA-ES, MADDPG / MATD3
and SB3; each trainer keeps its own defaults for them (the kinematic trainers start on the
unicycle at 50 Hz).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, get_args, get_origin, get_type_hints

from chase_escape.core.keywords import GameKeywords

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


def option(default: Any, help: str) -> Any:
    """A config field with its default and the help text that `--set` and `--help` show."""
    return field(default=default, metadata={"help": help})


class ConfigMixin:
    """JSON round trip, ``--set`` overrides and help for the trainer config dataclasses."""

    def to_json(self: DataclassInstance) -> str:
        return json.dumps(dataclasses.asdict(self), indent=1)

    @classmethod
    def from_json(cls, text: str):
        data = json.loads(text)
        hints = get_type_hints(cls)
        for k, v in data.items():
            if get_origin(hints[k]) is tuple:
                data[k] = tuple(v)
        return cls(**data)

    def override(self: DataclassInstance, assignments: list[str]):
        """Apply ``FIELD=VALUE`` strings, parsed by each field's type."""
        hints = get_type_hints(type(self))
        names = {f.name for f in fields(self)}
        changes: dict[str, Any] = {}
        for item in assignments:
            key, sep, raw = item.partition("=")
            if not sep or key not in names:
                raise ValueError(f"--set: expected FIELD=VALUE with FIELD one of {sorted(names)}, got {item!r}")
            changes[key] = _parse(hints[key], raw, key)
        return dataclasses.replace(self, **changes)

    def check_minimums(self, minimums: dict[str, float], positive: tuple[str, ...] = ()) -> None:
        """Raise ``ValueError`` naming the first field below its minimum (``positive``: must be > 0);
        called from ``__post_init__``, so a bad value fails before any run folder exists."""
        for name, low in minimums.items():
            values = getattr(self, name)
            for v in values if isinstance(values, tuple) else (values,):
                if not v >= low:
                    raise ValueError(f"{name}: expected values >= {low:g}, got {values!r}")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive finite number, got {v!r}")

    @classmethod
    def help_text(cls: type[DataclassInstance]) -> str:
        return "\n".join(f"  {f.name} = {f.default!r}: {f.metadata['help']}" for f in fields(cls))


ENV_HELP = {
    "chaser": "chaser robot: laikago, unicycle or agile",
    "max_steps": "episode length in env steps (each action_repeat x 0.002 s)",
    "action_repeat": "0.002 s simulation steps per policy step (1: the policy at 500 Hz)",
}


@dataclass(frozen=True)
class EnvConfig(ConfigMixin):
    """The env keywords every trainer config shares (:class:`chase_escape.ChaseEscapeEnv`'s)."""

    chaser: str = option("laikago", ENV_HELP["chaser"])
    max_steps: int = option(2000, ENV_HELP["max_steps"])
    d_min: float = option(0.5, "catch distance (m) when training the chaser")
    catch_bonus: float = option(1.0, "w1 of Eq. 1")
    pose_weight: float = option(0.0005, "w2 of Eq. 1")
    fall_penalty: float = option(0.0, "subtracted from the chaser's return at its first fall (not in the paper: 0)")
    fall_time_penalty: float = option(
        0.0, "also subtracted at that fall, per second of episode it cuts short (chase mode; not in the paper: 0)"
    )
    action_repeat: int = option(1, ENV_HELP["action_repeat"])
    action_scale: float = option(
        0.5, "the Laikago's desired-angle offset per action unit (rad): q_des = q_ref + action_scale a"
    )
    solver_iterations: int = option(50, "PyBullet solver iterations (PyBullet's default 50)")
    progress_discount: str = option(
        "paper",
        "Eq. 1's heading discount e^-|theta|: paper (on every distance change) or gains (on gains only, "
        "a loss counted in full; not in the paper)",
    )

    def env_keywords(self, **extra: Any) -> dict[str, Any]:
        """The env keywords of these fields, plus ``extra`` (``scenario``, ``mode``)."""
        return {"chaser": self.chaser_spec(), **extra, "max_steps": self.max_steps, "d_min": self.d_min,
                "catch_bonus": self.catch_bonus, "pose_weight": self.pose_weight, "fall_penalty": self.fall_penalty,
                "fall_time_penalty": self.fall_time_penalty, "action_repeat": self.action_repeat,
                "num_solver_iterations": self.solver_iterations,
                "progress_discount": self.progress_discount}  # fmt: skip

    def chaser_spec(self) -> Any:
        """The env's ``chaser`` keyword: the robot's name, or a ``LaikagoConfig`` with ``action_scale``."""
        from chase_escape.robots import chaser_spec

        return chaser_spec(self.chaser, self.action_scale)

    def robot_metadata(self) -> dict[str, Any]:
        """What a saved chaser policy records of its robot, so that evaluations rebuild the same one."""
        meta = {"robot": self.chaser, "action_repeat": self.action_repeat}
        if self.chaser == "laikago":
            meta["action_scale"] = self.action_scale
        return meta

    def check_env(self) -> None:
        """The env fields checked as every API of the game checks them (:class:`GameKeywords`, the
        same messages), plus the config's own (called from each trainer config's ``__post_init__``)."""
        from chase_escape.robots import CHASERS

        if self.chaser not in CHASERS:
            raise ValueError(f"chaser: expected one of {sorted(CHASERS)}, got {self.chaser!r}")
        self.check_minimums({"solver_iterations": 1}, positive=("action_scale",))
        GameKeywords(**self.env_keywords())  # chaser_spec() inside: action_scale on a robot other than the Laikago


def _parse(hint: Any, raw: str, key: str) -> Any:
    try:
        if get_origin(hint) is tuple:
            item = get_args(hint)[0]
            return tuple(item(x.strip()) for x in raw.split(",") if x.strip())
        if hint is bool:
            if raw.lower() not in ("true", "false", "1", "0"):
                raise ValueError(raw)
            return raw.lower() in ("true", "1")
        return hint(raw)
    except ValueError:
        raise ValueError(f"--set {key}: cannot read {raw!r} as {hint}") from None
