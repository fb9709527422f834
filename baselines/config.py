"""Typed trainer configurations (CleanRL style: one frozen dataclass, a help string per field).

Every field can be set from the CLI with ``--set FIELD=VALUE`` (tuples as ``1000,1000,2000``); the
resolved config is saved in the run folder's ``run.json``. The env's fields (robot, episode
length, catch distance, reward weights, control rate, physics) are one :class:`EnvConfig` that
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

from chase_escape.core.keywords import EXECUTORS, MODES, GameKeywords, check_executor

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


#: the CMA-ES chaser's policy classes (``policy=``)
POLICIES = ("mlp", "gait", "foot-gait")
#: how the chase stages of Algorithm 1 sample the ensemble (``ensemble_sampling=``)
ENSEMBLE_SAMPLING = ("uniform", "pfsp")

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


@dataclass(frozen=True)
class CMAESConfig(EnvConfig):
    seed: int = option(0, "seeds CMA-ES sampling, rollout seeds, adversary sampling and splits")
    generations: int = option(3, "N: generations of Algorithm 1")
    chase_iterations: tuple[int, ...] = option((1000, 1000, 2000), "N_p per generation (CMA iterations)")
    escape_iterations: int = option(200, "N_a: CMA iterations per escapee per generation")
    escapees_per_generation: int = option(8, "K: escapees trained per generation")
    heldout_per_generation: int = option(4, "of those, held out for the unseen-adversary test")
    chaser_popsize: int = option(256, "CMA-ES population of the chaser")
    escapee_popsize: int = option(256, "CMA-ES population of each escapee")
    sigma0: float = option(0.1, "CMA-ES initial step size")
    warm_sigma0: float = option(
        0.0,
        "CMA-ES initial step size of the chase stages warm-started from a previous "
        "generation's chaser (0: sigma0, the paper's restart)",
    )
    diagonal: bool = option(True, "diagonal covariance (full CMA learns nothing at ~6.7k dimensions)")
    chase_rollouts: int = option(8, "rollouts per chaser candidate, each against a sampled adversary")
    ensemble_sampling: str = option(
        "uniform",
        "how Algorithm 1's chase stages sample adversaries from the ensemble: uniform (the paper's) or "
        "pfsp (prioritised fictitious self-play: weight (1 - c)^2 with c the chaser's latest catch rate "
        "against the adversary, floored; not in the paper)",
    )
    chase_mode: str = option(
        "chase",
        "the chase stages' training rollouts: chase (a fall ends the episode, the paper's and the tests' "
        "rule) or escape (a fallen chaser stays down until the time limit); evaluations always use chase",
    )
    escape_rollouts: int = option(1, "rollouts per escapee candidate")
    escape_d_min_range: tuple[float, float] = option((0.5, 1.0), "each escapee's d_min is drawn from (low, high]")
    escapee_forward: bool = option(
        False,
        "learned escapees command forward speeds only, v in [0, 2] m/s (the paper's 'desired forward "
        "speed'; MLP output tanh_forward); False: v in [-2, 2], reversing allowed",
    )
    symmetry_weight: float = option(0.0005, "w3 of Eq. 1 (applied by the rollout API)")
    hidden: tuple[int, ...] = option((64, 64), "hidden layer widths of every policy")
    extra_escapees: tuple[str, ...] = option((), "registered escapee names added to the initial ensemble beside pi_a^0")
    eval_every: int = option(10, "evaluate the chaser's CMA mean every this many iterations")
    eval_episodes: int = option(20, "episodes per evaluation of the CMA mean")
    executor: str = option("pool", " or ".join((", ".join(EXECUTORS[:-1]), EXECUTORS[-1])))
    workers: int = option(2, "pool / Ray workers")
    batched: bool = option(
        True,
        "kinematic chasers: step each worker's episodes as one array batch "
        "(chase_escape.envs.batched; returns equal to ~1e-12, outcomes exactly)",
    )
    # Learning-speed levers (docs/training.md); the defaults are the paper's protocol.
    policy: str = option(
        "mlp",
        "chaser policy: mlp (the paper's), gait (an MLP modulating a joint-space trot "
        "generator, PMTG) or foot-gait (modulating a foot-space trot that steers)",
    )
    obs_norm: bool = option(False, "normalise the chaser's observations by their running mean / std (ARS)")
    mirrored: bool = option(False, "mirrored (antithetic) sampling: candidates in pairs mean +- sigma z")
    mean_lr: float = option(1.0, "CMA-ES learning rate of the mean (pycma CMA_cmean)")
    curriculum_iterations: int = option(
        0,
        "episode-length curriculum: the training episodes grow linearly from curriculum_start_steps to "
        "max_steps over the run's first this many chase iterations (0: none, the paper's)",
    )
    curriculum_start_steps: int = option(0, "with curriculum_iterations: the first chase iteration's episode length")

    def env_kwargs(self, scenario: str, mode: str) -> dict[str, Any]:
        """Keywords of the env every rollout of this run uses (``max_steps`` counts policy steps)."""
        return self.env_keywords(scenario=scenario, mode=mode)

    def chase_episode_steps(self, chase_iteration: int) -> int:
        """The training episodes' length (policy steps) at the run's ``chase_iteration``-th chase
        iteration (from 0, counted over every chase stage): ``max_steps``, or with the curriculum a
        linear ramp from ``curriculum_start_steps`` reaching ``max_steps`` at ``curriculum_iterations``.
        Evaluations always run the full ``max_steps``."""
        n = self.curriculum_iterations
        if n == 0 or chase_iteration >= n:
            return self.max_steps
        start = self.curriculum_start_steps
        return start + round((self.max_steps - start) * chase_iteration / n)

    def __post_init__(self) -> None:
        self.check_env()
        # pycma needs two candidates to rank; every count below is used as a divisor or a range.
        self.check_minimums(
            {"generations": 1, "chase_iterations": 1, "escape_iterations": 1, "escapees_per_generation": 1,
             "chaser_popsize": 2, "escapee_popsize": 2, "chase_rollouts": 1, "escape_rollouts": 1,
             "eval_every": 1, "eval_episodes": 1, "workers": 1, "hidden": 1, "warm_sigma0": 0},
            positive=("sigma0",),
        )  # fmt: skip
        check_executor(self.executor)
        low, high = self.escape_d_min_range
        if not 0 < low < high:
            raise ValueError(f"escape_d_min_range: expected 0 < low < high, got {self.escape_d_min_range}")
        if len(self.chase_iterations) < self.generations:
            raise ValueError(
                f"chase_iterations: expected {self.generations} values (one per generation), "
                f"got {self.chase_iterations}"
            )
        if not 0 <= self.heldout_per_generation < max(self.escapees_per_generation, 1):
            raise ValueError("heldout_per_generation: expected fewer held-out than trained escapees per generation")
        if self.ensemble_sampling not in ENSEMBLE_SAMPLING:
            raise ValueError(f"ensemble_sampling: expected one of {ENSEMBLE_SAMPLING}, got {self.ensemble_sampling!r}")
        if self.chase_mode not in MODES:
            raise ValueError(f"chase_mode: expected one of {MODES}, got {self.chase_mode!r}")
        if self.policy not in POLICIES:
            raise ValueError(f"policy: expected one of {POLICIES}, got {self.policy!r}")
        if self.policy != "mlp" and self.chaser != "laikago":
            raise ValueError(f"policy: {self.policy!r} drives the Laikago's joints, got chaser={self.chaser!r}")
        if self.policy != "mlp" and self.symmetry_weight:
            raise ValueError(f"symmetry_weight: expected 0 with policy={self.policy!r} (the gait's phase is "
                             "episode state)")  # fmt: skip
        if self.mirrored and self.chaser_popsize % 2:
            raise ValueError(f"chaser_popsize: mirrored sampling needs an even population, got {self.chaser_popsize}")
        if not 0 < self.mean_lr <= 1:
            raise ValueError(f"mean_lr: expected a learning rate in (0, 1], got {self.mean_lr}")
        if self.curriculum_iterations < 0:
            raise ValueError(f"curriculum_iterations: expected >= 0, got {self.curriculum_iterations}")
        if self.curriculum_iterations and not 1 <= self.curriculum_start_steps < self.max_steps:
            raise ValueError(
                f"curriculum_start_steps: expected 1 <= steps < max_steps={self.max_steps} with "
                f"curriculum_iterations={self.curriculum_iterations}, got {self.curriculum_start_steps}"
            )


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
