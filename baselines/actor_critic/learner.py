"""The MATD3 / MADDPG learner in torch: per-agent actors and centralised critics, one update step.

Decentralised actors (the 2x64 tanh MLP of the CMA-ES policies, exported to the same ``.npz``
format by :func:`actor_to_policy`) and centralised critics ``Q_i(s, a_chaser, a_escapee)`` over
the env's global state, one set per learning agent; target networks with Polyak averaging. MATD3
(Ackermann et al. 2019) = MADDPG (Lowe et al. 2017) with twin critics (the minimum in the
target), target-policy smoothing and delayed actor updates: the ``n_critics``, ``target_noise``
and ``policy_delay`` fields of :class:`~.trainer.MATD3Config`.
"""

from __future__ import annotations

import copy
import io
from typing import Any, cast

import numpy as np
import torch
from torch import nn

from chase_escape.core.records import AGENTS, CHASER, ESCAPEE
from chase_escape.policies.mlp import MLPPolicy

from ..common.torch_layers import linear_layers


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


class AgentNets(nn.Module):
    """One learning agent: actor, its target, ``n_critics`` centralised critics and their targets
    (``cfg``, here and below, is a :class:`~.trainer.MATD3Config`)."""

    def __init__(self, obs_dim: int, act_dim: int, critic_in: int, cfg: Any) -> None:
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

    def __init__(self, dims: dict[str, int], cfg: Any, learners: tuple[str, ...]) -> None:
        self.cfg, self.learners, self.dims = cfg, learners, dims
        critic_in = dims["state"] + dims[f"act_{CHASER}"] + dims[f"act_{ESCAPEE}"]
        self.nets = {a: AgentNets(dims[f"obs_{a}"], dims[f"act_{a}"], critic_in, cfg) for a in learners}
        self.updates = 0

    def state_bytes(self) -> bytes:
        """Every network's and optimiser's tensors and the update count, for a checkpoint (read back
        by :meth:`load_state_bytes` with ``torch.load(weights_only=True)``: no code from the file runs)."""
        state = {"updates": self.updates, "nets": {a: {"params": n.state_dict(), "actor_opt": n.actor_opt.state_dict(),
                                                        "critic_opt": n.critic_opt.state_dict()}
                                                    for a, n in self.nets.items()}}  # fmt: skip
        buf = io.BytesIO()
        torch.save(state, buf)
        return buf.getvalue()

    def load_state_bytes(self, data: bytes) -> None:
        state = torch.load(io.BytesIO(data), weights_only=True)
        if sorted(state["nets"]) != sorted(self.nets):
            raise ValueError(
                f"the checkpoint's learners {sorted(state['nets'])} are not this run's {sorted(self.nets)}"
            )
        for agent, saved in state["nets"].items():
            nets = self.nets[agent]
            nets.load_state_dict(saved["params"])
            nets.actor_opt.load_state_dict(saved["actor_opt"])
            nets.critic_opt.load_state_dict(saved["critic_opt"])
        self.updates = int(state["updates"])

    def target_actions(self, agent: str, next_obs: torch.Tensor, noise: torch.Tensor | None = None) -> torch.Tensor:
        """``clip(mu'(o') + clip(eps, -c, c), -1, 1)``; eps ~ N(0, target_noise^2) unless given."""
        nets = self.nets[agent]
        # target_actor=False: the current actor, as TorchRL's DDPGLoss does by default (delay_actor=False)
        a = (nets.actor_target if self.cfg.target_actor else nets.actor)(next_obs)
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
            # one critic (MADDPG) or two (MATD3); sum() starts from the int 0, hence the cast
            critic_loss = cast(torch.Tensor, sum(((c(x) - y) ** 2).mean() for c in nets.critics))
            _descend(nets.critic_opt, critic_loss, nets.critics, cfg.max_grad_norm)
            stats[f"losses/critic_{agent}"] = float(critic_loss.detach())
            if self.updates % cfg.policy_delay == 0:
                acts = {a: batch[f"act_{a}"] for a in AGENTS}
                acts[agent] = nets.actor(batch[f"obs_{agent}"])
                xa = torch.cat([batch["state"], acts[CHASER], acts[ESCAPEE]], dim=1)
                actor_loss = -nets.critics[0](xa).mean()
                _descend(nets.actor_opt, actor_loss, nets.actor, cfg.max_grad_norm)
                stats[f"losses/actor_{agent}"] = float(actor_loss.detach())
                with torch.no_grad():
                    for net, target in ((nets.actor, nets.actor_target), (nets.critics, nets.critic_targets)):
                        for p, tp in zip(net.parameters(), target.parameters()):
                            tp.mul_(1.0 - cfg.tau).add_(p, alpha=cfg.tau)
        return stats


def _descend(optimizer: torch.optim.Optimizer, loss: torch.Tensor, net: nn.Module, max_grad_norm: float) -> None:
    """One gradient step of ``net`` on ``loss``, its gradient norm clipped first when
    ``max_grad_norm`` > 0."""
    optimizer.zero_grad()
    loss.backward()
    if max_grad_norm > 0:
        nn.utils.clip_grad_norm_(net.parameters(), max_grad_norm)
    optimizer.step()


class NoisyActor:
    """Behaviour policy for ``play`` (one observation) and ``play_batch`` (a batch of them): the
    actor plus Gaussian noise, clipped to [-1, 1]."""

    def __init__(self, actor: nn.Sequential, noise: float, rng: np.random.Generator, random_actions: bool) -> None:
        self.actor, self.noise, self.rng, self.random_actions = actor, noise, rng, random_actions

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        dim = cast(nn.Linear, self.actor[-2]).out_features  # the last Linear, before the output tanh
        size = (*np.shape(obs)[:-1], dim)  # one observation, or a batch of them (N, obs_dim)
        if self.random_actions:
            return self.rng.uniform(-1.0, 1.0, size)
        with torch.no_grad():
            a = self.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(np.float64)
        return np.clip(a + self.rng.normal(0.0, self.noise, size), -1.0, 1.0)
