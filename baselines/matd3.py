"""MATD3 and MADDPG in torch, collecting data through the shared rollout API (``chase_escape.play``).

Decentralised actors (the 2x64 tanh MLP of the CMA-ES policies, exported to the same ``.npz``
format) and centralised critics ``Q_i(s, a_chaser, a_escapee)`` over the env's global state, one
set per learning agent; target networks with Polyak averaging; a replay buffer; Gaussian
exploration noise.

MATD3 (Ackermann et al. 2019) = MADDPG (Lowe et al. 2017) with three settings changed, as SB3's
TD3 relates to DDPG: twin critics with the minimum in the target (``n_critics=2``), target-policy
smoothing (clipped Gaussian noise on the target actions, on by default; AgileRL and xuance leave
it out), and delayed actor and target updates (``policy_delay=2``). MADDPG is ``n_critics=1``,
``target_noise=0``, ``policy_delay=1``.
"""

from __future__ import annotations

import copy
import json
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from chase_escape.checkpoint import atomic_write_bytes
from chase_escape.env import ChaseEscapeEnv
from chase_escape.escapees import make_escapee
from chase_escape.evaluation import evaluate
from chase_escape.policies import MLPPolicy
from chase_escape.records import CHASER, ESCAPEE
from chase_escape.rollout import Transition, play

from .base import load_checkpoint, open_run_dir
from .config import ENV_HELP, EnvConfig, _f

AGENTS = (CHASER, ESCAPEE)


@dataclass(frozen=True)
class MATD3Config(EnvConfig):
    chaser: str = _f("unicycle", ENV_HELP["chaser"])
    max_steps: int = _f(200, "episode length in env steps (200 x 10 x 0.002 s = the paper's 4 s)")
    action_repeat: int = _f(10, "simulation steps per env step (10: control at 50 Hz)")
    scenario: str = _f("learned", "env scenario (learned: the escapee acts)")
    escapee_learns: bool = _f(True, "train the escapee too (MARL); False: it plays `escapee`")
    escapee: str = _f("static", "registered escapee played when escapee_learns is False")
    seed: int = _f(0, "seeds torch, the noise, the buffer sampling and the episode seeds")
    episodes: int = _f(300, "training budget in episodes")
    max_seconds: float = _f(0.0, "also stop once training has used this much wall-clock time (0: no limit)")
    hidden: tuple[int, ...] = _f((64, 64), "hidden widths of actors and critics")
    actor_lr: float = _f(1e-3, "actor learning rate (Adam)")
    critic_lr: float = _f(1e-3, "critic learning rate (Adam)")
    gamma: float = _f(0.99, "discount per env step")
    tau: float = _f(0.005, "Polyak coefficient of the target networks")
    batch_size: int = _f(256, "minibatch size")
    buffer_size: int = _f(200_000, "replay buffer capacity (transitions)")
    learning_starts: int = _f(2000, "env steps of random actions before learning")
    updates_per_step: float = _f(0.5, "gradient updates per env step")
    exploration_noise: float = _f(0.1, "std of the Gaussian noise on behaviour actions")
    n_critics: int = _f(2, "critics per agent (MATD3 2, MADDPG 1)")
    target_noise: float = _f(0.2, "target-policy smoothing noise std (MADDPG 0)")
    target_noise_clip: float = _f(0.5, "clip of the smoothing noise")
    policy_delay: int = _f(2, "critic updates per actor / target update (MADDPG 1)")
    eval_every: int = _f(10, "evaluate the deterministic actors every this many episodes")
    checkpoint_seconds: float = _f(30.0, "checkpoint when this long has passed since the last one (and at the end)")
    eval_episodes: int = _f(5, "episodes per evaluation")

    def env_kwargs(self) -> dict[str, Any]:
        """Keywords of the env this run trains and evaluates in."""
        return self.env_keywords(scenario=self.scenario)

    def __post_init__(self) -> None:
        self.check_env()
        self.check_minimums(
            {"episodes": 1, "hidden": 1, "batch_size": 1, "buffer_size": 1,
             "learning_starts": 0, "updates_per_step": 0, "n_critics": 1, "policy_delay": 1, "eval_every": 1,
             "eval_episodes": 1, "max_seconds": 0, "checkpoint_seconds": 0},
            positive=("actor_lr", "critic_lr", "tau"),
        )  # fmt: skip


MADDPG_SETTINGS = {"n_critics": 1, "target_noise": 0.0, "policy_delay": 1}


def _mlp(n_in: int, n_out: int, hidden: tuple[int, ...], out_tanh: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    sizes = (n_in, *hidden)
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.Tanh()]
    layers.append(nn.Linear(sizes[-1], n_out))
    if out_tanh:
        layers.append(nn.Tanh())
    return nn.Sequential(*layers)


