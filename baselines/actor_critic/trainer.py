"""The MATD3 and MADDPG trainers: their config, checkpointed state and training loop, collecting data
through the shared rollout API (``chase_escape.play``) into a replay buffer (:mod:`.replay_buffer`)
for the learner (:mod:`.learner`), with Gaussian exploration noise.

MATD3 (Ackermann et al. 2019) = MADDPG (Lowe et al. 2017) with three settings changed, as SB3's
TD3 relates to DDPG: twin critics with the minimum in the target (``n_critics=2``), target-policy
smoothing (clipped Gaussian noise on the target actions, on by default; AgileRL and xuance leave
it out), and delayed actor and target updates (``policy_delay=2``). MADDPG is ``n_critics=1``,
``target_noise=0``, ``policy_delay=1``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from chase_escape.core.keywords import MODES
from chase_escape.core.records import AGENTS, CHASER, ESCAPEE
from chase_escape.envs.batched import BatchedGame, is_batchable
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.actors import FunctionPolicy
from chase_escape.policies.escapees import make_escapee
from chase_escape.runtime.batched_rollout import Batched, play_batch
from chase_escape.runtime.evaluation import evaluate
from chase_escape.runtime.rollouts import play

from ..common.base import RunError
from ..common.checkpoint_format import CHECKPOINT
from ..common.config import ENV_HELP, EnvConfig, option
from ..common.run_folder import RunFolder, eval_metrics
from .learner import MATD3, NoisyActor, actor_to_policy
from .replay_buffer import ReplayBuffer


@dataclass(frozen=True)
class MATD3Config(EnvConfig):
    chaser: str = option("unicycle", ENV_HELP["chaser"])
    max_steps: int = option(200, "episode length in env steps (200 x 10 x 0.002 s = the paper's 4 s)")
    action_repeat: int = option(10, "simulation steps per env step (10: control at 50 Hz)")
    scenario: str = option("learned", "env scenario (learned: the escapee acts)")
    mode: str = option(
        "chase",
        "training episodes' fall rule: chase (a fall ends the episode) or escape (a fallen "
        "chaser stays down until the time limit); evaluations always use chase, the tests' rule",
    )
    escapee_learns: bool = option(True, "train the escapee too (MARL); False: it plays `escapee`")
    escapee: str = option("static", "registered escapee played when escapee_learns is False")
    seed: int = option(0, "seeds torch, the noise, the buffer sampling and the episode seeds")
    total_steps: int = option(60_000, "training budget in env steps, which falls cannot shrink (0: no limit)")
    episodes: int = option(0, "also stop after this many episodes (0: no limit)")
    max_seconds: float = option(0.0, "also stop once training has used this much wall-clock time (0: no limit)")
    hidden: tuple[int, ...] = option((64, 64), "hidden widths of actors and critics")
    actor_lr: float = option(1e-3, "actor learning rate (Adam)")
    critic_lr: float = option(1e-3, "critic learning rate (Adam)")
    gamma: float = option(0.99, "discount per env step")
    tau: float = option(0.005, "Polyak coefficient of the target networks")
    batch_size: int = option(256, "minibatch size")
    buffer_size: int = option(200_000, "replay buffer capacity (transitions)")
    learning_starts: int = option(2000, "env steps of random actions before learning")
    updates_per_step: float = option(0.5, "gradient updates per env step (per transition stored)")
    num_envs: int = option(
        0,
        "0: one episode at a time in the single env (every chaser); N >= 1: N episodes side "
        "by side in the batched game, one actor forward for all (the kinematic chasers)",
    )
    exploration_noise: float = option(0.1, "std of the Gaussian noise on behaviour actions")
    n_critics: int = option(2, "critics per agent (MATD3 2, MADDPG 1)")
    target_noise: float = option(0.2, "target-policy smoothing noise std (MADDPG 0)")
    target_noise_clip: float = option(0.5, "clip of the smoothing noise")
    max_grad_norm: float = option(0.0, "clip each network's gradient norm to this before a step (0: off; BenchMARL: 5)")
    target_actor: bool = option(
        True, "TD targets from the target actor (MADDPG / MATD3 as published); False: the current one (TorchRL's DDPG)"
    )
    policy_delay: int = option(2, "critic updates per actor / target update (MADDPG 1)")
    eval_every: int = option(10, "evaluate the deterministic actors every this many episodes")
    checkpoint_seconds: float = option(30.0, "checkpoint when this long has passed since the last one (and at the end)")
    eval_episodes: int = option(5, "episodes per evaluation")

    def env_kwargs(self) -> dict[str, Any]:
        """Keywords of the env this run trains and evaluates in."""
        return self.env_keywords(scenario=self.scenario, mode=self.mode)

    def eval_env_kwargs(self) -> dict[str, Any]:
        """Keywords of the env this run is evaluated in: the tests' rule, a fall ends the episode."""
        return self.env_keywords(scenario=self.scenario, mode="chase")

    def __post_init__(self) -> None:
        self.check_env()
        self.check_minimums(
            {"total_steps": 0, "episodes": 0, "num_envs": 0, "hidden": 1, "batch_size": 1, "buffer_size": 1,
             "learning_starts": 0, "updates_per_step": 0, "n_critics": 1, "policy_delay": 1, "eval_every": 1,
             "eval_episodes": 1, "max_seconds": 0, "checkpoint_seconds": 0, "max_grad_norm": 0},
            positive=("actor_lr", "critic_lr", "tau"),
        )  # fmt: skip
        if self.mode not in MODES:
            raise ValueError(f"mode: expected one of {MODES}, got {self.mode!r}")
        if self.num_envs and not is_batchable(self.env_kwargs()):
            raise ValueError(f"num_envs={self.num_envs}: the batched game has the kinematic chasers ('unicycle', "
                             f"'agile'), got chaser={self.chaser!r}; use num_envs=0")  # fmt: skip
        if not (self.total_steps or self.episodes or self.max_seconds):
            raise ValueError("total_steps, episodes, max_seconds: expected at least one budget above 0, got none")

    def budget_left(self, steps: int, episodes: int, seconds: float) -> bool:
        """Whether a run at ``steps`` env steps, ``episodes`` and ``seconds`` of training may go on."""
        return not ((self.total_steps and steps >= self.total_steps) or (self.episodes and episodes >= self.episodes)
                    or (self.max_seconds and seconds >= self.max_seconds))  # fmt: skip


