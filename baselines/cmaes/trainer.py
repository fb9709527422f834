"""The CMA-ES trainer of every ``cmaes-*`` algorithm: Algorithm 1 and its baselines, resumable.

Which stages an algorithm runs (Algorithm 1's generations of LearnToChase / LearnToEscape,
``pi_single``, the hand-designed cone / circular / zigzag runs) is :mod:`.stages`; this module runs
them, each a run of CMA iterations (ask -> evaluate through the executor -> tell):

- chase stages train the chaser against a still target of the stage's scenario (generation 1 of
  Algorithm 1: the static zigzag escapee pi_a^0) or, in the ``learned`` scenario, against
  adversaries sampled from the ensemble (which starts as pi_a^0 plus any ``extra_escapees`` by
  name; ``cmaes-single``: only the newest trained adversary), the chaser warm-started from the
  previous mean; the paper samples them uniformly, ``ensemble_sampling="pfsp"`` by
  :func:`pfsp_weights`;
- escape stages (LearnToEscape) train K escapees from random weights, each with its own d_min
  from (0.5, 1.0], in ``escape`` mode (a fall does not end the episode), side by side; a random
  split sends K - H of them to the ensemble and H to the held-out set.

A candidate's fitness is its mean return over ``chase_rollouts`` rollouts; every candidate of an
iteration meets the same (seed, adversary) pairs (common random numbers), which keeps the ranking
stable. The whole trainer state (pycma objects with their generators, our generator, the
ensemble, the logs) is written atomically after every iteration as plain data
(:mod:`..common.checkpoint_format`: arrays and JSON, nothing unpickled), so ``resume=True`` continues a
killed run exactly: the resumed run's numbers equal an uninterrupted run's.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.core.metrics import summarize
from chase_escape.core.records import EpisodeSpec
from chase_escape.policies.escapees import MLPEscapee, make_escapee
from chase_escape.policies.gaits import FootTrotGenerator, GaitPolicy, TrotGenerator, load_policy
from chase_escape.policies.mlp import MLPPolicy
from chase_escape.policies.normalisation import RunningMeanStd
from chase_escape.robots import DotBot, chaser_dims
from chase_escape.robots.world import SIM_TIMESTEP
from chase_escape.runtime.evaluation import NamedEscapee, evaluation_tasks
from chase_escape.runtime.executors import EpisodeTask, make_executor

from ..common.base import RunError
from ..common.checkpoint_format import CHECKPOINT
from ..common.plots import learning_curve
from ..common.run_folder import RunFolder, eval_metrics
from .cma import CMAES, cmaes_from_tree, cmaes_to_tree
from .config import CMAESConfig
from .escape import learn_to_escape_step
from .stages import Stage, plan_stages

#: how many observations a prior's statistics count as when its file does not say (init_chaser)
INIT_OBS_COUNT = 1_000_000
EVAL_SEED = 1_000_000  # evaluation episodes use seeds of their own, the same at every evaluation
#: PFSP's weighting (prioritised fictitious self-play, Vinyals et al. 2019, AlphaStar's "hard"
#: f(c) = (1 - c)^p): adversaries the chaser catches least are met most
PFSP_POWER = 2.0
#: the least weight an adversary keeps, so that one the chaser always catches is still met now and
#: then and its catch rate stays current
PFSP_FLOOR = 0.05


def pfsp_weights(catch_rates: Sequence[float | None]) -> np.ndarray:
    """The probability of meeting each adversary in ``ensemble_sampling="pfsp"``: ``max((1 - c)^2,
    PFSP_FLOOR)`` normalised, with ``c`` the chaser's catch rate (0-1) against it in the latest
    chase iteration that met it (``None``, never met: 0, so that a new adversary is met soon). The
    rate is the share of that iteration's episodes against it (every candidate's) with a catch."""
    c = np.array([0.0 if r is None else float(r) for r in catch_rates])
    w = np.maximum((1.0 - c) ** PFSP_POWER, PFSP_FLOOR)
    return w / w.sum()


@dataclass
class Adversary:
    name: str  # for params None, a registered escapee name (pi_a^0 is "static")
    params: np.ndarray | None
    d_min: float
    generation: int


@dataclass
class TrainState:
    rng: np.random.Generator
    chaser_params: np.ndarray
    stage: int = 0
    iteration: int = 0
    chaser_cma: CMAES | None = None
    escape_cmas: list[CMAES] = field(default_factory=list)
    escape_d_mins: list[float] = field(default_factory=list)
    ensemble: list[Adversary] = field(default_factory=list)
    heldout: list[Adversary] = field(default_factory=list)
    log: list[dict[str, Any]] = field(default_factory=list)
    steps: int = 0
    seconds: float = 0.0
    obs_rms: RunningMeanStd | None = None  # the chaser's observation statistics (obs_norm)
    algo: str = ""  # which trainer wrote it (checked on resume)
    opponent_catch: dict[str, float] = field(default_factory=dict)  # pfsp: latest catch rate per adversary

    def to_tree(self) -> dict[str, Any]:
        """The state as plain data for :mod:`..common.checkpoint_format` (no object is pickled)."""
        rms = self.obs_rms
        return {
            "rng": self.rng.bit_generator.state, "chaser_params": self.chaser_params, "stage": self.stage,
            "iteration": self.iteration,
            "chaser_cma": None if self.chaser_cma is None else cmaes_to_tree(self.chaser_cma),
            "escape_cmas": [cmaes_to_tree(c) for c in self.escape_cmas], "escape_d_mins": list(self.escape_d_mins),
            "ensemble": [vars(a) for a in self.ensemble], "heldout": [vars(a) for a in self.heldout],
            "log": self.log, "steps": self.steps, "seconds": self.seconds, "algo": self.algo,
            "opponent_catch": dict(self.opponent_catch),
            "obs_rms": None if rms is None else {"count": rms.count, "mean": rms.mean, "m2": rms.m2},
        }  # fmt: skip

    @classmethod
    def from_tree(cls, tree: dict[str, Any]) -> TrainState:
        rng = np.random.default_rng()
        rng.bit_generator.state = tree["rng"]
        rms = None
        if tree["obs_rms"] is not None:
            rms = RunningMeanStd(len(tree["obs_rms"]["mean"]))
            rms.count, rms.mean, rms.m2 = int(tree["obs_rms"]["count"]), tree["obs_rms"]["mean"], tree["obs_rms"]["m2"]
        cma = tree["chaser_cma"]
        return cls(
            rng, tree["chaser_params"], int(tree["stage"]), int(tree["iteration"]),
            None if cma is None else cmaes_from_tree(cma), [cmaes_from_tree(c) for c in tree["escape_cmas"]],
            [float(d) for d in tree["escape_d_mins"]], [Adversary(**a) for a in tree["ensemble"]],
            [Adversary(**a) for a in tree["heldout"]], tree["log"], int(tree["steps"]), float(tree["seconds"]),
            rms, str(tree["algo"]),
            # checkpoints written before ensemble_sampling have none (their runs sampled uniformly)
            {str(k): float(v) for k, v in tree.get("opponent_catch", {}).items()},
        )  # fmt: skip


class CMAESTrainer:
    """CMA-ES trainer for one of the ``cmaes-*`` algorithms (see the module docstring)."""

    def __init__(self, algo: str, config: CMAESConfig, run_dir: str | Path, resume: bool = False) -> None:
        self.algo, self.cfg = algo, config
        self.run_dir = Path(run_dir)
        self.stages = plan_stages(algo, config)
        self.obs_dim, self.act_dim = chaser_dims(config.chaser)  # an unknown robot fails here, not in a worker
        names = ["static", *config.extra_escapees]
        for name in names:
            make_escapee(name)  # an unknown name fails now, before the run folder is touched
        self._executor = None
        # a prior that this run cannot start from is refused before the run folder is touched
        prior = self._checked_prior(config.init_chaser) if config.init_chaser and not resume else None
        self.folder = RunFolder(self.run_dir, algo, config, resume)
        try:
            if resume:
                tree = self.folder.load_checkpoint()
                try:
                    self.state: TrainState = TrainState.from_tree(tree)
                except (KeyError, TypeError, ValueError, AttributeError) as exc:  # a tree of another shape
                    raise RunError(f"{self.run_dir / CHECKPOINT}: not a {algo} trainer state ({exc!r})") from None
            else:
                self.state = TrainState(rng=np.random.default_rng(config.seed), chaser_params=np.zeros(0), algo=algo,
                                        obs_rms=RunningMeanStd(self.obs_dim) if config.obs_norm else None)  # fmt: skip
                self.state.chaser_params = self._chaser(None).get_params()  # zeros, sized for the policy class
                if prior is not None:
                    self._start_from(prior, config.init_chaser)
                self.state.ensemble = [Adversary(name, None, config.d_min, 0) for name in names]
            self.folder.rewrite_metrics(self.state.log)
        except BaseException:
            self.folder.close()
            raise

    def _checked_prior(self, path: str) -> MLPPolicy | GaitPolicy:
        """``init_chaser``'s policy, once it is known to be a chaser this run could have trained (its
        robot, control rate, action scale, policy class, network); else a one-line ``RunError``."""
        c = self.cfg
        try:
            saved = load_policy(path, role="chaser")
        except (OSError, ValueError) as exc:
            raise RunError(f"init_chaser: {exc}") from None
        template = self._chaser(None)
        want = {**c.robot_metadata(), "policy": type(template).__name__, "hidden": tuple(template.hidden),
                "parameters": template.get_params().size}  # fmt: skip
        meta = saved.metadata
        got = {
            **{k: meta.get(k, 1 if k == "action_repeat" else None) for k in c.robot_metadata()},
            "policy": type(saved).__name__,
            "hidden": tuple(saved.hidden),
            "parameters": saved.get_params().size,
        }
        if isinstance(saved, GaitPolicy) and isinstance(template, GaitPolicy):  # the same trajectory generator
            want["generator"], got["generator"] = template.generator, saved.generator
            want["control_dt"], got["control_dt"] = template.control_dt, saved.control_dt
        if "action_scale" in want and got.get("action_scale") is None:
            got["action_scale"] = 0.5  # saved before the option: the scale it ran at
        diff = {k: (want[k], got[k]) for k in want if want[k] != got[k]}
        if diff:
            text = ", ".join(f"{k} {w!r} expected, {g!r} found" for k, (w, g) in diff.items())
            raise RunError(f"init_chaser {path}: not a chaser this run can start from ({text})")
        return saved

    def _start_from(self, saved: MLPPolicy | GaitPolicy, path: str) -> None:
        """``init_chaser``: the prior's parameters become the chaser's mean and its observation
        statistics the normaliser's (as ``INIT_OBS_COUNT`` observations where its file does not
        record its count); a copy stays in the run folder (``init_chaser.npz``, with its source),
        so that the folder says where its rows started."""
        self.state.chaser_params = np.array(saved.get_params(), dtype=np.float64)
        rms, mean, std = self.state.obs_rms, saved.obs_mean, saved.obs_std
        if rms is not None and mean is not None and std is not None:
            rms.count = int(saved.metadata.get("obs_count", INIT_OBS_COUNT))
            rms.mean = np.array(mean, dtype=np.float64)
            rms.m2 = np.square(np.asarray(std, dtype=np.float64)) * rms.count
        saved.save(self.run_dir / "init_chaser.npz", source=str(path))

    # --- policies ------------------------------------------------------------------------------
    def chaser_policy(self, params: np.ndarray | None = None) -> MLPPolicy | GaitPolicy:
        """The chaser with ``params`` (default: the current mean) and the run's observation statistics."""
        return self._chaser(self.state.chaser_params if params is None else params)

    def _chaser(self, params: np.ndarray | None) -> MLPPolicy | GaitPolicy:
        """A chaser of the configured class (``params=None``: all zeros)."""
        c = self.cfg
        meta = {**c.robot_metadata(), "role": "chaser", "d_min": c.d_min, "algo": self.algo}
        state = getattr(self, "state", None)  # None while init_chaser's prior is checked
        rms = state.obs_rms if state is not None else None
        if rms is not None and rms.count:
            meta["obs_count"] = rms.count  # what init_chaser carries over with the statistics
        policy: MLPPolicy | GaitPolicy
        if c.policy in ("gait", "foot-gait"):
            # the foot trot's joint angles are in action units: the same scale as the robot's
            generator = FootTrotGenerator(action_scale=c.action_scale) if c.policy == "foot-gait" else TrotGenerator()
            policy = GaitPolicy(self.obs_dim, self.act_dim, c.hidden, params, meta, SIM_TIMESTEP * c.action_repeat,
                                generator)  # fmt: skip
        else:
            policy = MLPPolicy(self.obs_dim, self.act_dim, c.hidden, params, meta)
        if rms is not None and rms.count:
            policy.set_normalizer(rms.mean, rms.std)
        return policy

    def escapee_policy(self, params: np.ndarray | None, d_min: float, generation: int) -> MLPPolicy:
        meta = {"robot": "dotbot", "role": "escapee", "d_min": d_min, "generation": generation}
        output = "tanh_forward" if self.cfg.escapee_forward else "tanh"
        return MLPPolicy(DotBot.obs_dim, DotBot.action_dim, self.cfg.hidden, params, meta, output)

    def _spec(self, adv: Adversary) -> Any:
        if adv.params is None:
            return NamedEscapee(adv.name, make_escapee(adv.name))
        return NamedEscapee(adv.name, MLPEscapee(self.escapee_policy(adv.params, adv.d_min, adv.generation)))

    def policies(self) -> dict[str, Any]:
        s = self.state
        return {
            "chaser": self.chaser_policy(),
            "ensemble": [self._spec(a) for a in s.ensemble],
            "heldout": [self._spec(a) for a in s.heldout],
        }

    # --- env keywords --------------------------------------------------------------------------
    def chase_opponents(self, stage: Stage) -> list[Adversary]:
        """The adversaries a chase stage plays: pi_a^0 in a still-target scenario, else the ensemble
        (``cmaes-single``: its newest trained member)."""
        s = self.state
        if stage.scenario != "learned":  # a still target: generation 1 and the hand-designed baselines
            return s.ensemble[:1]
        if self.algo == "cmaes-single" and any(a.params is not None for a in s.ensemble):
            return [s.ensemble[-1]]
        return s.ensemble

    # --- training ------------------------------------------------------------------------------
    @property
    def executor(self):
        if self._executor is None:
            c = self.cfg
            extra = {"temp_dir": self.run_dir / "ray"} if c.executor == "ray" else {}
            self._executor = make_executor(c.executor, workers=c.workers, **extra)
        return self._executor

    def train(self, max_iterations: int | None = None, callback: Callable[[dict], bool] | None = None) -> bool:
        """Run until done, ``max_iterations`` more iterations, or ``callback`` returns False."""
        done = 0
        try:
            while self.state.stage < len(self.stages):
                stage = self.stages[self.state.stage]
                bar = self.folder.progress(stage.iterations, self.state.iteration,
                                           f"gen {stage.generation} {stage.kind} ({stage.scenario})", "it")  # fmt: skip
                while self.state.iteration < stage.iterations:
                    if max_iterations is not None and done >= max_iterations:
                        self.save_current_chaser()
                        return False
                    row = self._iterate(stage)
                    done += 1
                    self._checkpoint()
                    self.folder.append_metrics(row)
                    bar.update(1)
                    role = "" if stage.kind == "chase" else "escapee_"
                    bar.set_postfix(best=f"{row[f'charts/{role}fitness_best']:.2f}",
                                    mean=f"{row[f'charts/{role}fitness_mean']:.2f}",
                                    sps=f"{row['charts/SPS']:.0f}")  # fmt: skip
                    if callback is not None and callback(row) is False:
                        self.save_current_chaser()
                        return False
                bar.close()
                self._finish_stage(stage)
                self._checkpoint()
            return True
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the chaser of the stop is evaluable (eval --run)
            self.save_current_chaser()
            raise
        finally:
            self.folder.rewrite_metrics(self.state.log)
            self.folder.write_csv(self.state.log)

    def _iterate(self, stage: Stage) -> dict[str, Any]:
        t0 = time.perf_counter()
        row = self._chase_iteration(stage) if stage.kind == "chase" else self._escape_iteration(stage)
        s = self.state
        s.iteration += 1
        dt = time.perf_counter() - t0
        s.steps += row["steps"]
        s.seconds += dt
        row.update({"stage": s.stage, "kind": stage.kind, "generation": stage.generation, "iteration": s.iteration,
                    "seconds": dt, "charts/SPS": row["steps"] / dt, "total_steps": s.steps,
                    "total_seconds": s.seconds})  # fmt: skip
        s.log.append(row)
        return row

    def _chase_iteration(self, stage: Stage) -> dict[str, Any]:
        s, c = self.state, self.cfg
        if s.chaser_cma is None:  # warm start from the previous generation's mean (or from init_chaser)
            # A learned gait sits in a narrow basin: sigma0 around it makes the whole population fall.
            warm = stage.generation > 1 or bool(c.init_chaser)
            sigma = c.sigma0
            if warm and c.warm_sigma0 > 0:
                sigma = c.warm_sigma0
            if stage.generation == 1 and c.init_chaser and c.init_sigma0 > 0:
                sigma = c.init_sigma0
            s.chaser_cma = CMAES(s.chaser_params, sigma, c.chaser_popsize, int(s.rng.integers(2**31)),
                                 c.diagonal, c.mirrored, c.mean_lr)  # fmt: skip
        opponents = self.chase_opponents(stage)
        # pfsp needs a choice to weigh: a still target (generation 1) samples as the paper does
        pfsp = c.ensemble_sampling == "pfsp" and stage.scenario == "learned" and len(opponents) > 1
        if pfsp:
            weights = pfsp_weights([s.opponent_catch.get(a.name) for a in opponents])
            pairs = [(int(s.rng.integers(2**31)), int(s.rng.choice(len(opponents), p=weights)))
                     for _ in range(c.chase_rollouts)]  # fmt: skip
        else:
            pairs = [(int(s.rng.integers(2**31)), int(s.rng.integers(len(opponents))))
                     for _ in range(c.chase_rollouts)]  # fmt: skip
        env_kw = dict(
            self.cfg.env_kwargs(stage.scenario, c.chase_mode), max_steps=c.chase_episode_steps(self._chase_count())
        )
        t_cma = time.perf_counter()
        candidates = s.chaser_cma.ask()
        ask_seconds = time.perf_counter() - t_cma
        specs = [self._spec(a) for a in opponents]
        tasks = [EpisodeTask(env_kw, EpisodeSpec(self.chaser_policy(x), specs[a], seed, None, c.symmetry_weight),
                             obs_stats=c.obs_norm, batched=c.batched)
                 for x in candidates for seed, a in pairs]  # fmt: skip
        t_eval = time.perf_counter()
        episodes = self.executor.map(tasks)
        t_eval = time.perf_counter() - t_eval
        fitness = np.array([e.returns["chaser_0"] for e in episodes]).reshape(len(candidates), -1).mean(axis=1)
        t_cma = time.perf_counter()
        s.chaser_cma.tell(fitness)
        s.chaser_params = s.chaser_cma.mean
        if s.obs_rms is not None:  # ARS: the next iteration normalises with every state seen so far
            for e in episodes:
                if e.obs_stats is not None:
                    s.obs_rms.update(*e.obs_stats)
        row = _fitness_row(fitness, episodes)
        if pfsp:
            row["pfsp_weights"] = weights.tolist()
            caught = np.array([e.catches > 0 for e in episodes]).reshape(len(candidates), len(pairs))
            for j in sorted({a for _, a in pairs}):
                played = [k for k, (_, a) in enumerate(pairs) if a == j]
                s.opponent_catch[opponents[j].name] = float(caught[:, played].mean())
        row["cma_seconds"] = time.perf_counter() - t_cma + ask_seconds
        row["eval_seconds"] = t_eval
        row["sigma"] = s.chaser_cma.sigma
        if c.curriculum_iterations:
            row["episode_steps"] = env_kw["max_steps"]
        if s.iteration + 1 == stage.iterations or (s.iteration + 1) % c.eval_every == 0:
            row.update(self._evaluate_mean(stage, opponents))
        return row

    def _chase_count(self) -> int:
        """Chase iterations this run has done before the current one, over all stages (the curriculum's clock)."""
        s = self.state
        return s.iteration + sum(st.iterations for st in self.stages[: s.stage] if st.kind == "chase")

    def _evaluate_mean(self, stage: Stage, opponents: list[Adversary]) -> dict[str, Any]:
        c = self.cfg
        tasks = evaluation_tasks(self.cfg.env_kwargs(stage.scenario, "chase"), self.chaser_policy(),
                                 [self._spec(a) for a in opponents], c.eval_episodes, EVAL_SEED,
                                 symmetry_weight=c.symmetry_weight, batched=c.batched)  # fmt: skip
        summary = summarize(self.executor.map(tasks))
        return eval_metrics(summary)

    def _escape_iteration(self, stage: Stage) -> dict[str, Any]:
        s, c = self.state, self.cfg
        dim = MLPPolicy(DotBot.obs_dim, DotBot.action_dim, c.hidden).num_params
        if not s.escape_cmas:  # LearnToEscape: K escapees from random weights, each its own d_min
            low, high = c.escape_d_min_range
            for _ in range(c.escapees_per_generation):
                x0 = s.rng.normal(0.0, c.sigma0, dim)
                s.escape_cmas.append(CMAES(x0, c.sigma0, c.escapee_popsize, int(s.rng.integers(2**31)), c.diagonal))
                s.escape_d_mins.append(float(high - (high - low) * s.rng.random()))
        # the rollout seeds come from the run's generator, escapee by escapee (CMA-ES samples from its own)
        seeds = [[int(s.rng.integers(2**31)) for _ in range(c.escape_rollouts)] for _ in s.escape_cmas]

        def escapee(k: int, x: np.ndarray) -> NamedEscapee:
            policy = self.escapee_policy(x, s.escape_d_mins[k], stage.generation)
            return NamedEscapee(f"gen{stage.generation}_escapee{k}", MLPEscapee(policy))

        per_escapee, episodes = learn_to_escape_step(s.escape_cmas, seeds, s.escape_d_mins, self.chaser_policy(),
                                                     self.cfg.env_kwargs(stage.scenario, "escape"), escapee,
                                                     self.executor, c.batched)  # fmt: skip
        allfit = np.concatenate(per_escapee)
        row = _fitness_row(allfit, episodes, "escapee_")
        row["escapee_best"] = [float(f.max()) for f in per_escapee]
        row["escapee_mean"] = [float(f.mean()) for f in per_escapee]
        return row

    def _finish_stage(self, stage: Stage) -> None:
        s = self.state
        if stage.kind == "chase":
            assert s.chaser_cma is not None  # made by the stage's first iteration
            s.chaser_params = s.chaser_cma.mean
            s.chaser_cma = None
            policy = self.chaser_policy()
            policy.save(self.run_dir / f"chaser_gen{stage.generation}.npz", scenario=stage.scenario)
            policy.save(self.run_dir / "chaser.npz", scenario=stage.scenario)
        else:
            new = [Adversary(f"gen{stage.generation}_escapee{k}", cma.mean, s.escape_d_mins[k], stage.generation)
                   for k, cma in enumerate(s.escape_cmas)]  # fmt: skip
            order = s.rng.permutation(len(new))
            held = set(order[: self.cfg.heldout_per_generation].tolist())
            for k, adv in enumerate(new):
                folder = "heldout" if k in held else "ensemble"
                (s.heldout if k in held else s.ensemble).append(adv)
                self.escapee_policy(adv.params, adv.d_min, adv.generation).save(
                    self.run_dir / folder / f"{adv.name}.npz"
                )
            s.escape_cmas, s.escape_d_mins = [], []
        s.stage += 1
        s.iteration = 0
        self.folder.rewrite_metrics(s.log)
        self.folder.write_csv(s.log)
        learning_curve(s.log, self.run_dir / "learning_curve.png")

    def save_current_chaser(self) -> Path:
        """``chaser_current.npz``: the chaser's CMA mean now, for a run stopped mid-stage."""
        path = self.run_dir / "chaser_current.npz"
        self.chaser_policy().save(path, stage=self.state.stage, iteration=self.state.iteration)
        return path

    def _checkpoint(self) -> None:
        self.folder.save_checkpoint(self.state.to_tree())

    def close(self) -> None:
        """Stop the workers and give the run folder up (safe to call twice)."""
        try:
            if self._executor is not None:
                self._executor.close()
                self._executor = None
        finally:
            self.folder.close()


def _fitness_row(fitness: np.ndarray, episodes: list, role: str = "") -> dict[str, Any]:
    """The population's fitness (``charts/fitness_*`` for the chaser, ``charts/escapee_fitness_*``)."""
    return {
        f"charts/{role}fitness_mean": float(fitness.mean()),
        f"charts/{role}fitness_std": float(fitness.std()),
        f"charts/{role}fitness_best": float(fitness.max()),
        "charts/catches": float(np.mean([e.catches for e in episodes])),
        "charts/fall_rate": 100.0 * float(np.mean([e.fall_step is not None for e in episodes])),
        "steps": int(sum(e.length for e in episodes)),
    }
