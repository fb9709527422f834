"""The one rollout loop every algorithm and evaluation in this package uses.

``play`` is a generator of per-step :class:`Transition` s (what off-policy learners store);
``rollout`` runs one whole episode and returns an :class:`Episode` with per-agent returns and the
Table II metrics. The symmetry term of Eq. 1 is applied here, where the chaser policy is known:
``r_chaser -= w3 ||q(pi(s)) - q(Psi_a(pi(Psi_s(s))))||``, with ``q(.)`` the commanded joint angles
(the same space as the pose term), querying the chaser policy twice per step.

Policies (``chaser=`` / ``escapee=``): an ``MLPPolicy``; a callable ``obs -> action`` in the env's
``[-1, 1]`` box; for the chaser the names ``"stand"``, ``"pursuit"`` or ``"mlp:<path>"``; for the
escapee anything :func:`chase_escape.make_escapee` takes (a registered name, ``"mlp:<path>"``, an
object with ``reset(rng)`` and ``act(obs, info) -> (v, omega)``), or ``None`` for ``static``.
"""

from __future__ import annotations

import math
import numbers
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from . import scripted
from .env import ChaseEscapeEnv
from .escapees import ESCAPEE_TIMEOUT, TRUSTED_ESCAPEES, NamedEscapee, make_escapee
from .policies import load_policy
from .records import CHASER, ESCAPEE, Episode, Transition
from .robots import DotBotConfig
from .world import SIM_TIMESTEP


class ChaserActor:
    """A chaser policy spec (see the module docstring) as ``act(obs) -> action``."""

    def __init__(self, spec: Any) -> None:
        if isinstance(spec, str) and spec.startswith("mlp:"):
            spec = load_policy(spec[4:], role="chaser")
        if spec == "stand":
            spec = scripted.stand_action
        elif spec == "pursuit":
            spec = scripted.pursuit_action
        if not callable(spec):
            raise TypeError(
                f"chaser policy: expected an MLPPolicy, a callable, 'stand', 'pursuit' or 'mlp:<path>', got {spec!r}"
            )
        self.policy: Callable[[np.ndarray], np.ndarray] = spec
        self.name = repr(spec)

    @property
    def stateful(self) -> bool:
        """Whether the policy keeps episode state (it has ``reset()``, e.g. a :class:`GaitPolicy`)."""
        return callable(getattr(self.policy, "reset", None))

    def reset(self, rng: np.random.Generator | None = None) -> None:
        if self.stateful:
            self.policy.reset(rng)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(self.policy(obs), dtype=np.float64)


class EscapeeActor:
    """Adapts an escapee policy's twist ``(v, omega)`` to the env's normalised action.

    What ``act`` returns is checked (two real numbers; anything else is a ``TypeError`` that names
    the escapee), and an ``act`` of a user's policy that runs longer than ``timeout`` seconds is
    stopped with a ``TimeoutError`` naming it (``SIGALRM``, in the main thread of a process, which
    is where the executors run episodes; ``None`` turns it off). The built-in escapees are trusted
    and not timed.
    """

    def __init__(self, spec: Any, limits: DotBotConfig, timeout: float | None = ESCAPEE_TIMEOUT) -> None:
        self.name = escapee_name(spec)
        self.policy = make_escapee("static" if spec is None else spec)
        self.scale = np.array([1.0 / limits.max_speed, 1.0 / limits.max_turn_rate])
        if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"escapee timeout: expected a positive number of seconds or None, got {timeout!r}")
        inner = self.policy.policy if isinstance(self.policy, NamedEscapee) else self.policy
        self.timeout = None if isinstance(inner, TRUSTED_ESCAPEES) else timeout

    def reset(self, rng: np.random.Generator) -> None:
        self.policy.reset(rng)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if self.timeout is not None and threading.current_thread() is threading.main_thread():
            out = self._timed_act(obs, info)
        else:
            out = self.policy.act(obs, info)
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

    def _timed_act(self, obs: np.ndarray, info: dict[str, Any]) -> Any:
        def expire(signum: int, frame: Any) -> None:
            raise TimeoutError(f"escapee {self.name!r}: act() did not return within {self.timeout:g} s")

        previous = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, self.timeout)
        try:
            return self.policy.act(obs, info)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)


def escapee_name(spec: Any) -> str:
    """The name an episode records for its escapee spec."""
    return getattr(spec, "name", None) or (spec if isinstance(spec, str) else type(spec).__name__)


def escapee_rng(seed: int | None) -> np.random.Generator:
    """The escapee policy's generator for an episode, derived from (not equal to) the env seed."""
    return np.random.default_rng(None if seed is None else [int(seed), 1])


def play(
    env: ChaseEscapeEnv,
    chaser: Any,
    escapee: Any = None,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    symmetry_weight: float = 0.0,
    with_state: bool = False,
) -> Iterator[Transition]:
    """Yield the transitions of one episode; the chaser's reward includes the symmetry term."""
    actor = chaser if isinstance(chaser, ChaserActor) else ChaserActor(chaser)
    _check_chaser_fits(actor, env, symmetry_weight)
    e_actor = escapee if isinstance(escapee, EscapeeActor) else EscapeeActor(escapee, env.escapee.config)
    obs, infos = env.reset(seed=seed, options=options)
    actor.reset(None if seed is None else np.random.default_rng([int(seed), 3]))
    e_actor.reset(escapee_rng(seed))
    state = env.state() if with_state else None
    while env.agents:
        a_chaser = actor.act(obs[CHASER])
        actions = {CHASER: a_chaser, ESCAPEE: e_actor.act(obs[ESCAPEE], infos[ESCAPEE])}
        sym = symmetry_penalty(env, actor.policy, obs[CHASER], a_chaser) if symmetry_weight else 0.0
        next_obs, rewards, terms, truncs, infos = env.step(actions)
        if symmetry_weight:
            rewards[CHASER] -= symmetry_weight * sym
            infos[CHASER]["reward_symmetry"] = -symmetry_weight * sym
        next_state = env.state() if with_state else None
        yield Transition(obs, actions, rewards, next_obs, terms, truncs, infos, state, next_state)
        obs, state = next_obs, next_state


