"""The MLP policy of the paper ("Training Details"): two hidden layers of 64, tanh, numpy forward.

The parameters live in one flat float64 vector (what CMA-ES asks for and tells back); the output
layer is tanh too, so actions land in the env's ``[-1, 1]`` boxes. A policy saves to a small
``.npz`` holding its weights and metadata (sizes, robot, role, d_min, scenario it was trained in).

Optional observation normalisation (ARS, Mania et al. 2018, "V2"): the input is ``(s - mean) /
std`` with statistics of every observation the trainer's rollouts visited
(:class:`chase_escape.policies.normalisation.RunningMeanStd`); they are not parameters, they
travel and save with the policy.
"""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from chase_escape.core.checkpoint import atomic_write_bytes

FORMAT_VERSION = 1

#: how the last layer's pre-activation becomes an action (:func:`squash`)
OUTPUTS = ("tanh", "clip", "tanh_forward")


def mlp_forward(x: np.ndarray, layers: Sequence[tuple[np.ndarray, np.ndarray]], output: str) -> np.ndarray:
    """The network: tanh hidden layers ``x @ w + b``, then :func:`squash`. ``MLPPolicy.act`` runs
    it on one policy's layers; the batched game on many policies' layers stacked along leading
    axes (``chase_escape.runtime.batched_rollout``), so both evaluate the same expression."""
    for w, b in layers[:-1]:
        x = np.tanh(x @ w + b)
    w, b = layers[-1]
    return squash(x @ w + b, output)


def squash(x: np.ndarray, output: str) -> np.ndarray:
    """The action from the last layer's pre-activation ``x`` (``(..., act_dim)``):

    - ``"tanh"``: ``tanh(x)``, the paper's network;
    - ``"clip"``: ``clip(x, -1, 1)``, how SB3's PPO acts;
    - ``"tanh_forward"``: ``tanh(x)`` with the first coordinate mapped onto ``[0, 1]`` as
      ``(tanh(x0) + 1) / 2``: a dot-bot escapee that commands only forward speeds (the paper's
      "desired forward and spinning speeds", ``v`` in ``[0, 2]`` m/s; docs/escapees.md).
    """
    if output == "tanh":
        return np.tanh(x)
    if output == "clip":
        return np.clip(x, -1.0, 1.0)
    a = np.tanh(x)
    a[..., 0] = 0.5 * (a[..., 0] + 1.0)
    return a


