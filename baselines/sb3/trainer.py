"""Stable-Baselines3 PPO and SAC chasers through the single-agent view (``chase_escape.ChaserEnv``).

The chaser learns alone against a fixed escapee or ensemble (names, as everywhere), vectorised with
SB3's own ``DummyVecEnv`` / ``SubprocVecEnv`` (SuperSuit's PettingZoo vectorisers share one policy
across agents, which does not fit a chaser facing a scripted escapee). Both use the paper's 2x64
tanh network, so the trained actor exports to the package's ``MLPPolicy`` format and every
evaluation command takes it: SAC's deterministic action is ``tanh(mu(latent))`` (the paper's
network exactly), PPO's is the Gaussian mean clipped to the box (``MLPPolicy(output="clip")``).
Training runs in chunks of ``chunk_steps``; after each the model is saved atomically and the
exported chaser evaluated, so ``--resume`` continues from the last chunk (SAC with its buffer).
Resuming reads no pickle: the networks and optimisers come from the zip's tensors, the counters from
its JSON, SAC's buffer from a plain ``.npz`` (:func:`load_model_safely`); SB3's episode statistics
and last observations are not restored (the first chunk after a resume starts new episodes).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import time
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from chase_escape.core.checkpoint import atomic_write_bytes
from chase_escape.policies.mlp import MLPPolicy
from chase_escape.runtime.evaluation import evaluate
from chase_escape.single_agent.wrappers import ChaserEnv

from ..common.base import RunError
from ..common.config import ENV_HELP, EnvConfig, option
from ..common.run_folder import RunFolder, eval_metrics
from ..common.torch_layers import linear_layers


@dataclass(frozen=True)
class SB3Config(EnvConfig):
    chaser: str = option("unicycle", ENV_HELP["chaser"])
    max_steps: int = option(200, ENV_HELP["max_steps"])
    action_repeat: int = option(10, "simulation steps per env step (10: control at 50 Hz)")
    scenario: str = option("learned", "env scenario")
    escapees: tuple[str, ...] = option(("static",), "escapee names; one is drawn per episode")
    seed: int = option(0, "seeds SB3 and the envs")
    total_steps: int = option(100_000, "training budget in env steps")
    chunk_steps: int = option(10_000, "env steps between checkpoints and evaluations")
    n_envs: int = option(2, "parallel envs")
    subprocess: bool = option(False, "SubprocVecEnv instead of DummyVecEnv")
    learning_rate: float = option(3e-4, "Adam learning rate")
    eval_episodes: int = option(5, "episodes per evaluation")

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


#: plain counters of SB3's saved ``data`` that a resumed model takes back (read as JSON)
RESUMED_COUNTERS = ("num_timesteps", "_n_updates", "_episode_num", "_total_timesteps", "_num_timesteps_at_start",
                    "_current_progress_remaining")  # fmt: skip
REPLAY_BUFFER = "replay_buffer.npz"
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def load_model_safely(model: Any, path: Path) -> None:
    """Resume ``model`` (built from the run's own config) from an SB3 ``model.zip`` without
    unpickling anything: SB3's ``load`` would ``cloudpickle.loads`` the spaces, schedules and
    buffers it stores in the zip's ``data``; here only the tensors are read (SB3's ``set_parameters``,
    ``torch.load(weights_only=True)``) and the plain counters from ``data`` as JSON."""
    from stable_baselines3.common.save_util import load_from_zip_file, recursive_getattr

    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    _, params, variables = load_from_zip_file(str(path), device=model.device, load_data=False)
    model.set_parameters(params, exact_match=True, device=model.device)
    for name in model._get_torch_save_params()[1]:  # SAC's log_ent_coef: only the names the model declares
        if variables and name in variables:
            recursive_getattr(model, name).data.copy_(variables[name].data)
    for key in RESUMED_COUNTERS:
        if key in data and isinstance(data[key], (int, float)) and not isinstance(data[key], bool):
            setattr(model, key, data[key])


def save_replay_buffer(model: Any, path: Path) -> None:
    """SAC's replay buffer as a plain ``.npz`` (SB3's ``save_replay_buffer`` pickles it)."""
    buf = model.replay_buffer
    arrays = {k: getattr(buf, k) for k in _BUFFER_ARRAYS if getattr(buf, k, None) is not None}
    out = io.BytesIO()
    np.savez(out, pos=np.int64(buf.pos), full=np.bool_(buf.full), **arrays)
    atomic_write_bytes(path, out.getvalue())


def load_replay_buffer(model: Any, path: Path) -> None:
    """Fill ``model``'s replay buffer from :func:`save_replay_buffer`'s file (``allow_pickle=False``)."""
    if not path.exists():
        return
    buf = model.replay_buffer
    with np.load(path, allow_pickle=False) as saved:
        for key in _BUFFER_ARRAYS:
            if key in saved.files:
                target = getattr(buf, key)
                if target is None or target.shape != saved[key].shape:
                    raise ValueError(f"{path.name}: {key} has shape {saved[key].shape}, this run's buffer "
                                     f"{None if target is None else target.shape}")  # fmt: skip
                target[...] = saved[key]
        buf.pos, buf.full = int(saved["pos"]), bool(saved["full"])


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
        kwargs = {"net_arch": [64, 64], "activation_fn": nn.Tanh}
        self.model = cls("MlpPolicy", self.venv, learning_rate=config.learning_rate, seed=config.seed,
                         policy_kwargs=kwargs, verbose=0)  # fmt: skip
        self.log = []
        if resume:
            try:
                load_model_safely(self.model, model_path)
                if algo == "sb3-sac":
                    load_replay_buffer(self.model, self.run_dir / REPLAY_BUFFER)
                    if (self.run_dir / "replay_buffer.pkl").exists() and not (self.run_dir / REPLAY_BUFFER).exists():
                        warnings.warn(
                            f"{self.run_dir / 'replay_buffer.pkl'}: a pickled replay buffer of an older "
                            "chase_escape is never loaded; SAC goes on with an empty buffer",
                            stacklevel=2,
                        )
            except Exception as exc:  # noqa: BLE001 - a damaged model.zip, whatever SB3 raises
                self.close()
                raise RunError(f"{model_path}: not a readable SB3 model ({type(exc).__name__}: {exc}); restore it "
                               "or start a new run with another --out") from None  # fmt: skip
            self.log = self.folder.read_metrics()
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
            save_replay_buffer(self.model, self.run_dir / REPLAY_BUFFER)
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