def _check_chaser_fits(actor: ChaserActor, env: ChaseEscapeEnv, symmetry_weight: float) -> None:
    """Refuse, before the episode starts, a chaser policy made for another robot or control rate."""
    if symmetry_weight and actor.stateful:
        raise ValueError(
            f"symmetry_weight={symmetry_weight}: the symmetry term queries the chaser policy twice per step, "
            f"which a policy with episode state ({actor.name}) does not allow; use symmetry_weight=0"
        )
    want, got = getattr(actor.policy, "obs_dim", None), env.observation_space(CHASER).shape[0]
    if want is not None and want != got:
        saved = getattr(actor.policy, "metadata", {}).get("robot", "?")
        raise ValueError(
            f"chaser policy: expects {want}-D observations (saved for robot {saved!r}), but this env's chaser "
            f"{env.chaser_config.name!r} observes {got}-D; evaluate it with chaser={saved!r}"
        )
    control_dt = getattr(actor.policy, "control_dt", None)
    if control_dt is not None and not math.isclose(control_dt, env.dt):
        raise ValueError(
            f"chaser policy: its gait runs at control_dt={control_dt} s, but this env steps {env.dt} s "
            f"(action_repeat={env.action_repeat}); use action_repeat={round(control_dt / SIM_TIMESTEP)}"
        )


def symmetry_penalty(env: ChaseEscapeEnv, policy: Callable, obs: np.ndarray, action: np.ndarray) -> float:
    """``||q(a) - q(Psi_a(pi(Psi_s(s))))||`` (Eq. 1's last term, before its weight w3)."""
    mirrored = env.mirror_action(np.asarray(policy(env.mirror_observation(obs)), dtype=np.float64))
    clipped = np.minimum(np.maximum(action, -1.0), 1.0)
    robot = env.chaser
    d = robot.desired_angles(clipped) - robot.desired_angles(np.minimum(np.maximum(mirrored, -1.0), 1.0))
    return math.sqrt(d @ d)


def rollout(
    env: ChaseEscapeEnv,
    chaser: Any,
    escapee: Any = None,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    symmetry_weight: float = 0.0,
    record: bool = False,
    on_step: Callable[[Transition], Any] | None = None,
    obs_stats: bool = False,
    escapee_timeout: float | None = ESCAPEE_TIMEOUT,
) -> Episode:
    """Run one episode and summarise it; ``on_step`` sees every transition, ``record`` keeps poses,
    ``obs_stats`` sums the chaser's observations (for ARS-style normalisation), ``escapee_timeout``
    bounds each ``act`` of a user's escapee (see :class:`EscapeeActor`)."""
    returns = {CHASER: 0.0, ESCAPEE: 0.0}
    n = catches = 0
    first_catch = fall = None
    sums = [0.0, 0.0, 0.0, 0.0]  # distance, speed, |heading error|, symmetry
    traj: dict[str, list] = {"chaser_pose": [], "escapee_pose": [], "distance": []}
    escaped = False
    e_actor = EscapeeActor(escapee, env.escapee.config, escapee_timeout)
    obs_sum = obs_sq = None
    for tr in play(env, chaser, e_actor, seed, options, symmetry_weight):
        if obs_stats:  # the observations the policy acted on
            o = np.asarray(tr.obs[CHASER], dtype=np.float64)
            obs_sum, obs_sq = (o.copy(), o * o) if obs_sum is None else (obs_sum + o, obs_sq + o * o)
        n += 1
        info = tr.infos[CHASER]
        returns[CHASER] += tr.rewards[CHASER]
        returns[ESCAPEE] += tr.rewards[ESCAPEE]
        sums[0] += info["distance"]
        sums[1] += info["chaser_speed"]
        sums[2] += abs(info["heading_error"])
        sums[3] += -info.get("reward_symmetry", 0.0)
        if info["caught"]:
            catches += 1
            first_catch = n if first_catch is None else first_catch
        if info["fell"] and fall is None:
            fall = n
        escaped = info["escaped"]
        if record:
            traj["chaser_pose"].append(info["chaser_pose"])
            traj["escapee_pose"].append(info["escapee_pose"])
            traj["distance"].append(info["distance"])
        if on_step is not None:
            on_step(tr)
    m = max(n, 1)
    return Episode(
        seed=seed,
        returns=returns,
        length=n,
        catches=catches,
        first_catch_step=first_catch,
        fall_step=fall,
        escaped=escaped,
        end_reason=env.end_reason or "",
        symmetry_penalty=sums[3],
        mean_distance=sums[0] / m,
        mean_speed=sums[1] / m,
        mean_heading_error=sums[2] / m,
        escapee=e_actor.name,
        trajectory={k: np.asarray(v) for k, v in traj.items()} if record else None,
        obs_stats=(n, obs_sum, obs_sq) if obs_stats and n else None,
    )
