"""Escapee policies and the registry that names them.

An escapee policy follows the package's one policy contract (:mod:`chase_escape.policies.actors`):
``reset(rng)`` and ``act(observation, info)``. It may speak in either of two units, declared by
its ``action_units`` attribute:

- ``"twist"`` (the default for escapees, and what every escapee written before the contract
  returns): ``(v, omega)`` in m/s and rad/s, converted once to the env's normalised action with
  the env's own dot-bot limits (and clipped to them);
- ``"normalised"``: the env's action in ``[-1, 1]^2`` directly (learned escapees, ``MLPEscapee``).

``observation`` is the escapee's 3-D observation; ``info`` is the env's info dict, with
world-frame ``chaser_pose`` and ``escapee_pose`` so that scripted escapees can steer.

Names resolve everywhere an escapee is asked for (the single-agent view, training ensembles,
evaluation, the CLI):

- ``register_escapee("name", factory)``, or ``@register_escapee("name")`` on a factory; the factory
  is a callable (``factory(**kwargs) -> policy``) or a ``"module:attr"`` string;
- another installed package's entry points in the group ``chase_escape.escapees``;
- ``"mlp:<path>"``: a learned escapee saved as an ``MLPPolicy`` ``.npz``.

Built-ins: ``static`` (stays still: Algorithm 1's pi_a^0), ``random`` (a random twist held for
``hold_steps``), ``flee`` (runs straight away from the chaser at full speed), ``circle`` (constant
twist), ``sidestep`` (flees, and breaks at right angles to the chaser's heading when it comes
close), ``weave`` (flees on a zigzag).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np

from chase_escape.core.geometry import wrap_angle
from chase_escape.core.records import ESCAPEE_TIMEOUT  # noqa: F401 - re-exported: its home before EpisodeSpec
from chase_escape.core.registry import Registry
from chase_escape.policies.mlp import MLPPolicy
from chase_escape.robots import DotBotConfig

ENTRY_POINT_GROUP = "chase_escape.escapees"


@runtime_checkable
class EscapeePolicy(Protocol):
    def reset(self, rng: np.random.Generator) -> None: ...

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> Any: ...


def register_escapee(name: str, factory: Callable[..., Any] | str | None = None, *, overwrite: bool = False):
    """Register ``factory`` under ``name``; without ``factory``, return a decorator that does.

    Raises:
        ValueError: ``name`` is taken (pass ``overwrite=True`` to replace it) or malformed.
    """
    return ESCAPEES.register(name, factory, overwrite=overwrite)


def unregister_escapee(name: str) -> None:
    """Forget a name registered with :func:`register_escapee` (built-ins stay)."""
    ESCAPEES.unregister(name)


def list_escapees() -> list[str]:
    """Every name ``make_escapee`` accepts (plus ``mlp:<path>``)."""
    return ESCAPEES.names()


def make_escapee(spec: Any, **kwargs: Any) -> EscapeePolicy:
    """An escapee policy from a name, ``"mlp:<path>"``, an ``MLPPolicy`` or a ready policy object."""
    if isinstance(spec, MLPPolicy):
        return MLPEscapee(spec)
    if isinstance(spec, type):  # a class is a factory, as in register_escapee(name, cls)
        return _checked(spec.__name__, spec(**kwargs))
    if not isinstance(spec, str):
        if isinstance(spec, EscapeePolicy):
            return spec
        raise TypeError(f"escapee: expected a registered name, 'mlp:<path>' or a policy, got {spec!r}")
    if spec.startswith("mlp:"):
        return MLPEscapee(MLPPolicy.load(spec[4:], obs_dim=3, act_dim=2), **kwargs)
    return _checked(spec, ESCAPEES.factory(spec, " or 'mlp:<path>'")(**kwargs))


def _checked(name: str, policy: Any) -> EscapeePolicy:
    if isinstance(policy, type) or not isinstance(policy, EscapeePolicy):
        raise TypeError(f"escapee {name!r}: its factory returned {policy!r}, which lacks reset(rng) / act(obs, info)")
    return policy


def action_units(policy: Any) -> str:
    """``"twist"`` or ``"normalised"``: what an escapee's ``act`` returns (module docstring)."""
    units = getattr(policy, "action_units", "twist")
    if units not in ("twist", "normalised"):
        raise ValueError(f"escapee {policy!r}: action_units must be 'twist' or 'normalised', got {units!r}")
    return units


# --- built-ins ---------------------------------------------------------------------------------
class StaticEscapee:
    """Stays where it is placed."""

    action_units = "twist"

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        return 0.0, 0.0


class RandomEscapee:
    """A uniformly random twist within the dot-bot's limits, redrawn every ``hold_steps``."""

    action_units = "twist"

    def __init__(self, hold_steps: int = 250, limits: DotBotConfig = DotBotConfig()) -> None:
        self.hold_steps, self.limits = int(hold_steps), limits

    def reset(self, rng: np.random.Generator) -> None:
        self.rng, self.t, self.twist = rng, 0, (0.0, 0.0)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        if self.t % self.hold_steps == 0:
            c = self.limits
            self.twist = (
                self.rng.uniform(-c.max_speed, c.max_speed),
                self.rng.uniform(-c.max_turn_rate, c.max_turn_rate),
            )
        self.t += 1
        return self.twist


