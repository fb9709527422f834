"""The game's keywords, checked in one place for every API that takes them (the PettingZoo env,
the single-agent views built on it and the batched game), so each refuses the same bad values
with the same message. Pure: no simulator, no PettingZoo."""

from __future__ import annotations

import math
import numbers
from typing import Any, NamedTuple

MODES = ("chase", "escape")
#: how episodes are run (:func:`chase_escape.runtime.executors.make_executor`); the CLI and trainer configs read it
EXECUTORS = ("serial", "pool", "ray")


def check_executor(kind: Any) -> str:
    if kind not in EXECUTORS:
        raise ValueError(f"executor: expected one of {EXECUTORS}, got {kind!r}")
    return kind


class GameKeywords(NamedTuple):
    """The checked, normalised values (``max_steps`` ``None``: the scenario's)."""

    mode: str
    max_steps: int | None
    d_min: float
    fall_penalty: float
    fall_time_penalty: float
    action_repeat: int


def check_game_keywords(mode: Any, max_steps: Any, d_min: Any, fall_penalty: Any, fall_time_penalty: Any,
                        action_repeat: Any) -> GameKeywords:  # fmt: skip
    """Each keyword checked (a ``ValueError`` / ``TypeError`` naming it, what was expected and what
    arrived), or the normalised values."""
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    if not (_whole(action_repeat) and action_repeat >= 1):
        raise ValueError(f"action_repeat: expected an integer >= 1, got {action_repeat!r}")
    for name, value in (("fall_penalty", fall_penalty), ("fall_time_penalty", fall_time_penalty)):
        if not (
            isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value) and value >= 0
        ):
            raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return GameKeywords(mode, check_max_steps(max_steps), check_d_min(d_min), float(fall_penalty),
                        float(fall_time_penalty), int(action_repeat))  # fmt: skip


def check_max_steps(value: Any) -> int | None:
    if value is not None and not (_whole(value) and value >= 1):
        raise ValueError(f"max_steps: expected an integer >= 1 (env steps) or None, got {value!r}")
    return None if value is None else int(value)


def check_d_min(value: Any) -> float:
    try:
        d_min = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"d_min: expected a positive number of metres, got {value!r}") from None
    if not (math.isfinite(d_min) and d_min > 0):
        raise ValueError(f"d_min: expected a positive finite number of metres, got {value!r}")
    return d_min


def _whole(value: Any) -> bool:
    """An integer, or a float with an integer value (``2000.0``); never a bool."""
    return isinstance(value, (numbers.Integral, float)) and not isinstance(value, bool) and float(value).is_integer()