MADDPG_SETTINGS: dict[str, Any] = {"n_critics": 1, "target_noise": 0.0, "policy_delay": 1}


@dataclass
class MATD3State:
    learner: MATD3
    buffer: ReplayBuffer
    rng: np.random.Generator
    torch_rng: torch.Tensor
    episode: int = 0
    steps: int = 0
    seconds: float = 0.0
    log: list[dict[str, Any]] = field(default_factory=list)
    algo: str = ""  # which trainer wrote it (checked on resume)

    def to_tree(self) -> dict[str, Any]:
        """Plain data for :mod:`..common.checkpoint_format`: the learner's tensors as ``torch.save`` bytes
        (read back with ``weights_only=True``), the buffer's arrays, the generators' states."""
        return {"learner": np.frombuffer(self.learner.state_bytes(), dtype=np.uint8), "buffer": self.buffer.to_tree(),
                "rng": self.rng.bit_generator.state, "torch_rng": self.torch_rng.numpy(), "episode": self.episode,
                "steps": self.steps, "seconds": self.seconds, "log": self.log, "algo": self.algo}  # fmt: skip

    @classmethod
    def from_tree(cls, tree: dict[str, Any], learner: MATD3) -> MATD3State:
        """The state of :meth:`to_tree` in ``learner`` (built from the run's config)."""
        learner.load_state_bytes(np.asarray(tree["learner"], dtype=np.uint8).tobytes())
        rng = np.random.default_rng()
        rng.bit_generator.state = tree["rng"]
        torch_rng = torch.from_numpy(np.asarray(tree["torch_rng"], dtype=np.uint8).copy())
        return cls(learner, ReplayBuffer.from_tree(tree["buffer"]), rng, torch_rng, int(tree["episode"]),
                   int(tree["steps"]), float(tree["seconds"]), tree["log"], str(tree["algo"]))  # fmt: skip


