"""Stable-Baselines3 PPO and SAC chasers through the single-agent view (``chase_escape.ChaserEnv``).

The chaser learns alone against a fixed escapee or ensemble (names, as everywhere), vectorised with
SB3's own ``DummyVecEnv`` / ``SubprocVecEnv`` (SuperSuit's PettingZoo vectorisers share one policy
across agents, which does not fit a chaser facing a scripted escapee). Both use the paper's 2x64
tanh network, so the trained actor exports to the package's ``MLPPolicy`` format and every
evaluation command takes it: SAC's deterministic action is ``tanh(mu(latent))`` (the paper's
network exactly), PPO's is the Gaussian mean clipped to the box (``MLPPolicy(output="clip")``).
Training runs in chunks of ``chunk_steps``; after each the model is saved atomically and the
exported chaser evaluated, so ``--resume`` continues from the last chunk (SAC with its buffer).
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from chase_escape.evaluation import evaluate
from chase_escape.policies import MLPPolicy
from chase_escape.wrappers import ChaserEnv

from .base import RunError
from .config import ENV_HELP, EnvConfig, _f
from .matd3 import linear_layers
from .run_folder import RunFolder, eval_metrics


@dataclass(frozen=True)
class SB3Config(EnvConfig):
    chaser: str = _f("unicycle", ENV_HELP["chaser"])
    max_steps: int = _f(200, ENV_HELP["max_steps"])
    action_repeat: int = _f(10, "simulation steps per env step (10: control at 50 Hz)")
    scenario: str = _f("learned", "env scenario")
    escapees: tuple[str, ...] = _f(("static",), "escapee names; one is drawn per episode")
    seed: int = _f(0, "seeds SB3 and the envs")
    total_steps: int = _f(100_000, "training budget in env steps")
    chunk_steps: int = _f(10_000, "env steps between checkpoints and evaluations")
    n_envs: int = _f(2, "parallel envs")
    subprocess: bool = _f(False, "SubprocVecEnv instead of DummyVecEnv")
    learning_rate: float = _f(3e-4, "Adam learning rate")
    eval_episodes: int = _f(5, "episodes per evaluation")

    def env_kwargs(self) -> dict[str, Any]:
        """Keywords of the env (under ``ChaserEnv``) this run trains and evaluates in."""
        return self.env_keywords(scenario=self.scenario)

    def __post_init__(self) -> None:
        self.check_env()
        self.check_minimums({"total_steps": 1, "chunk_steps": 1, "n_envs": 1, "eval_episodes": 1},
                            positive=("learning_rate",))  # fmt: skip


def export_chaser(model: Any, algo: str, metadata: dict[str, Any]) -> MLPPolicy:
    """The SB3 model's deterministic actor as an ``MLPPolicy``."""
    if algo == "sb3-sac":
        actor = model.policy.actor
        return MLPPolicy.from_layers(linear_layers([*actor.latent_pi, actor.mu]), metadata, "tanh")
    policy = model.policy
    return MLPPolicy.from_layers(linear_layers([*policy.mlp_extractor.policy_net, policy.action_net]), metadata, "clip")


class SB3Trainer:
    """``train(max_iterations=chunks, callback)`` / ``policies()``, like the other trainers."""

    def __init__(self, algo: str, config: SB3Config, run_dir: str | Path, resume: bool = False) -> None:
        from stable_baselines3 import PPO, SAC
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

        self.algo, self.cfg, self.run_dir = algo, config, Path(run_dir)
        torch.set_num_threads(1)
        escapees = list(config.escapees)
        env_kwargs = {"escapee": escapees, **config.env_kwargs()}
        vec_cls = SubprocVecEnv if config.subprocess else DummyVecEnv
        self.venv = make_vec_env(ChaserEnv, n_envs=config.n_envs, seed=config.seed, env_kwargs=env_kwargs,
                                 vec_env_cls=vec_cls)  # fmt: skip
        cls = SAC if algo == "sb3-sac" else PPO
        model_path = self.run_dir / "model.zip"
        try:
            self.folder = RunFolder(self.run_dir, algo, config, resume, marker="model.zip")
        except BaseException:
            self.venv.close()
            raise
        if resume:
            try:
                self.model = cls.load(model_path, env=self.venv)
            except Exception as exc:  # noqa: BLE001 - a damaged model.zip, whatever SB3 raises
                self.close()
                raise RunError(f"{model_path}: not a readable SB3 model ({type(exc).__name__}); restore it "
                               "or start a new run with another --out") from None  # fmt: skip
            if algo == "sb3-sac" and (self.run_dir / "replay_buffer.pkl").exists():
                self.model.load_replay_buffer(self.run_dir / "replay_buffer.pkl")
            self.log = self.folder.read_metrics()
        else:
            kwargs = {"net_arch": [64, 64], "activation_fn": nn.Tanh}
            self.model = cls("MlpPolicy", self.venv, learning_rate=config.learning_rate, seed=config.seed,
                             policy_kwargs=kwargs, verbose=0)  # fmt: skip
            self.log = []
        self.state = self  # the CLI reads state.steps / state.seconds / state.log like the other trainers

    @property
    def steps(self) -> int:
        return int(self.model.num_timesteps)

    @property
    def seconds(self) -> float:
        return float(sum(r["seconds"] for r in self.log))

    def policies(self) -> dict[str, Any]:
        meta = {**self.cfg.robot_metadata(), "role": "chaser", "algo": self.algo}
        return {"chaser": export_chaser(self.model, self.algo, meta)}

    def train(self, max_iterations: int | None = None, callback: Callable[[dict], bool] | None = None) -> bool:
        cfg, done = self.cfg, 0
        while self.steps < cfg.total_steps:
            if max_iterations is not None and done >= max_iterations:
                return False
            t0 = time.perf_counter()
            chunk = min(cfg.chunk_steps, cfg.total_steps - self.steps)
            self.model.learn(total_timesteps=chunk, reset_num_timesteps=False)
            dt = time.perf_counter() - t0
            summary = evaluate(cfg.env_kwargs(), self.policies()["chaser"], list(cfg.escapees), cfg.eval_episodes,
                               1_000_000).summary  # fmt: skip
            row = {"total_steps": self.steps, "seconds": dt, "total_seconds": self.seconds + dt,
                   "charts/SPS": chunk / dt, **eval_metrics(summary)}  # fmt: skip
            self._checkpoint(row)
            done += 1
            if callback is not None and callback(row) is False:
                return False
        self.policies()["chaser"].save(self.run_dir / "chaser.npz")
        return True

    def _checkpoint(self, row: dict[str, Any]) -> None:
        fd, tmp = tempfile.mkstemp(dir=self.run_dir, suffix=".zip")
        os.close(fd)
        self.model.save(tmp)
        os.replace(tmp, self.run_dir / "model.zip")
        if self.algo == "sb3-sac":
            fd, tmp = tempfile.mkstemp(dir=self.run_dir, suffix=".pkl")
            os.close(fd)
            self.model.save_replay_buffer(tmp)
            os.replace(tmp, self.run_dir / "replay_buffer.pkl")
        self.log.append(row)
        self.folder.rewrite_metrics(self.log[:-1])
        self.folder.append_metrics(row)
        self.folder.write_csv(self.log)

    def close(self) -> None:
        """Close the envs and give the run folder up (safe to call twice)."""
        try:
            self.venv.close()
        finally:
            self.folder.close()