class FleeEscapee:
    """Turns away from the chaser as fast as allowed and runs at ``speed``."""

    action_units = "twist"

    def __init__(self, speed: float = 2.0, gain: float = 4.0, limits: DotBotConfig = DotBotConfig()) -> None:
        self.speed, self.gain, self.limits = speed, gain, limits

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        x, y = float(observation[0]), float(observation[1])  # chaser in the dot-bot's frame
        away = wrap_angle(math.atan2(y, x) + math.pi)  # bearing of the direction away from it
        w = max(-self.limits.max_turn_rate, min(self.limits.max_turn_rate, self.gain * away))
        return self.speed, w

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        """:meth:`act` on every row of ``(N, 3)`` observations, bit for bit: twists ``(N, 2)``."""
        x, y = observations[:, 0].astype(np.float64), observations[:, 1].astype(np.float64)
        # math.atan2 row by row: numpy's vectorised arctan2 (SIMD on AVX-512 CPUs) may differ from
        # libm's in the last bit, and the twist is not rounded to float32 afterwards
        bearing = np.array([math.atan2(b, a) for a, b in zip(x.tolist(), y.tolist())], dtype=np.float64)
        away = wrap_angle(bearing + math.pi)
        w = np.maximum(-self.limits.max_turn_rate, np.minimum(self.limits.max_turn_rate, self.gain * away))
        return np.stack((np.full(len(w), float(self.speed)), w), axis=1)


class CircleEscapee:
    """A constant twist: circles of radius ``speed / turn_rate``."""

    action_units = "twist"

    def __init__(self, speed: float = 2.0, turn_rate: float = 1.0) -> None:
        self.speed, self.turn_rate = speed, turn_rate

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        return self.speed, self.turn_rate


class SidestepEscapee:
    """Flees (as ``flee``) until the chaser is within ``trigger`` m, then runs at right angles to the
    chaser's heading, to the side of it the dot-bot is on: a chaser at speed must turn hard to
    follow, which costs a legged robot (or the agile chaser) speed or a fall."""

    action_units = "twist"

    def __init__(self, speed: float = 2.0, trigger: float = 1.2, gain: float = 4.0,
                 limits: DotBotConfig = DotBotConfig()) -> None:  # fmt: skip
        self.speed, self.trigger, self.gain, self.limits = speed, trigger, gain, limits

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        x, y, heading = (float(v) for v in observation[:3])  # the chaser's pose in the dot-bot's frame
        if math.hypot(x, y) > self.trigger:
            target = math.atan2(y, x) + math.pi  # straight away from it
        else:  # which side of the chaser's line of travel the dot-bot is on (the cross product's sign)
            side = 1.0 if math.cos(heading) * -y - math.sin(heading) * -x >= 0.0 else -1.0
            target = heading + side * math.pi / 2
        w = max(-self.limits.max_turn_rate, min(self.limits.max_turn_rate, self.gain * wrap_angle(target)))
        return self.speed, w


class WeaveEscapee:
    """Flees on a zigzag: the heading away from the chaser plus an offset of ``+-angle`` (rad) that
    switches side every ``period_steps`` calls, so that a pursuer keeps turning."""

    action_units = "twist"

    def __init__(self, speed: float = 2.0, angle: float = math.pi / 3, period_steps: int = 250, gain: float = 4.0,
                 limits: DotBotConfig = DotBotConfig()) -> None:  # fmt: skip
        self.speed, self.angle, self.gain, self.limits = speed, angle, gain, limits
        self.period_steps, self.t = int(period_steps), 0

    def reset(self, rng: np.random.Generator) -> None:
        self.t = 0

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        x, y = float(observation[0]), float(observation[1])
        offset = self.angle if (self.t // self.period_steps) % 2 == 0 else -self.angle
        self.t += 1
        w = self.gain * wrap_angle(math.atan2(y, x) + math.pi + offset)
        return self.speed, max(-self.limits.max_turn_rate, min(self.limits.max_turn_rate, w))


class MLPEscapee:
    """A learned escapee: an ``MLPPolicy`` whose ``[-1, 1]`` outputs are the env's action as they are
    (the env scales them by its own dot-bot limits)."""

    action_units = "normalised"

    def __init__(self, policy: MLPPolicy) -> None:
        if (policy.obs_dim, policy.act_dim) != (3, 2):
            raise ValueError(f"escapee MLP: expected obs_dim 3 and act_dim 2, got {policy.obs_dim}, {policy.act_dim}")
        self.policy = policy

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return self.policy.act(observation)


class NamedEscapee:
    """An escapee policy that keeps the name it was asked for (for reports)."""

    def __init__(self, name: str, policy: Any) -> None:
        self.name, self.policy = name, policy

    @property
    def action_units(self) -> str:
        return action_units(self.policy)

    def reset(self, rng: np.random.Generator) -> None:
        self.policy.reset(rng)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> Any:
        return self.policy.act(observation, info)


#: The package's own escapees: always these names (a plugin cannot shadow them), never timed.
BUILTIN_ESCAPEES: dict[str, Callable[..., Any]] = {
    "static": StaticEscapee,
    "random": RandomEscapee,
    "flee": FleeEscapee,
    "circle": CircleEscapee,
    "sidestep": SidestepEscapee,
    "weave": WeaveEscapee,
}
TRUSTED_ESCAPEES = cast("tuple[type, ...]", (*BUILTIN_ESCAPEES.values(), MLPEscapee))  # the built-ins are classes
ESCAPEES = Registry("escapee", ENTRY_POINT_GROUP, BUILTIN_ESCAPEES)
