"""One policy contract for both roles, the chaser registry, and the one adapter to the env.

**The contract.** A policy, of either role, has ``reset(rng)`` (start of an episode; ``rng`` is
derived from the episode's seed) and ``act(observation, info) -> action``, the agent's normalised
action in its ``Box(-1, 1)``. ``MLPPolicy`` and ``GaitPolicy`` follow it as they are. Two older
forms keep working, adapted once here:

- a chaser may be a plain callable ``obs -> action`` (wrapped in :class:`FunctionPolicy`);
- an escapee may speak in twists (``action_units = "twist"``, the default for escapees, see
  :mod:`chase_escape.policies.escapees`): ``(v, omega)`` is converted to the normalised action with the
  *env's* dot-bot limits, once, by :class:`Actor`.

**Names.** ``make_chaser`` resolves ``"stand"``, ``"pursuit"``, ``"mlp:<path>"`` and names
registered with ``register_chaser`` (or an installed package's ``chase_escape.chasers`` entry
point), as ``make_escapee`` does for escapees.

:class:`Actor` is what the rollout loop holds for each agent: the resolved policy, its name, its
units, a check of a twist's type and a time limit for a user's escapee (``SIGALRM``, in the main
thread of a process, where the executors run episodes).
"""

from __future__ import annotations

import math
import numbers
import signal
import threading
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from chase_escape.core.registry import Registry
from chase_escape.policies import scripted
from chase_escape.policies.escapees import ESCAPEE_TIMEOUT, TRUSTED_ESCAPEES, NamedEscapee, action_units, make_escapee
from chase_escape.policies.gaits import load_policy
from chase_escape.robots import DotBotConfig