def actor_to_policy(actor: nn.Sequential, metadata: dict[str, Any]) -> MLPPolicy:
    """The torch actor as an ``MLPPolicy`` (the same network, tanh everywhere)."""
    return MLPPolicy.from_layers(linear_layers(actor), metadata)


def linear_layers(modules: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(weight, bias)`` of every ``nn.Linear`` in ``modules``, in order."""
    return [
        (m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy()) for m in modules if isinstance(m, nn.Linear)
    ]


class ReplayBuffer:
    """Transitions as float32 arrays: global state, per-agent obs / action / reward, done."""

    def __init__(self, capacity: int, dims: dict[str, int]) -> None:
        self.capacity, self.size, self.pos = capacity, 0, 0
        self.data = {k: np.zeros((capacity, d), np.float32) for k, d in dims.items()}

    def add(self, row: dict[str, np.ndarray]) -> None:
        for k, v in row.items():
            self.data[k][self.pos] = v
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def add_transition(self, t: Transition, first: bool) -> None:
        """Store a ``play`` transition. Its next actions are filled by the following transition
        (``first=False``); an episode's last one keeps its own actions as the next ones."""
        if not first and self.size:
            prev = (self.pos - 1) % self.capacity
            for a in AGENTS:
                self.data[f"next_act_{a}"][prev] = t.actions[a]
        row = {"state": t.state, "next_state": t.next_state, "done": float(t.terminations[CHASER])}
        for a in AGENTS:
            row |= {f"obs_{a}": t.obs[a], f"next_obs_{a}": t.next_obs[a], f"act_{a}": t.actions[a],
                    f"next_act_{a}": t.actions[a], f"rew_{a}": t.rewards[a]}  # fmt: skip
        self.add(row)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        idx = rng.integers(self.size, size=n)
        return {k: torch.from_numpy(v[idx]) for k, v in self.data.items()}

    def __getstate__(self) -> dict[str, Any]:  # only the filled part travels into checkpoints
        return {"capacity": self.capacity, "size": self.size, "pos": self.pos,
                "data": {k: v[: self.size].copy() for k, v in self.data.items()}}  # fmt: skip

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.capacity, self.size, self.pos = state["capacity"], state["size"], state["pos"]
        self.data = {}
        for k, v in state["data"].items():
            full = np.zeros((self.capacity, v.shape[1]), np.float32)
            full[: len(v)] = v
            self.data[k] = full


class AgentNets(nn.Module):
    """One learning agent: actor, its target, ``n_critics`` centralised critics and their targets."""

    def __init__(self, obs_dim: int, act_dim: int, critic_in: int, cfg: MATD3Config) -> None:
        super().__init__()
        self.actor = _mlp(obs_dim, act_dim, cfg.hidden, out_tanh=True)
        self.critics = nn.ModuleList(_mlp(critic_in, 1, cfg.hidden, out_tanh=False) for _ in range(cfg.n_critics))
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_targets = copy.deepcopy(self.critics)
        for p in [*self.actor_target.parameters(), *self.critic_targets.parameters()]:
            p.requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.critic_lr)


