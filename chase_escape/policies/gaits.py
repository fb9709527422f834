"""Gait policies (PMTG, Iscen, Tan et al. 2018): an MLP modulating a trajectory generator, a
joint-space trot (:class:`TrotGenerator`) or a foot-space trot that steers
(:class:`FootTrotGenerator`), and :func:`load_policy` for either kind of saved policy."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from chase_escape.policies.mlp import MLPPolicy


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
        from chase_escape.robots.laikago import REFERENCE_POSE
        from chase_escape.robots.laikago_kinematics import joint_angles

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
    from chase_escape.robots.laikago import REFERENCE_POSE
    from chase_escape.robots.laikago_kinematics import toe_positions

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
