"""The game's keywords (:class:`GameKeywords`), checked in one place for every API that takes them
(the PettingZoo env, the single-agent views built on it, the batched game and the trainer
configs), so each refuses the same bad values with the same message; and the executor names.
Pure: no simulator, no PettingZoo."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Any

from chase_escape.core.rewards import check_progress_discount
from chase_escape.core.scenarios import scenario_config

MODES = ("chase", "escape")
#: how episodes are run (:func:`chase_escape.runtime.executors.make_executor`); the CLI and trainer configs read it
EXECUTORS = ("serial", "pool", "ray")


def check_executor(kind: Any) -> str:
    if kind not in EXECUTORS:
        raise ValueError(f"executor: expected one of {EXECUTORS}, got {kind!r}")
    return kind


@dataclass(frozen=True)
class GameKeywords:
    """The game's keywords, one validated description that every API of the game takes: the
    PettingZoo env (:func:`chase_escape.parallel_env`, :func:`chase_escape.env`), the single-agent
    views (``ChaserEnv`` / ``EscapeeEnv``), the batched game (``BatchedGame``,
    ``BatchedParallelEnv``) and, through their ``env_keywords()``, the trainer configs. Building
    one checks every field (a ``ValueError`` / ``TypeError`` naming it, what was expected and what
    arrived) and stores it normalised (``int`` / ``float``, the scenario as its config).

    Args:
        chaser: ``"laikago"``, ``"unicycle"``, ``"agile"`` or a robot config (``LaikagoConfig`` /
            ``UnicycleConfig`` / ``AgileConfig``); resolved by the env, which builds the robot.
        scenario: ``"static_zigzag"``, ``"cone"``, ``"circular"``, ``"straight"``, ``"turn"``, ``"zigzag"``,
            ``"sine"``, ``"learned"``, ``"unseen"`` or a scenario config (:mod:`chase_escape.core.scenarios`).
        mode: ``"chase"`` (a fall ends the episode) or ``"escape"`` (only the time limit does).
        max_steps: episode length in **env steps**; ``None`` takes the scenario's (2000, sine 10000).
            One env step is ``0.002 * action_repeat`` s, so the paper's 2000-step "4 s" episode is
            4 s at ``action_repeat=1`` and 40 s at ``action_repeat=10``: for a length in seconds
            pass ``max_steps=round(seconds / (0.002 * action_repeat))``.
        d_min: catch distance (m); ``reset(options={"d_min": x})`` changes it per episode.
        catch_bonus: w1 of Eq. 1.
        pose_weight: w2 of Eq. 1.
        fall_penalty: subtracted once, at the chaser's first fall in an episode (not in the paper; 0).
        fall_time_penalty: also subtracted at that fall, per second of the episode it cuts short
            (``"chase"`` mode; not in the paper; 0).
        action_repeat: 0.002 s simulation steps per env step (1: control at 500 Hz); it also
            scales the wall time of ``max_steps`` (above) and the env's ``metadata["render_fps"]``.
        escapee: the dot-bot's numbers (a ``DotBotConfig``); ``None``: its defaults.
        num_solver_iterations: PyBullet solver iterations (PyBullet's default 50; the kinematic
            chasers simulate nothing and ignore it).
        progress_discount: ``"paper"`` (Eq. 1: the heading discount on every distance change) or
            ``"gains"`` (on gains only; a loss counts in full. Not in the paper).
    """

    chaser: Any = "laikago"
    scenario: Any = "cone"
    mode: str = "chase"
    max_steps: int | None = None
    d_min: float = 0.5
    catch_bonus: float = 1.0
    pose_weight: float = 0.0005
    fall_penalty: float = 0.0
    fall_time_penalty: float = 0.0
    action_repeat: int = 1
    escapee: Any = None
    num_solver_iterations: int = 50
    progress_discount: str = "paper"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode: expected one of {MODES}, got {self.mode!r}")
        if not (_whole(self.action_repeat) and self.action_repeat >= 1):
            raise ValueError(f"action_repeat: expected an integer >= 1, got {self.action_repeat!r}")
        for name in ("fall_penalty", "fall_time_penalty"):
            value = getattr(self, name)
            if not (_real(value) and value >= 0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
        for name in ("catch_bonus", "pose_weight"):
            if not _real(getattr(self, name)):
                raise ValueError(f"{name}: expected a finite number, got {getattr(self, name)!r}")
        if not (_whole(self.num_solver_iterations) and self.num_solver_iterations >= 1):
            raise ValueError(f"num_solver_iterations: expected an integer >= 1, got {self.num_solver_iterations!r}")
        normalised = {
            "max_steps": check_max_steps(self.max_steps),
            "d_min": check_d_min(self.d_min),
            "scenario": scenario_config(self.scenario),
            "progress_discount": check_progress_discount(self.progress_discount),
            "action_repeat": int(self.action_repeat),
            "num_solver_iterations": int(self.num_solver_iterations),
            **{name: float(getattr(self, name)) for name in ("catch_bonus", "pose_weight", "fall_penalty",
                                                              "fall_time_penalty")},
        }  # fmt: skip
        for name, value in normalised.items():
            object.__setattr__(self, name, value)  # a frozen dataclass normalises its own fields

    @classmethod
    def from_keywords(cls, owner: str, keywords: dict[str, Any]) -> GameKeywords:
        """Build from an API's ``**keywords``, an unknown keyword being a ``TypeError`` that names
        ``owner`` and the keywords it takes."""
        unknown = sorted(set(keywords) - set(GAME_KEYWORDS))
        if unknown:
            raise TypeError(f"{owner}: unexpected keyword {unknown[0]!r}; expected some of {list(GAME_KEYWORDS)}")
        return cls(**keywords)

    @property
    def episode_steps(self) -> int:
        """``max_steps``, or the scenario's length where it is ``None``."""
        return self.max_steps if self.max_steps is not None else self.scenario.max_steps


#: the game's keyword names, in :class:`GameKeywords`' order
GAME_KEYWORDS: tuple[str, ...] = tuple(f.name for f in fields(GameKeywords))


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


def _real(value: Any) -> bool:
    """A finite real number; never a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _whole(value: Any) -> bool:
    """An integer, or a float with an integer value (``2000.0``); never a bool."""
    return isinstance(value, (numbers.Integral, float)) and not isinstance(value, bool) and float(value).is_integer()
