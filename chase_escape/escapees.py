"""Escapee policies and the registry that names them.

An escapee policy is any object with ``reset(rng)`` and ``act(observation, info) -> (v, omega)``:
the dot-bot's twist in m/s and rad/s (clipped to its limits by the env). ``observation`` is the
escapee's 3-D observation; ``info`` is the env's info dict, with world-frame ``chaser_pose`` and
``escapee_pose`` so that scripted escapees can steer.

Names resolve everywhere an escapee is asked for (the single-agent view, training ensembles,
evaluation, the CLI):

- ``register_escapee("name", factory)``, or ``@register_escapee("name")`` on a factory; the factory
  is a callable (``factory(**kwargs) -> policy``) or a ``"module:attr"`` string;
- another installed package's entry points in the group ``chase_escape.escapees``;
- ``"mlp:<path>"``: a learned escapee saved as an ``MLPPolicy`` ``.npz``.

Built-ins: ``static`` (stays still: Algorithm 1's pi_a^0), ``random`` (a random twist held for
``hold_steps``), ``flee`` (runs straight away from the chaser at full speed), ``circle`` (constant
twist).
"""

from __future__ import annotations

import importlib
import math
import warnings
from collections.abc import Callable
from importlib import metadata
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .geometry import wrap_angle
from .policies import MLPPolicy
from .robots import DotBotConfig

ENTRY_POINT_GROUP = "chase_escape.escapees"
_REGISTRY: dict[str, Callable[..., Any] | str] = {}


@runtime_checkable
class EscapeePolicy(Protocol):
    def reset(self, rng: np.random.Generator) -> None: ...

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]: ...


def register_escapee(name: str, factory: Callable[..., Any] | str | None = None, *, overwrite: bool = False):
    """Register ``factory`` under ``name``; without ``factory``, return a decorator that does.

    Raises:
        ValueError: ``name`` is taken (pass ``overwrite=True`` to replace it) or malformed.
    """
    if not isinstance(name, str) or not name or ":" in name:
        raise ValueError(f"escapee name: expected a non-empty string without ':', got {name!r}")

    def _register(f: Callable[..., Any] | str):
        if name in BUILTIN_ESCAPEES:
            raise ValueError(f"escapee {name!r} is built in; register yours under another name")
        if not overwrite and name in _known():
            raise ValueError(f"escapee {name!r} is already registered; pass overwrite=True to replace it")
        if not (callable(f) or (isinstance(f, str) and ":" in f)):
            raise TypeError(f"escapee {name!r}: expected a callable or a 'module:attr' string, got {f!r}")
        _REGISTRY[name] = f
        return f

    return _register if factory is None else _register(factory)


def unregister_escapee(name: str) -> None:
    """Forget a name registered with :func:`register_escapee` (built-ins stay)."""
    if name in BUILTIN_ESCAPEES:
        raise ValueError(f"escapee {name!r} is built in and cannot be unregistered (rollout's default is 'static')")
    _REGISTRY.pop(name, None)


def list_escapees() -> list[str]:
    """Every name ``make_escapee`` accepts (plus ``mlp:<path>``)."""
    return sorted(_known())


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
    known = _known()
    if spec not in known:
        raise ValueError(f"unknown escapee {spec!r}; known: {sorted(known)} or 'mlp:<path>'")
    factory = known[spec]
    if isinstance(factory, str):
        factory = _load_attr(factory)
    return _checked(spec, factory(**kwargs))


def _checked(name: str, policy: Any) -> EscapeePolicy:
    if isinstance(policy, type) or not isinstance(policy, EscapeePolicy):
        raise TypeError(f"escapee {name!r}: its factory returned {policy!r}, which lacks reset(rng) / act(obs, info)")
    return policy


def _known() -> dict[str, Callable[..., Any] | str]:
    found: dict[str, Callable[..., Any] | str] = {}
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except TypeError:  # Python 3.9's entry_points() takes no group
        eps = metadata.entry_points().get(ENTRY_POINT_GROUP, [])
    for ep in eps:
        if ep.name in BUILTIN_ESCAPEES:
            _warn_once(f"entry point {ep.name} = {ep.value} in {ENTRY_POINT_GROUP!r} reuses a built-in escapee "
                       "name and is ignored; rename it in its package")  # fmt: skip
            continue
        found[ep.name] = ep.value
    found.update(_REGISTRY)
    found.update(BUILTIN_ESCAPEES)
    return found


_WARNED: set[str] = set()


def _warn_once(message: str) -> None:
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(message, stacklevel=3)


def _load_attr(target: str) -> Callable[..., Any]:
    module, _, attr = target.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


# --- built-ins ---------------------------------------------------------------------------------
class StaticEscapee:
    """Stays where it is placed."""

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        return 0.0, 0.0


class RandomEscapee:
    """A uniformly random twist within the dot-bot's limits, redrawn every ``hold_steps``."""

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

    def __init__(self, speed: float = 2.0, gain: float = 4.0, limits: DotBotConfig = DotBotConfig()) -> None:
        self.speed, self.gain, self.limits = speed, gain, limits

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        x, y = float(observation[0]), float(observation[1])  # chaser in the dot-bot's frame
        away = wrap_angle(math.atan2(y, x) + math.pi)  # bearing of the direction away from it
        w = max(-self.limits.max_turn_rate, min(self.limits.max_turn_rate, self.gain * away))
        return self.speed, w


class CircleEscapee:
    """A constant twist: circles of radius ``speed / turn_rate``."""

    def __init__(self, speed: float = 2.0, turn_rate: float = 1.0) -> None:
        self.speed, self.turn_rate = speed, turn_rate

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        return self.speed, self.turn_rate


class MLPEscapee:
    """A learned escapee: an ``MLPPolicy`` whose ``[-1, 1]`` outputs scale to the twist limits."""

    def __init__(self, policy: MLPPolicy, limits: DotBotConfig = DotBotConfig()) -> None:
        if (policy.obs_dim, policy.act_dim) != (3, 2):
            raise ValueError(f"escapee MLP: expected obs_dim 3 and act_dim 2, got {policy.obs_dim}, {policy.act_dim}")
        self.policy, self.limits = policy, limits

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        a = self.policy.act(observation)
        return self.limits.max_speed * float(a[0]), self.limits.max_turn_rate * float(a[1])


class NamedEscapee:
    """An escapee policy that keeps the name it was asked for (for reports)."""

    def __init__(self, name: str, policy: Any) -> None:
        self.name, self.policy = name, policy

    def reset(self, rng: np.random.Generator) -> None:
        self.policy.reset(rng)

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> tuple[float, float]:
        return self.policy.act(observation, info)


#: Seconds an escapee's ``act`` may take before the episode is stopped with an error naming it.
ESCAPEE_TIMEOUT = 10.0

#: The package's own escapees: always these names (a plugin cannot shadow them), never timed.
BUILTIN_ESCAPEES: dict[str, Callable[..., Any]] = {
    "static": StaticEscapee,
    "random": RandomEscapee,
    "flee": FleeEscapee,
    "circle": CircleEscapee,
}
TRUSTED_ESCAPEES = (*BUILTIN_ESCAPEES.values(), MLPEscapee)