class MLPPolicy:
    """``a = tanh(W3 tanh(W2 tanh(W1 s + b1) + b2) + b3)``.

    ``output`` (:func:`squash`): ``"clip"`` replaces the last tanh by a clip to [-1, 1] (how SB3's
    PPO acts), ``"tanh_forward"`` maps the first action onto [0, 1] (a forward-only escapee). With
    ``obs_mean`` / ``obs_std`` set, ``s`` is first replaced by ``(s - obs_mean) / obs_std``.

    Args:
        obs_dim: observation size (Laikago chaser 27, unicycle chaser 5, escapee 3).
        act_dim: action size (Laikago 12, unicycle and escapee 2).
        hidden: hidden layer widths.
        params: flat parameter vector; zeros (the standing pose for the Laikago) if omitted.
        metadata: free-form facts saved with the policy (robot, role, d_min, scenario, ...).
        output: ``"tanh"`` (the paper's network), ``"clip"`` or ``"tanh_forward"`` (:func:`squash`).
        obs_mean, obs_std: observation normalisation (both or neither), shape ``(obs_dim,)``.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (64, 64),
        params: np.ndarray | None = None,
        metadata: dict[str, Any] | None = None,
        output: str = "tanh",
        obs_mean: np.ndarray | None = None,
        obs_std: np.ndarray | None = None,
    ) -> None:
        if output not in OUTPUTS:
            raise ValueError(f"MLPPolicy output: expected one of {OUTPUTS}, got {output!r}")
        self.output = output
        self.obs_dim, self.act_dim, self.hidden = int(obs_dim), int(act_dim), tuple(int(h) for h in hidden)
        sizes = (self.obs_dim, *self.hidden, self.act_dim)
        self.shapes = [(n_in, n_out) for n_in, n_out in zip(sizes[:-1], sizes[1:])]
        self.num_params = sum(n_in * n_out + n_out for n_in, n_out in self.shapes)
        self.metadata = dict(metadata or {})
        self.set_params(np.zeros(self.num_params) if params is None else params)
        self.set_normalizer(obs_mean, obs_std)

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

    def set_normalizer(self, mean: np.ndarray | None, std: np.ndarray | None) -> None:
        """Normalise inputs as ``(s - mean) / std`` from now on; ``(None, None)`` switches it off."""
        if (mean is None) != (std is None):
            raise ValueError("MLPPolicy normalizer: expected both obs_mean and obs_std, or neither")
        if mean is None:
            self.obs_mean = self.obs_std = None
            return
        mean = np.array(mean, dtype=np.float64).ravel()
        std = np.array(std, dtype=np.float64).ravel()
        if mean.shape != (self.obs_dim,) or std.shape != (self.obs_dim,):
            raise ValueError(
                f"MLPPolicy normalizer: expected obs_mean and obs_std of shape ({self.obs_dim},), "
                f"got {mean.shape} and {std.shape}"
            )
        if not (np.isfinite(mean).all() and np.isfinite(std).all() and (std > 0).all()):
            raise ValueError("MLPPolicy normalizer: expected finite obs_mean and positive finite obs_std")
        self.obs_mean, self.obs_std = mean, std

    #: the policy contract (chase_escape.policies.actors): no episode state, normalised actions
    stateful = False
    action_units = "normalised"

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Nothing to reset: the policy keeps no episode state."""

    def act(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        """Action(s) for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``."""
        x = np.asarray(obs, dtype=np.float64)
        if self.obs_mean is not None:
            assert self.obs_std is not None  # set together with obs_mean (set_normalizer)
            x = (x - self.obs_mean) / self.obs_std
        return mlp_forward(x, self.layers, self.output)

    __call__ = act

    def __getstate__(self) -> dict[str, Any]:
        # Only the flat vector travels (the layer views would pickle as copies, doubling the size).
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": self.hidden,
                "params": self._flat, "metadata": self.metadata, "output": self.output,
                "obs_mean": self.obs_mean, "obs_std": self.obs_std}  # fmt: skip

    def __setstate__(self, state: dict[str, Any]) -> None:
        type(self).__init__(self, state["obs_dim"], state["act_dim"], state["hidden"], state["params"],
                            state["metadata"], state.get("output", "tanh"), state.get("obs_mean"),
                            state.get("obs_std"))  # fmt: skip

    def save(self, path: str | Path, **metadata: Any) -> Path:
        """Write ``path`` (``.npz``) atomically, with ``metadata`` merged into the policy's own."""
        meta = {**self.metadata, **metadata}
        header = {"format": FORMAT_VERSION, "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                  "hidden": list(self.hidden), "output": self.output, "metadata": meta}  # fmt: skip
        arrays: dict[str, Any] = {"params": self._flat, "header": np.array(json.dumps(header))}
        if self.obs_mean is not None:
            arrays.update(obs_mean=self.obs_mean, obs_std=self.obs_std)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        path = Path(path)
        atomic_write_bytes(path, buf.getvalue())
        return path

    @classmethod
    def load(cls, path: str | Path, **expect: Any) -> MLPPolicy:
        """Load a saved policy; each ``expect`` keyword (``obs_dim``, ``act_dim``, ``robot``, ``role``)
        must match what was saved, else ``ValueError`` saying what was expected and found."""
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                header = json.loads(str(data["header"]))
                params = data["params"]
                norm = (data["obs_mean"], data["obs_std"]) if "obs_mean" in data else (None, None)
            policy = cls(header["obs_dim"], header["act_dim"], header["hidden"], params, header["metadata"],
                         header.get("output", "tanh"), *norm)  # fmt: skip
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: no such policy file") from None
        except Exception as exc:  # noqa: BLE001 - a damaged or foreign file, whatever numpy raises
            raise ValueError(
                f"{path}: not a policy saved by chase_escape ({type(exc).__name__}: {exc}); expected an .npz "
                "written by MLPPolicy.save"
            ) from None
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
        norm = ", normalised" if self.obs_mean is not None else ""
        return f"MLPPolicy({self.obs_dim} -> {self.hidden} -> {self.act_dim}, {self.num_params} params{norm})"
