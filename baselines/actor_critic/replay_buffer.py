"""The replay buffer of the actor-critic trainers (MADDPG / MATD3)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from chase_escape.core.records import AGENTS, CHASER, BatchTransition, Transition


class ReplayBuffer:
    """Transitions as float32 arrays: global state, per-agent obs / action / reward, done."""

    def __init__(self, capacity: int, dims: dict[str, int]) -> None:
        self.capacity, self.size, self.pos = capacity, 0, 0
        self.data = {k: np.zeros((capacity, d), np.float32) for k, d in dims.items()}
        self._row_pos = np.zeros(0, dtype=np.int64)  # where each episode of a batch put its last transition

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
        row: dict[str, Any] = {"state": t.state, "next_state": t.next_state, "done": float(t.terminations[CHASER])}
        for a in AGENTS:
            row |= {f"obs_{a}": t.obs[a], f"next_obs_{a}": t.next_obs[a], f"act_{a}": t.actions[a],
                    f"next_act_{a}": t.actions[a], f"rew_{a}": t.rewards[a]}  # fmt: skip
        self.add(row)

    def add_batch(self, t: BatchTransition, first: bool, limit: int | None = None) -> int:
        """Store the rows of a ``play_batch`` step that stepped (``t.active``; at most the first
        ``limit`` of them), as :meth:`add_transition` stores each: every episode's next actions are
        filled by its own following transition (``first=False``). Returns how many were stored."""
        assert t.state is not None and t.next_state is not None, "play_batch(..., with_state=True) gives the states"
        rows = np.flatnonzero(t.active)[:limit]
        k = len(rows)
        if not first and self.size:
            prev = self._row_pos[rows]
            for a in AGENTS:
                self.data[f"next_act_{a}"][prev] = t.actions[a][rows]
        if first:
            self._row_pos = np.zeros(len(t.active), dtype=np.int64)
        pos = (self.pos + np.arange(k)) % self.capacity
        row: dict[str, Any] = {"state": t.state[rows], "next_state": t.next_state[rows],
                               "done": t.terminations[rows, None]}  # fmt: skip
        for a in AGENTS:
            row |= {f"obs_{a}": t.obs[a][rows], f"next_obs_{a}": t.next_obs[a][rows], f"act_{a}": t.actions[a][rows],
                    f"next_act_{a}": t.actions[a][rows], f"rew_{a}": t.rewards[a][rows, None]}  # fmt: skip
        for key, v in row.items():
            self.data[key][pos] = v
        self._row_pos[rows] = pos
        self.pos = (self.pos + k) % self.capacity
        self.size = min(self.size + k, self.capacity)
        return k

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        idx = rng.integers(self.size, size=n)
        return {k: torch.from_numpy(v[idx]) for k, v in self.data.items()}

    def to_tree(self) -> dict[str, Any]:
        """Plain data for a checkpoint: only the filled part of each array."""
        return {"capacity": self.capacity, "size": self.size, "pos": self.pos,
                "data": {k: v[: self.size].copy() for k, v in self.data.items()}}  # fmt: skip

    @classmethod
    def from_tree(cls, tree: dict[str, Any]) -> ReplayBuffer:
        data = tree["data"]
        buf = cls(int(tree["capacity"]), {k: v.shape[1] for k, v in data.items()})
        buf.size, buf.pos = int(tree["size"]), int(tree["pos"])
        for k, v in data.items():
            buf.data[k][: len(v)] = v
        return buf