@runtime_checkable
class Policy(Protocol):
    """The one policy contract (module docstring)."""

    def reset(self, rng: np.random.Generator | None) -> None: ...

    def act(self, observation: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray: ...


class FunctionPolicy:
    """A callable ``obs -> normalised action`` under the contract; a callable object with its own
    ``reset(rng)`` (the pre-contract form of a stateful chaser) keeps it, and counts as stateful."""

    action_units = "normalised"

    def __init__(self, fn: Callable[[np.ndarray], Any], name: str | None = None) -> None:
        self.fn, self.name = fn, name or getattr(fn, "__name__", repr(fn))
        self._reset = getattr(fn, "reset", None) if callable(getattr(fn, "reset", None)) else None
        self.stateful = self._reset is not None

    def reset(self, rng: np.random.Generator | None = None) -> None:
        if self._reset is not None:
            self._reset(rng)

    def act(self, observation: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        return self.fn(observation)

    __call__ = act

    def __repr__(self) -> str:
        return f"FunctionPolicy({self.name})"


class PursuitChaser(FunctionPolicy):
    """Unicycle / agile pure pursuit (:func:`chase_escape.policies.scripted.pursuit_action`)."""

    def __init__(self) -> None:
        super().__init__(scripted.pursuit_action, "pursuit")


class StandChaser(FunctionPolicy):
    """The Laikago holds its reference pose (action 0)."""

    def __init__(self) -> None:
        super().__init__(scripted.stand_action, "stand")


CHASERS = Registry("chaser", "chase_escape.chasers", {"pursuit": PursuitChaser, "stand": StandChaser})


def register_chaser(name: str, factory: Callable[..., Any] | str | None = None, *, overwrite: bool = False):
    """Register a chaser policy factory under ``name`` (as :func:`chase_escape.register_escapee`)."""
    return CHASERS.register(name, factory, overwrite=overwrite)


def unregister_chaser(name: str) -> None:
    CHASERS.unregister(name)


def list_chasers() -> list[str]:
    """Every name ``make_chaser`` accepts (plus ``mlp:<path>``)."""
    return CHASERS.names()


def make_chaser(spec: Any, **kwargs: Any) -> Any:
    """A chaser policy under the contract from a name, ``"mlp:<path>"``, a policy or a callable."""
    if isinstance(spec, str):
        if spec.startswith("mlp:"):
            return load_policy(spec[4:], role="chaser")
        policy = CHASERS.factory(spec, " or 'mlp:<path>'")(**kwargs)
        if not isinstance(policy, Policy):
            raise TypeError(f"chaser {spec!r}: its factory returned {policy!r}, which lacks reset(rng) / "
                            "act(obs, info)")  # fmt: skip
        return policy
    if isinstance(spec, Policy):
        return spec
    if callable(spec):
        return FunctionPolicy(spec)
    raise TypeError(f"chaser policy: expected an MLPPolicy, a policy with reset / act, a callable, a registered name "
                    f"({', '.join(list_chasers())}) or 'mlp:<path>', got {spec!r}")  # fmt: skip


class Actor:
    """One agent's policy as the rollout loop uses it: ``reset(rng)``, ``act(obs, info)`` ->
    the normalised action (float64), with a twist converted by the env's ``limits``."""

    def __init__(self, role: str, spec: Any, limits: DotBotConfig | None = None,
                 timeout: float | None = ESCAPEE_TIMEOUT) -> None:  # fmt: skip
        if role not in ("chaser", "escapee"):
            raise ValueError(f"Actor role: expected 'chaser' or 'escapee', got {role!r}")
        self.role = role
        if role == "chaser":
            self.policy = make_chaser(spec)
            self.name = getattr(self.policy, "name", None) or repr(self.policy)
            self.twist, self.timeout = False, None
            return
        self.name = escapee_name(spec)
        self.policy = make_escapee("static" if spec is None else spec)
        self.twist = action_units(self.policy) == "twist"
        if self.twist:
            limits = limits or DotBotConfig()
            self.scale = np.array([1.0 / limits.max_speed, 1.0 / limits.max_turn_rate])
        if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"escapee timeout: expected a positive number of seconds or None, got {timeout!r}")
        inner = self.policy.policy if isinstance(self.policy, NamedEscapee) else self.policy
        self.timeout = None if isinstance(inner, TRUSTED_ESCAPEES) else timeout

    @property
    def stateful(self) -> bool:
        """Whether the policy keeps episode state (a ``GaitPolicy``'s phase; a user's policy unless
        it says ``stateful = False``), so that it must not be queried twice per step."""
        return bool(getattr(self.policy, "stateful", True))

    def reset(self, rng: np.random.Generator | None) -> None:
        self.policy.reset(rng)

    def act(self, obs: np.ndarray, info: dict[str, Any] | None = None) -> np.ndarray:
        if self.timeout is not None and threading.current_thread() is threading.main_thread():
            out = self._timed_act(obs, info)
        else:
            out = self.policy.act(obs, info)
        if not self.twist:
            return np.asarray(out, dtype=np.float64)
        try:
            v, omega = out
            if not (isinstance(v, numbers.Real) and isinstance(omega, numbers.Real)):
                raise TypeError
        except (TypeError, ValueError):
            raise TypeError(
                f"escapee {self.name!r}: act(observation, info) must return a twist (v, omega) of two real "
                f"numbers (m/s, rad/s), got {out!r}"
            ) from None
        return np.array((v, omega), dtype=np.float64) * self.scale

    def _timed_act(self, obs: np.ndarray, info: dict[str, Any] | None) -> Any:
        def expire(signum: int, frame: Any) -> None:
            raise TimeoutError(f"escapee {self.name!r}: act() did not return within {self.timeout:g} s")

        assert self.timeout is not None  # act() times only a policy with a timeout
        previous = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, self.timeout)
        try:
            return self.policy.act(obs, info)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)


def escapee_name(spec: Any) -> str:
    """The name an episode records for its escapee spec (``None`` is ``static``)."""
    if spec is None:
        return "static"
    return getattr(spec, "name", None) or (spec if isinstance(spec, str) else type(spec).__name__)