class MATD3Trainer:
    """``train(max_iterations=episodes, callback)`` / ``policies()`` like the CMA-ES trainer."""

    def __init__(self, algo: str, config: MATD3Config, run_dir: str | Path, resume: bool = False) -> None:
        self.algo, self.cfg, self.run_dir = algo, config, Path(run_dir)
        torch.set_num_threads(1)  # 2x64 networks: threads cost more than they give
        self.env = ChaseEscapeEnv(**config.env_kwargs())
        self.game = BatchedGame(**config.env_kwargs()) if config.num_envs else None
        try:
            self.folder = RunFolder(self.run_dir, algo, config, resume)
        except BaseException:
            self.env.close()
            raise
        env = self.env
        dims = {"state": env.state_space.shape[0]}
        for a in AGENTS:
            dims[f"obs_{a}"] = env.observation_space(a).shape[0]
            dims[f"act_{a}"] = env.action_space(a).shape[0]
        learners = AGENTS if config.escapee_learns else (CHASER,)
        if resume:
            try:  # the networks are built from this run's config; the checkpoint gives their numbers
                self.state: MATD3State = MATD3State.from_tree(
                    self.folder.load_checkpoint(), MATD3(dims, config, learners)
                )
            except RunError:
                self.close()
                raise
            except (KeyError, TypeError, ValueError, RuntimeError) as exc:  # a checkpoint of another shape
                self.close()
                raise RunError(f"{self.run_dir / CHECKPOINT}: does not fit this run's networks ({exc})") from None
            except BaseException:
                self.close()
                raise
        else:
            torch.manual_seed(config.seed)
            buf_dims = {"state": dims["state"], "next_state": dims["state"], "done": 1}
            for a in AGENTS:
                obs, act = dims[f"obs_{a}"], dims[f"act_{a}"]
                buf_dims |= {
                    f"obs_{a}": obs,
                    f"next_obs_{a}": obs,
                    f"act_{a}": act,
                    f"next_act_{a}": act,
                    f"rew_{a}": 1,
                }
            self.state = MATD3State(MATD3(dims, config, learners), ReplayBuffer(config.buffer_size, buf_dims),
                                    np.random.default_rng(config.seed), torch.get_rng_state())  # fmt: skip
            self.state.algo = algo
        torch.set_rng_state(self.state.torch_rng)
        self.folder.rewrite_metrics(self.state.log)

    # --- policies ------------------------------------------------------------------------------
    def policies(self) -> dict[str, Any]:
        nets = self.state.learner.nets
        meta = {**self.cfg.robot_metadata(), "role": "chaser", "algo": self.algo}
        out = {"chaser": actor_to_policy(nets[CHASER].actor, meta)}
        if ESCAPEE in nets:
            out["escapee"] = actor_to_policy(
                nets[ESCAPEE].actor, {"robot": "dotbot", "role": "escapee", "algo": self.algo}
            )
        return out

    def _escapee_for_batch(self, random_actions: bool) -> Any:
        s = self.state
        if ESCAPEE not in s.learner.nets:
            return [make_escapee(self.cfg.escapee)] * self.cfg.num_envs  # play_batch copies what has state
        actor = s.learner.nets[ESCAPEE].actor
        return Batched(NoisyActor(actor, self.cfg.exploration_noise, s.rng, random_actions), "escapee actor")

    def _escapee_for_play(self, noisy: bool, random_actions: bool = False) -> Any:
        s = self.state
        if ESCAPEE not in s.learner.nets:
            return make_escapee(self.cfg.escapee)
        actor = s.learner.nets[ESCAPEE].actor
        # the actor's normalised action is the env's action: no twist in between
        return FunctionPolicy(NoisyActor(actor, self.cfg.exploration_noise if noisy else 0.0, s.rng, random_actions),
                              "escapee actor")  # fmt: skip

    # --- training ------------------------------------------------------------------------------
    def train(self, max_iterations: int | None = None, callback: Callable[[dict], bool] | None = None) -> bool:
        s, cfg, done = self.state, self.cfg, 0
        last_checkpoint = time.perf_counter()
        # the progress bar counts in the budget most likely to bind: seconds, else env steps, else episodes
        unit, total, start = self._bar_budget()
        bar = self.folder.progress(total, start, f"{self.algo} ({cfg.chaser})", unit)
        while cfg.budget_left(s.steps, s.episode, s.seconds):
            if max_iterations is not None and done >= max_iterations:
                break
            row = self._round() if self.game is not None else self._episode()
            done += 1
            if time.perf_counter() - last_checkpoint >= cfg.checkpoint_seconds:
                self._checkpoint()
                last_checkpoint = time.perf_counter()
            self.folder.append_metrics(row)
            bar.update(min(self._bar_position(unit), total) - bar.n)
            returns = (row["charts/episodic_return_chaser"], row["charts/episodic_return_escapee"])
            bar.set_postfix(episode=s.episode, chaser=f"{returns[0]:.2f}", escapee=f"{returns[1]:.2f}",
                            SPS=f"{row['charts/SPS']:.0f}")  # fmt: skip
            if callback is not None and callback(row) is False:
                break
        bar.close()
        self._checkpoint()
        self.folder.rewrite_metrics(s.log)
        self.folder.write_csv(s.log)
        self.save_policies()
        return not cfg.budget_left(s.steps, s.episode, s.seconds)

    def _bar_budget(self) -> tuple[str, int, int]:
        """``(unit, total, position)`` of the progress bar: seconds where a wall-clock budget is set,
        else env steps where they are, else episodes."""
        cfg = self.cfg
        unit = "s" if cfg.max_seconds else "step" if cfg.total_steps else "ep"
        total = {"s": int(cfg.max_seconds), "step": cfg.total_steps, "ep": cfg.episodes}[unit]
        return unit, total, self._bar_position(unit)

    def _bar_position(self, unit: str) -> int:
        s = self.state
        return {"s": int(s.seconds), "step": s.steps, "ep": s.episode}[unit]

    def _checkpoint(self) -> None:
        # The replay buffer makes this costly (tens of MB), hence every checkpoint_seconds.
        self.state.torch_rng = torch.get_rng_state()
        self.folder.save_checkpoint(self.state.to_tree())

    def _episode(self) -> dict[str, Any]:
        s, cfg = self.state, self.cfg
        t0 = time.perf_counter()
        warm = s.steps < cfg.learning_starts
        chaser = NoisyActor(s.learner.nets[CHASER].actor, cfg.exploration_noise, s.rng, warm)
        escapee = self._escapee_for_play(noisy=True, random_actions=warm)
        seed = int(s.rng.integers(2**31))
        ret = {a: 0.0 for a in AGENTS}
        stats: dict[str, float] = {}
        debt = 0.0
        n = catches = 0
        for t in play(self.env, chaser, escapee, seed=seed, with_state=True):
            s.buffer.add_transition(t, first=n == 0)
            for a in AGENTS:
                ret[a] += t.rewards[a]
            n += 1
            catches += t.infos[CHASER]["caught"]
            s.steps += 1
            debt, stats = self._learn(1, debt, stats)
            if cfg.total_steps and s.steps >= cfg.total_steps:
                break  # the budget is in env steps: it ends inside an episode as readily as between two
        return self._log_row(t0, 1, n, (ret[CHASER], ret[ESCAPEE]), catches, stats)

    def _round(self) -> dict[str, Any]:
        """``num_envs`` episodes side by side in the batched game through ``play_batch`` (one actor
        forward for all rows, ``num_envs`` transitions stored per step); with one row it stores what
        :meth:`_episode` stores."""
        s, cfg = self.state, self.cfg
        assert self.game is not None  # built when num_envs >= 1
        t0 = time.perf_counter()
        warm = s.steps < cfg.learning_starts
        chaser = Batched(NoisyActor(s.learner.nets[CHASER].actor, cfg.exploration_noise, s.rng, warm), "chaser actor")
        escapee = self._escapee_for_batch(random_actions=warm)
        seeds = [int(s.rng.integers(2**31)) for _ in range(cfg.num_envs)]
        ret = {a: np.zeros(cfg.num_envs) for a in AGENTS}
        stats: dict[str, float] = {}
        debt = 0.0
        n = catches = 0
        for t in play_batch(self.game, chaser, escapee, seeds, with_state=True):
            # the budget is in env steps: its last batched step stores only the rows it has left
            limit = cfg.total_steps - s.steps if cfg.total_steps else None
            k = s.buffer.add_batch(t, first=n == 0, limit=limit)
            for a in AGENTS:
                ret[a] += t.rewards[a]  # 0 on the rows that did not step
            n += k
            catches += int((self.game.caught & t.active).sum())
            s.steps += k
            debt, stats = self._learn(k, debt, stats)
            if cfg.total_steps and s.steps >= cfg.total_steps:
                break
        returns = (float(ret[CHASER].mean()), float(ret[ESCAPEE].mean()))
        return self._log_row(t0, cfg.num_envs, n, returns, catches / cfg.num_envs, stats)

    def _learn(self, stored: int, debt: float, stats: dict[str, float]) -> tuple[float, dict[str, float]]:
        """Once learning has started, run the gradient updates that ``stored`` new transitions owe
        (``updates_per_step`` each, fractions carried in ``debt``): ``(debt, the last update's stats)``."""
        s, cfg = self.state, self.cfg
        if s.steps >= cfg.learning_starts and s.buffer.size >= cfg.batch_size:
            debt += cfg.updates_per_step * stored
            while debt >= 1.0:
                stats = s.learner.update(s.buffer.sample(cfg.batch_size, s.rng))
                debt -= 1.0
        return debt, stats

    def _log_row(self, t0: float, episodes: int, steps: int, returns: tuple[float, float], catches: float,
                 stats: dict[str, float]) -> dict[str, Any]:  # fmt: skip
        """Count ``episodes`` more, evaluate where that crosses a multiple of ``eval_every`` or spends
        the budget, and log the row of these episodes (mean returns and catches per episode)."""
        s, cfg = self.state, self.cfg
        before = s.episode
        s.episode += episodes
        last = not cfg.budget_left(s.steps, s.episode, s.seconds)
        due = s.episode // cfg.eval_every > before // cfg.eval_every
        evaluation = self.evaluate(cfg.eval_episodes) if due or last else {}
        dt = time.perf_counter() - t0  # evaluations count: wall-clock budgets compare with CMA-ES's
        s.seconds += dt
        row = {"episode": s.episode, "steps": steps, "total_steps": s.steps, "seconds": dt,
               "total_seconds": s.seconds, "charts/episodic_return_chaser": returns[0],
               "charts/episodic_return_escapee": returns[1], "charts/catches": catches, "updates": s.learner.updates,
               "charts/SPS": steps / dt, **stats}  # fmt: skip
        row.update(evaluation)
        s.log.append(row)
        return row

    def evaluate(self, episodes: int, seed: int = 1_000_000) -> dict[str, float]:
        pols = self.policies()
        escapee = pols.get("escapee", self.cfg.escapee)
        return eval_metrics(evaluate(self.cfg.eval_env_kwargs(), pols["chaser"], escapee, episodes, seed).summary)

    def save_policies(self) -> None:
        for role, policy in self.policies().items():
            policy.save(self.run_dir / f"{role}.npz")

    def close(self) -> None:
        """Close the env and give the run folder up (safe to call twice)."""
        try:
            self.env.close()
        finally:
            self.folder.close()


def config_for(algo: str, **fields_: Any) -> MATD3Config:
    cfg = MATD3Config(**fields_)
    return replace(cfg, **MADDPG_SETTINGS) if algo == "maddpg" else cfg


__all__ = ["MADDPG_SETTINGS", "MATD3Config", "MATD3State", "MATD3Trainer", "config_for"]