class MATD3:
    """The learner: ``update(batch)`` does one gradient step for every learning agent."""

    def __init__(self, dims: dict[str, int], cfg: MATD3Config, learners: tuple[str, ...]) -> None:
        self.cfg, self.learners, self.dims = cfg, learners, dims
        critic_in = dims["state"] + dims[f"act_{CHASER}"] + dims[f"act_{ESCAPEE}"]
        self.nets = {a: AgentNets(dims[f"obs_{a}"], dims[f"act_{a}"], critic_in, cfg) for a in learners}
        self.updates = 0

    def target_actions(self, agent: str, next_obs: torch.Tensor, noise: torch.Tensor | None = None) -> torch.Tensor:
        """``clip(mu'(o') + clip(eps, -c, c), -1, 1)``; eps ~ N(0, target_noise^2) unless given."""
        a = self.nets[agent].actor_target(next_obs)
        if self.cfg.target_noise > 0:
            if noise is None:
                noise = torch.randn_like(a) * self.cfg.target_noise
            a = a + noise.clamp(-self.cfg.target_noise_clip, self.cfg.target_noise_clip)
        return a.clamp(-1.0, 1.0)

    def td_target(
        self, agent: str, batch: dict[str, torch.Tensor], next_actions: dict[str, torch.Tensor]
    ) -> torch.Tensor:
        """``r + gamma (1 - done) min_j Q'_j(s', a'_chaser, a'_escapee)``."""
        x = torch.cat([batch["next_state"], next_actions[CHASER], next_actions[ESCAPEE]], dim=1)
        q = torch.stack([c(x) for c in self.nets[agent].critic_targets]).min(dim=0).values
        return batch[f"rew_{agent}"] + self.cfg.gamma * (1.0 - batch["done"]) * q

    def _next_actions(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        out = {}
        for a in AGENTS:
            if a in self.nets:
                out[a] = self.target_actions(a, batch[f"next_obs_{a}"])
            else:  # a fixed opponent: its recorded next action stands in for its policy
                out[a] = batch[f"next_act_{a}"]
        return out

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        cfg, stats = self.cfg, {}
        with torch.no_grad():
            next_actions = self._next_actions(batch)
        self.updates += 1
        for agent in self.learners:
            nets = self.nets[agent]
            with torch.no_grad():
                y = self.td_target(agent, batch, next_actions)
            x = torch.cat([batch["state"], batch[f"act_{CHASER}"], batch[f"act_{ESCAPEE}"]], dim=1)
            critic_loss = sum(((c(x) - y) ** 2).mean() for c in nets.critics)
            nets.critic_opt.zero_grad()
            critic_loss.backward()
            nets.critic_opt.step()
            stats[f"losses/critic_{agent}"] = float(critic_loss.detach())
            if self.updates % cfg.policy_delay == 0:
                acts = {a: batch[f"act_{a}"] for a in AGENTS}
                acts[agent] = nets.actor(batch[f"obs_{agent}"])
                xa = torch.cat([batch["state"], acts[CHASER], acts[ESCAPEE]], dim=1)
                actor_loss = -nets.critics[0](xa).mean()
                nets.actor_opt.zero_grad()
                actor_loss.backward()
                nets.actor_opt.step()
                stats[f"losses/actor_{agent}"] = float(actor_loss.detach())
                with torch.no_grad():
                    for net, target in ((nets.actor, nets.actor_target), (nets.critics, nets.critic_targets)):
                        for p, tp in zip(net.parameters(), target.parameters()):
                            tp.mul_(1.0 - cfg.tau).add_(p, alpha=cfg.tau)
        return stats


class NoisyActor:
    """Behaviour policy for ``play``: the actor plus Gaussian noise, clipped to [-1, 1]."""

    def __init__(self, actor: nn.Module, noise: float, rng: np.random.Generator, random_actions: bool) -> None:
        self.actor, self.noise, self.rng, self.random_actions = actor, noise, rng, random_actions

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        dim = self.actor[-2].out_features
        if self.random_actions:
            return self.rng.uniform(-1.0, 1.0, dim)
        with torch.no_grad():
            a = self.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(np.float64)
        return np.clip(a + self.rng.normal(0.0, self.noise, dim), -1.0, 1.0)


class _TwistEscapee:
    """An escapee policy (``reset`` / ``act -> (v, omega)``) around a normalised-action callable."""

    def __init__(self, act: Callable[[np.ndarray], np.ndarray], max_speed: float, max_turn_rate: float) -> None:
        self.act_fn, self.scale = act, np.array([max_speed, max_turn_rate])

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        v, w = self.act_fn(observation) * self.scale
        return float(v), float(w)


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


class MATD3Trainer:
    """``train(max_iterations=episodes, callback)`` / ``policies()`` like the CMA-ES trainer."""

    def __init__(self, algo: str, config: MATD3Config, run_dir: str | Path, resume: bool = False) -> None:
        self.algo, self.cfg, self.run_dir = algo, config, Path(run_dir)
        torch.set_num_threads(1)  # 2x64 networks: threads cost more than they give
        self.env = ChaseEscapeEnv(**config.env_kwargs())
        try:
            self._lock = open_run_dir(self.run_dir, algo, config, resume)
        except BaseException:
            self.env.close()
            raise
        if resume:
            try:
                self.state: MATD3State = load_checkpoint(self.run_dir / "checkpoint.pkl", MATD3State, algo)
            except BaseException:
                self.close()
                raise
        else:
            torch.manual_seed(config.seed)
            env = self.env
            dims = {"state": env.state_space.shape[0]}
            for a in AGENTS:
                dims[f"obs_{a}"] = env.observation_space(a).shape[0]
                dims[f"act_{a}"] = env.action_space(a).shape[0]
            learners = AGENTS if config.escapee_learns else (CHASER,)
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
        # Rows appended after the last checkpoint are dropped: a resumed run re-runs those episodes.
        atomic_write_bytes(
            self.run_dir / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in self.state.log).encode()
        )

    # --- policies ------------------------------------------------------------------------------
    def policies(self) -> dict[str, Any]:
        nets = self.state.learner.nets
        out = {"chaser": actor_to_policy(nets[CHASER].actor, {"robot": self.cfg.chaser, "role": "chaser",
                                                               "algo": self.algo,
                                                               "action_repeat": self.cfg.action_repeat})}  # fmt: skip
        if ESCAPEE in nets:
            out["escapee"] = actor_to_policy(
                nets[ESCAPEE].actor, {"robot": "dotbot", "role": "escapee", "algo": self.algo}
            )
        return out

    def _escapee_for_play(self, noisy: bool, random_actions: bool = False) -> Any:
        s, limits = self.state, self.env.escapee.config
        if ESCAPEE not in s.learner.nets:
            return make_escapee(self.cfg.escapee)
        actor = s.learner.nets[ESCAPEE].actor
        fn = NoisyActor(actor, self.cfg.exploration_noise if noisy else 0.0, s.rng, random_actions)
        return _TwistEscapee(fn, limits.max_speed, limits.max_turn_rate)

    # --- training ------------------------------------------------------------------------------
    def train(self, max_iterations: int | None = None, callback: Callable[[dict], bool] | None = None) -> bool:
        from tqdm.auto import tqdm

        s, cfg, done = self.state, self.cfg, 0
        last_checkpoint = time.perf_counter()
        # A wall-clock budget shows as seconds (it is the one that binds when it is set), else episodes.
        timed = bool(cfg.max_seconds)
        bar = tqdm(total=cfg.max_seconds if timed else cfg.episodes, initial=round(s.seconds) if timed else s.episode,
                   desc=f"{self.algo} ({cfg.chaser})", unit="s" if timed else "ep", dynamic_ncols=True)  # fmt: skip
        while s.episode < cfg.episodes and not (cfg.max_seconds and s.seconds >= cfg.max_seconds):
            if max_iterations is not None and done >= max_iterations:
                break
            row = self._episode()
            done += 1
            if time.perf_counter() - last_checkpoint >= cfg.checkpoint_seconds:
                self._checkpoint()
                last_checkpoint = time.perf_counter()
            with open(self.run_dir / "metrics.jsonl", "a") as f:
                f.write(json.dumps(row) + "\n")
            bar.update(min(s.seconds, cfg.max_seconds) - bar.n if timed else 1)
            returns = (row["charts/episodic_return_chaser"], row["charts/episodic_return_escapee"])
            bar.set_postfix(episode=s.episode, chaser=f"{returns[0]:.2f}", escapee=f"{returns[1]:.2f}",
                            SPS=f"{row['SPS']:.0f}")  # fmt: skip
            if callback is not None and callback(row) is False:
                break
        bar.close()
        self._checkpoint()
        self.save_policies()
        return s.episode >= cfg.episodes or bool(cfg.max_seconds and s.seconds >= cfg.max_seconds)

    def _checkpoint(self) -> None:
        # The replay buffer makes this costly (tens of MB), hence every checkpoint_seconds.
        self.state.torch_rng = torch.get_rng_state()
        atomic_write_bytes(self.run_dir / "checkpoint.pkl", pickle.dumps(self.state))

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
            if s.steps >= cfg.learning_starts and s.buffer.size >= cfg.batch_size:
                debt += cfg.updates_per_step
                while debt >= 1.0:
                    stats = s.learner.update(s.buffer.sample(cfg.batch_size, s.rng))
                    debt -= 1.0
        s.episode += 1
        evaluation = (
            self.evaluate(cfg.eval_episodes) if s.episode % cfg.eval_every == 0 or s.episode == cfg.episodes else {}
        )
        dt = time.perf_counter() - t0  # evaluations count: wall-clock budgets compare with CMA-ES's
        s.seconds += dt
        row = {"episode": s.episode, "steps": n, "total_steps": s.steps, "seconds": dt, "total_seconds": s.seconds,
               "charts/episodic_return_chaser": ret[CHASER], "charts/episodic_return_escapee": ret[ESCAPEE],
               "catches": catches, "updates": s.learner.updates, "SPS": n / dt, **stats}  # fmt: skip
        row.update(evaluation)
        s.log.append(row)
        return row

    def evaluate(self, episodes: int, seed: int = 1_000_000) -> dict[str, float]:
        pols = self.policies()
        escapee = pols.get("escapee", self.cfg.escapee)
        summary = evaluate(self.cfg.env_kwargs(), pols["chaser"], escapee, episodes, seed).summary
        return {
            "eval/chaser_return": summary["chaser_return_mean"],
            "eval/escapee_return": summary["escapee_return_mean"],
            "eval/catch_rate": summary["catch_rate"],
            "eval/catches": summary["mean_catches"],
        }

    def save_policies(self) -> None:
        for role, policy in self.policies().items():
            policy.save(self.run_dir / f"{role}.npz")

    def close(self) -> None:
        """Close the env and give the run folder up (safe to call twice)."""
        try:
            self.env.close()
        finally:
            self._lock.release()


def config_for(algo: str, **fields_: Any) -> MATD3Config:
    cfg = MATD3Config(**fields_)
    return replace(cfg, **MADDPG_SETTINGS) if algo == "maddpg" else cfg


__all__ = ["MATD3", "MATD3Config", "MATD3Trainer", "ReplayBuffer", "actor_to_policy", "config_for"]
