"""The MLP policy of the paper ("Training Details"): two hidden layers of 64, tanh, numpy forward.

The parameters live in one flat float64 vector (what CMA-ES asks for and tells back); the output
layer is tanh too, so actions land in the env's ``[-1, 1]`` boxes. A policy saves to a small
``.npz`` holding its weights and metadata (sizes, robot, role, d_min, scenario it was trained in).

Optional observation normalisation (ARS, Mania et al. 2018, "V2"): the input is ``(s - mean) /
std`` with statistics of every observation the trainer's rollouts visited
(:class:`RunningMeanStd`); they are not parameters, they travel and save with the policy.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .checkpoint import atomic_write_bytes

FORMAT_VERSION = 1

#: how the last layer's pre-activation becomes an action (:func:`squash`)
OUTPUTS = ("tanh", "clip", "tanh_forward")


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

    #: the policy contract (chase_escape.actors): no episode state, normalised actions
    stateful = False
    action_units = "normalised"

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Nothing to reset: the policy keeps no episode state."""

    def act(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        """Action(s) for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``."""
        x = np.asarray(obs, dtype=np.float64)
        if self.obs_mean is not None:
            x = (x - self.obs_mean) / self.obs_std
        for w, b in self.layers[:-1]:
            x = np.tanh(x @ w + b)
        w, b = self.layers[-1]
        return squash(x @ w + b, self.output)

    __call__ = act

    def __getstate__(self) -> dict[str, Any]:
        # Only the flat vector travels (the layer views would pickle as copies, doubling the size).
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "hidden": self.hidden,
                "params": self._flat, "metadata": self.metadata, "output": self.output,
                "obs_mean": self.obs_mean, "obs_std": self.obs_std}  # fmt: skip

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["obs_dim"], state["act_dim"], state["hidden"], state["params"], state["metadata"],
                      state.get("output", "tanh"), state.get("obs_mean"), state.get("obs_std"))  # fmt: skip

    def save(self, path: str | Path, **metadata: Any) -> Path:
        """Write ``path`` (``.npz``) atomically, with ``metadata`` merged into the policy's own."""
        meta = {**self.metadata, **metadata}
        header = {"format": FORMAT_VERSION, "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                  "hidden": list(self.hidden), "output": self.output, "metadata": meta}  # fmt: skip
        arrays = {"params": self._flat, "header": np.array(json.dumps(header))}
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


class RunningMeanStd:
    """Mean and variance of every observation seen, merged batch by batch (Chan et al.'s parallel
    update), for ARS-style normalisation. ``std`` is 1 where the variance is below ``1e-8``
    (a constant input, e.g. the target's fixed height), as in ARS."""

    def __init__(self, dim: int) -> None:
        self.count = 0
        self.mean = np.zeros(dim)
        self.m2 = np.zeros(dim)  # sum of squared deviations from the mean

    def update(self, count: int, total: np.ndarray, total_sq: np.ndarray) -> None:
        """Merge a batch given as its size, sum and sum of squares."""
        if count <= 0:
            return
        b_mean = total / count
        b_m2 = np.maximum(total_sq - count * b_mean * b_mean, 0.0)
        n = self.count + count
        delta = b_mean - self.mean
        self.mean = self.mean + delta * (count / n)
        self.m2 = self.m2 + b_m2 + delta * delta * (self.count * count / n)
        self.count = n

    @property
    def var(self) -> np.ndarray:
        return self.m2 / self.count if self.count > 1 else np.ones_like(self.mean)

    @property
    def std(self) -> np.ndarray:
        var = self.var
        return np.where(var < 1e-8, 1.0, np.sqrt(np.maximum(var, 1e-8)))


@dataclass(frozen=True)
class TrotGenerator:
    """The periodic trajectory generator of :class:`GaitPolicy` (PMTG's TG), a trot in the
    Laikago's normalised action units (``q_des = q_ref + 0.5 a``).

    At phase ``phi`` leg ``l`` (FR, FL, RR, RL) is at ``phi_l = phi + phase_offsets[l]``; its
    abduction is 0, its upper leg ``s * swing * cos(phi_l)`` and its knee
    ``-s * lift * max(0, sin(phi_l))`` (the foot lifts in the half-cycle the leg swings
    forward), with ``s`` the amplitude the policy sets. Diagonal legs in phase make the trot. With
    no modulation and no residual the Laikago trots forward at about 0.4 m/s without falling
    (measured: 6 s, 3 seeds, PD 180 / 8).
    """

    frequency: float = 2.0  # Hz at zero modulation
    frequency_range: float = 0.5  # f = frequency * (1 + frequency_range * m_f), m_f in (-1, 1)
    swing: float = 0.3
    lift: float = 0.6
    phase_offsets: tuple[float, ...] = (0.0, math.pi, math.pi, 0.0)

    #: the policy's modulations (MLP outputs after the residual): frequency, amplitude
    num_modulations: ClassVar[int] = 2
    kind: ClassVar[str] = "trot"

    def action(self, phase: float, amplitude: float = 1.0) -> np.ndarray:
        """The 12-D generator action at ``phase`` (rad) and amplitude scale ``amplitude``."""
        phases = phase + np.asarray(self.phase_offsets)
        a = np.zeros(12)
        a[1::3] = amplitude * self.swing * np.cos(phases)
        a[2::3] = -amplitude * self.lift * np.maximum(0.0, np.sin(phases))
        return a

    def modulated(self, phase: float, modulations: np.ndarray) -> np.ndarray:
        """The action under the policy's modulations ``(m_f, m_a)``: amplitude ``1 + m_a``."""
        return self.action(phase, 1.0 + modulations[1])

    def frequency_at(self, modulation: float) -> float:
        return self.frequency * (1.0 + self.frequency_range * modulation)


@dataclass(frozen=True)
class FootTrotGenerator:
    """A trot in foot space that can steer: the generator of ``policy="foot-gait"``.

    Each foot follows a path in the body frame set by a commanded twist ``(vx, omega)``: in stance
    (half of each period) it moves with the ground, ``(vx - omega y_l, omega x_l) T / 2`` from front
    to back about its standing position ``(x_l, y_l)``; in swing it returns, lifted on a half sine
    of height ``lift``. Diagonal legs are in phase (a trot); joint angles come from the closed-form
    inverse kinematics (:mod:`chase_escape.robots.laikago_kinematics`) and are expressed in the
    Laikago's normalised action units (``q_des = q_ref + action_scale a``, clipped to [-1, 1]).
    The policy's three modulations set the frequency ``f (1 + frequency_range m_f)``, the speed
    ``speed + speed_range m_v`` and the turn ``turn_range m_w``. With no modulation and no
    residual it walks straight at about 0.27 m/s without falling (6 s, tested); measured open loop
    (``benchmarks/gait_envelope.py``), a (0.4 m/s, +-3 rad/s) command turns it at +0.50 / -0.47
    rad/s without a fall, where the joint-space :class:`TrotGenerator` cannot turn; asked for
    0.8 m/s it fell. The speed the chase needs has to come from the policy's residual.
    """

    frequency: float = 2.0  # Hz at zero modulation
    frequency_range: float = 0.3
    lift: float = 0.05  # m
    speed: float = 0.4  # commanded vx (m/s) at zero modulation
    speed_range: float = 0.4
    turn_range: float = 3.0  # commanded omega (rad/s) at m_w = 1
    action_scale: float = 0.5  # the Laikago's rad per action unit
    phase_offsets: tuple[float, ...] = (0.0, math.pi, math.pi, 0.0)

    num_modulations: ClassVar[int] = 3
    kind: ClassVar[str] = "foot"

    def feet(self, phase: float, vx: float, omega: float, frequency: float | None = None) -> np.ndarray:
        """The four toe targets ``(4, 3)`` in the base link's frame at ``phase`` (rad)."""
        standing = _standing_feet()
        half_period = 0.5 / (self.frequency if frequency is None else frequency)
        ph = (phase + np.asarray(self.phase_offsets)) % (2.0 * math.pi)
        stride = np.stack((vx - omega * standing[:, 1], omega * standing[:, 0]), axis=1) * half_period
        stance = ph < math.pi
        s = np.where(stance, 0.5 - ph / math.pi, (ph - math.pi) / math.pi - 0.5)  # -0.5 .. 0.5 of a stride
        out = standing.copy()
        out[:, :2] += s[:, None] * stride
        out[:, 2] += np.where(stance, 0.0, self.lift * np.sin((s + 0.5) * math.pi))
        return out

    def action(self, phase: float, vx: float, omega: float, frequency: float | None = None) -> np.ndarray:
        """The 12-D normalised action that puts the toes on :meth:`feet`."""
        from .robots.laikago import REFERENCE_POSE
        from .robots.laikago_kinematics import joint_angles

        q = joint_angles(self.feet(phase, vx, omega, frequency))
        a = (q - REFERENCE_POSE) / self.action_scale
        return np.minimum(np.maximum(a, -1.0, out=a), 1.0, out=a)

    def modulated(self, phase: float, modulations: np.ndarray) -> np.ndarray:
        """The action under the policy's modulations ``(m_f, m_v, m_w)``."""
        vx = self.speed + self.speed_range * modulations[1]
        return self.action(phase, vx, self.turn_range * modulations[2], self.frequency_at(modulations[0]))

    def frequency_at(self, modulation: float) -> float:
        return self.frequency * (1.0 + self.frequency_range * modulation)


@functools.cache
def _standing_feet() -> np.ndarray:
    """The Laikago's toes in its reference pose (imported late: this module loads no simulator)."""
    from .robots.laikago import REFERENCE_POSE
    from .robots.laikago_kinematics import toe_positions

    feet = toe_positions(REFERENCE_POSE)
    feet.flags.writeable = False
    return feet


#: the gait generators a saved :class:`GaitPolicy` can name
GENERATORS = {TrotGenerator.kind: TrotGenerator, FootTrotGenerator.kind: FootTrotGenerator}


class GaitPolicy:
    """A policy modulating a trajectory generator (PMTG, Iscen, Tan et al. 2018), beside the MLP.

    The MLP sees the observation and the generator's phase ``(sin phi, cos phi)`` and outputs a
    residual ``r`` (12) and the generator's modulations ``m``, frequency first; the action is
    ``clip(TG(phi, m) + residual_scale * r, -1, 1)``, then the phase advances by
    ``2 pi f(m_f) control_dt``. Generators: :class:`TrotGenerator` (``m = (m_f, m_a)``, amplitude
    ``1 + m_a``; the default) and :class:`FootTrotGenerator` (``m = (m_f, m_v, m_w)``: frequency,
    speed, turn). All-zero parameters give the generator's plain trot, a walking start for CMA-ES
    instead of a standing one. ``control_dt`` must be the env's step
    (``0.002 * action_repeat``). The phase is episode state: :meth:`reset` starts it at 0 (the
    rollout API calls it), so the symmetry term of Eq. 1, which queries the policy twice per
    step, is not available with this policy.

    Its parameters, normaliser and save / load are those of the inner MLP (``obs_dim + 2`` inputs,
    ``act_dim + len(m)`` outputs; the generator's numbers and kind in its metadata);
    :func:`load_policy` brings back every kind.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int = 12,
        hidden: Sequence[int] = (64, 64),
        params: np.ndarray | None = None,
        metadata: dict[str, Any] | None = None,
        control_dt: float = 0.002,
        generator: TrotGenerator | FootTrotGenerator = TrotGenerator(),
        residual_scale: float = 0.5,
        obs_mean: np.ndarray | None = None,
        obs_std: np.ndarray | None = None,
    ) -> None:
        if act_dim != 12:
            raise ValueError(f"GaitPolicy: the trot generator drives the Laikago's 12 joints, got act_dim={act_dim}")
        if not (math.isfinite(control_dt) and control_dt > 0):
            raise ValueError(f"GaitPolicy: expected a positive control_dt (s), got {control_dt!r}")
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.control_dt, self.generator, self.residual_scale = float(control_dt), generator, float(residual_scale)
        self.mlp = MLPPolicy(self.obs_dim + 2, self.act_dim + generator.num_modulations, hidden, params, metadata)
        self.set_normalizer(obs_mean, obs_std)
        self.phase = 0.0

    hidden = property(lambda self: self.mlp.hidden)
    num_params = property(lambda self: self.mlp.num_params)
    metadata = property(lambda self: self.mlp.metadata)

    def get_params(self) -> np.ndarray:
        return self.mlp.get_params()

    def set_params(self, params: np.ndarray) -> None:
        self.mlp.set_params(params)

    def set_normalizer(self, mean: np.ndarray | None, std: np.ndarray | None) -> None:
        """Normalise the observation part of the MLP's input (the phase features pass unchanged)."""
        if mean is None or std is None:
            self.mlp.set_normalizer(mean, std)  # both None, or the MLP's error for one of them
        else:
            self.mlp.set_normalizer(np.append(mean, (0.0, 0.0)), np.append(std, (1.0, 1.0)))

    @property
    def obs_mean(self) -> np.ndarray | None:
        return None if self.mlp.obs_mean is None else self.mlp.obs_mean[:-2]

    @property
    def obs_std(self) -> np.ndarray | None:
        return None if self.mlp.obs_std is None else self.mlp.obs_std[:-2]

    def reset(self, rng: np.random.Generator | None = None) -> None:
        self.phase = 0.0

    stateful = True  # the trot generator's phase
    action_units = "normalised"

    def act(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        """The action for one observation; advances the phase by one control step."""
        x = np.asarray(obs, dtype=np.float64)
        out = self.mlp.act(np.concatenate((x, (math.sin(self.phase), math.cos(self.phase)))))
        tg, modulations = self.generator, out[12:]
        action = tg.modulated(self.phase, modulations) + self.residual_scale * out[:12]
        self.phase = (self.phase + 2.0 * math.pi * tg.frequency_at(modulations[0]) * self.control_dt) % (2.0 * math.pi)
        return np.minimum(np.maximum(action, -1.0, out=action), 1.0, out=action)

    __call__ = act

    def save(self, path: str | Path, **metadata: Any) -> Path:
        gait = {"control_dt": self.control_dt, "residual_scale": self.residual_scale,
                "generator": dataclasses.asdict(self.generator), "generator_kind": self.generator.kind}  # fmt: skip
        return self.mlp.save(path, policy="gait", gait=gait, **metadata)

    @classmethod
    def from_mlp(cls, mlp: MLPPolicy) -> GaitPolicy:
        """The gait policy whose inner MLP (as saved, with ``metadata['gait']``) is ``mlp``."""
        gait = mlp.metadata["gait"]
        gen = dict(gait["generator"])
        gen["phase_offsets"] = tuple(gen["phase_offsets"])
        generator = GENERATORS[gait.get("generator_kind", "trot")](**gen)  # saved before the foot trot: "trot"
        policy = cls(mlp.obs_dim - 2, mlp.act_dim - generator.num_modulations, mlp.hidden, mlp.get_params(),
                     mlp.metadata, gait["control_dt"], generator, gait["residual_scale"])  # fmt: skip
        policy.mlp.set_normalizer(mlp.obs_mean, mlp.obs_std)
        return policy

    def __repr__(self) -> str:
        return f"GaitPolicy({self.generator.kind} TG + {self.mlp!r}, control_dt={self.control_dt})"


def load_policy(path: str | Path, **expect: Any) -> MLPPolicy | GaitPolicy:
    """Load a saved :class:`MLPPolicy` or :class:`GaitPolicy`; ``expect`` as in :meth:`MLPPolicy.load`
    (``obs_dim`` / ``act_dim`` are those of the policy, not of a gait policy's inner MLP)."""
    dims = {k: expect.pop(k) for k in ("obs_dim", "act_dim") if k in expect}
    mlp = MLPPolicy.load(path, **expect)
    policy = GaitPolicy.from_mlp(mlp) if mlp.metadata.get("policy") == "gait" else mlp
    for key, want in dims.items():
        if want is not None and getattr(policy, key) != want:
            raise ValueError(
                f"{path}: expected a policy with {key}={want!r}, found {key}={getattr(policy, key)!r} "
                f"(saved for robot={policy.metadata.get('robot')!r}, role={policy.metadata.get('role')!r})"
            )
    return policy
