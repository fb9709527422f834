"""The CMA-ES trainers' config: Algorithm 1's generations, stage budgets, population and ensemble,
on top of the env fields every trainer shares (:class:`~..common.config.EnvConfig`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from chase_escape.core.keywords import EXECUTORS, MODES, check_executor

from ..common.config import EnvConfig, option

#: the CMA-ES chaser's policy classes (``policy=``)
POLICIES = ("mlp", "gait", "foot-gait")
#: how the chase stages of Algorithm 1 sample the ensemble (``ensemble_sampling=``)
ENSEMBLE_SAMPLING = ("uniform", "pfsp")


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
    init_chaser: str = option(
        "",
        "a saved chaser policy (.npz) the first chase stage starts from: its parameters as the CMA mean, its "
        "observation statistics as the normaliser's (the same robot, control rate, policy class and network; "
        "empty: zeros, the paper's start)",
    )
    init_sigma0: float = option(
        0.0, "with init_chaser: the first chase stage's initial step size (0: warm_sigma0, else sigma0)"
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
             "eval_every": 1, "eval_episodes": 1, "workers": 1, "hidden": 1, "warm_sigma0": 0, "init_sigma0": 0},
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


__all__ = ["ENSEMBLE_SAMPLING", "POLICIES", "CMAESConfig"]
