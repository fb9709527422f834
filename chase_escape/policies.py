"""The MLP policy of the paper ("Training Details"): two hidden layers of 64, tanh, numpy forward.

The parameters live in one flat float64 vector (what CMA-ES asks for and tells back); the output
layer is tanh too, so actions land in the env's ``[-1, 1]`` boxes. A policy saves to a small
``.npz`` holding its weights and metadata (sizes, robot, role, d_min, scenario it was trained in).
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .checkpoint import atomic_write_bytes

FORMAT_VERSION = 1


class MLPPolicy:
    """``a = tanh(W3 tanh(W2 tanh(W1 s + b1) + b2) + b3)``.

    ``output="clip"`` replaces the last tanh by a clip to [-1, 1] (how SB3's PPO acts).

    Args:
        obs_dim: observation size (Laikago chaser 27, unicycle chaser 5, escapee 3).
        act_dim: action size (Laikago 12, unicycle and escapee 2).
        hidden: hidden layer widths.
        params: flat parameter vector; zeros (the standing pose for the Laikago) if omitted.
        metadata: free-form facts saved with the policy (robot, role, d_min, scenario, ...).
        output: ``"tanh"`` (the paper's network) or ``"clip"``.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (64, 64),
        params: np.ndarray | None = None,
        metadata: dict[str, Any] | None = None,
        output: str = "tanh",
    ) -> None:
        if output not in ("tanh", "clip"):
            raise ValueError(f"MLPPolicy output: expected 'tanh' or 'clip', got {output!r}")
        self.output = output
        self.obs_dim, self.act_dim, self.hidden = int(obs_dim), int(act_dim), tuple(int(h) for h in hidden)
        sizes = (self.obs_dim, *self.hidden, self.act_dim)
        self.shapes = [(n_in, n_out) for n_in, n_out in zip(sizes[:-1], sizes[1:])]
        self.num_params = sum(n_in * n_out + n_out for n_in, n_out in self.shapes)
        self.metadata = dict(metadata or {})
        self.set_params(np.zeros(self.num_params) if params is None else params)

    @classmethod
    def random(cls, obs_dim: int, act_dim: int, rng: np.random.Generator, scale: float = 0.1, **kw: Any):
        """Gaussian weights of standard deviation ``scale`` (CMA-ES's x0 + sigma0 draw)."""
        policy = cls(obs_dim, act_dim, **kw)
        policy.set_params(rng.normal(0.0, scale, policy.num_params))
        return policy

    @classmethod
    def from_layers(
        cls,
        layers: Sequence[tuple[np.ndarray, np.ndarray]],
        metadata: dict[str, Any] | None = None,
        output: str = "tanh",
    ) -> MLPPolicy:
        """From ``(weight, bias)`` pairs in torch's ``nn.Linear`` layout (weight ``(out, in)``)."""
        flat = np.concatenate([np.concatenate([np.asarray(w).T.ravel(), np.asarray(b).ravel()]) for w, b in layers])
        hidden = tuple(np.asarray(w).shape[0] for w, _ in layers[:-1])
        n_in, n_out = np.asarray(layers[0][0]).shape[1], np.asarray(layers[-1][0]).shape[0]
        return cls(n_in, n_out, hidden, flat.astype(np.float64), metadata, output)

    def get_params(self) -> np.ndarray:
        return self._flat.copy()

    def set_params(self, params: np.ndarray) -> None:
        flat = np.asarray(params, dtype=np.float64).ravel()
        if flat.shape != (self.num_params,):
            raise ValueError(f"MLPPolicy: expected {self.num_params} parameters, got {flat.size}")
        if not np.isfinite(flat).all():
            raise ValueError("MLPPolicy: parameters must be finite")
        self._flat = flat.copy()
        self.layers = []
        i = 0
        for n_in, n_out in self.shapes:
            w = self._flat[i : i + n_in * n_out].reshape(n_in, n_out)
            i += n_in * n_out
            b = self._flat[i : i + n_out]
            i += n_out
            self.layers.append((w, b))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Action(s) for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``."""
        x = np.asarray(obs, dtype=np.float64)
        for w, b in self.layers[:-1]:
            x = np.tanh(x @ w + b)
        w, b = self.layers[-1]
        x = x @ w + b
        return np.tanh(x) if self.output == "tanh" else np.clip(x, -1.0, 1.0)

    __call__ = act

    def __getstate__(self) -> dict[str, Any]:
        # Only the flat vector travels (the layer views would pickle as copies, doubling the size).
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": self.hidden,
                "params": self._flat, "metadata": self.metadata, "output": self.output}  # fmt: skip

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["obs_dim"], state["act_dim"], state["hidden"], state["params"], state["metadata"],
                      state.get("output", "tanh"))  # fmt: skip

    def save(self, path: str | Path, **metadata: Any) -> Path:
        """Write ``path`` (``.npz``) atomically, with ``metadata`` merged into the policy's own."""
        meta = {**self.metadata, **metadata}
        header = {"format": FORMAT_VERSION, "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                  "hidden": list(self.hidden), "output": self.output, "metadata": meta}  # fmt: skip
        buf = io.BytesIO()
        np.savez(buf, params=self._flat, header=np.array(json.dumps(header)))
        path = Path(path)
        atomic_write_bytes(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path: str | Path, **expect: Any) -> MLPPolicy:
        """Load a saved policy; each ``expect`` keyword (``obs_dim``, ``act_dim``, ``robot``, ``role``)
        must match what was saved, else ``ValueError`` saying what was expected and found."""
        with np.load(Path(path), allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            params = data["params"]
        policy = cls(header["obs_dim"], header["act_dim"], header["hidden"], params, header["metadata"],
                     header.get("output", "tanh"))  # fmt: skip
        found = {"obs_dim": policy.obs_dim, "act_dim": policy.act_dim, **policy.metadata}
        for key, want in expect.items():
            if want is not None and found.get(key) != want:
                raise ValueError(
                    f"{path}: expected a policy with {key}={want!r}, found {key}={found.get(key)!r} "
                    f"(saved for robot={found.get('robot')!r}, role={found.get('role')!r}, "
                    f"obs_dim={policy.obs_dim}, act_dim={policy.act_dim})"
                )
        return policy

    def __repr__(self) -> str:
        return f"MLPPolicy({self.obs_dim} -> {self.hidden} -> {self.act_dim}, {self.num_params} params)"
