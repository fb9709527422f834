"""The one rollout loop every algorithm and evaluation in this package uses.

``play`` is a generator of per-step :class:`Transition` s (what off-policy learners store);
``rollout`` runs one whole episode and returns an :class:`Episode` with per-agent returns and the
Table II metrics. The symmetry term of Eq. 1 is applied here, where the chaser policy is known:
``r_chaser -= w3 ||q(pi(s)) - q(Psi_a(pi(Psi_s(s))))||``, with ``q(.)`` the commanded joint angles
(the same space as the pose term), querying the chaser policy twice per step.

Policies (``chaser=`` / ``escapee=``) follow the one contract of :mod:`chase_escape.policies.actors`
(``reset(rng)``, ``act(obs, info)`` -> the normalised action): an ``MLPPolicy``, any object with
those two methods, a registered name or ``"mlp:<path>"``; a chaser may also be a callable
``obs -> action``, an escapee a twist-speaking policy (``act`` returning ``(v, omega)``), or
``None`` for ``static``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from chase_escape.core.records import CHASER, ESCAPEE, ESCAPEE_TIMEOUT, Episode, EpisodeSpec, Transition
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.actors import Actor, escapee_name
from chase_escape.robots.world import SIM_TIMESTEP
from chase_escape.runtime.tally import EpisodeTally

__all__ = ["ESCAPEE_TIMEOUT", "Actor", "EpisodeSpec", "check_chaser_fits", "escapee_name", "escapee_rng",
           "mirrored_action", "play", "rollout", "symmetry_penalty"]  # fmt: skip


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
    """Yield the transitions of one episode; the chaser's reward includes the symmetry term.
    ``chaser`` may be an :class:`EpisodeSpec` holding the episode (then pass nothing else of it)."""
    if isinstance(chaser, EpisodeSpec):
        spec = _only_spec(chaser, escapee, seed, options, symmetry_weight)
        chaser, escapee, seed, options, symmetry_weight = (spec.chaser, spec.escapee, spec.seed, spec.options,
                                                           spec.symmetry_weight)  # fmt: skip
        if not isinstance(escapee, Actor):
            escapee = Actor("escapee", escapee, env.escapee.config, spec.escapee_timeout)
    actor = chaser if isinstance(chaser, Actor) else Actor("chaser", chaser)
    _check_chaser_fits(actor, env, symmetry_weight)
    e_actor = escapee if isinstance(escapee, Actor) else Actor("escapee", escapee, env.escapee.config)
    obs, infos = env.reset(seed=seed, options=options)
    actor.reset(None if seed is None else np.random.default_rng([int(seed), 3]))
    e_actor.reset(escapee_rng(seed))
    state = env.state() if with_state else None
    while env.agents:
        a_chaser = actor.act(obs[CHASER], infos[CHASER])
        actions = {CHASER: a_chaser, ESCAPEE: e_actor.act(obs[ESCAPEE], infos[ESCAPEE])}
        sym = symmetry_penalty(env, actor.policy, obs[CHASER], a_chaser) if symmetry_weight else 0.0
        next_obs, rewards, terms, truncs, infos = env.step(actions)
        if symmetry_weight:
            rewards[CHASER] -= symmetry_weight * sym
            infos[CHASER]["reward_symmetry"] = -symmetry_weight * sym
        next_state = env.state() if with_state else None
        yield Transition(obs, actions, rewards, next_obs, terms, truncs, infos, state, next_state)
        obs, state = next_obs, next_state


def _only_spec(spec: EpisodeSpec, *others: Any) -> EpisodeSpec:
    if any(o not in (None, 0.0) for o in others):
        raise TypeError("an EpisodeSpec holds the whole episode: pass its escapee, seed, options and symmetry "
                        "weight in the spec, not beside it")  # fmt: skip
    return spec


def _check_chaser_fits(actor: Actor, env: ChaseEscapeEnv, symmetry_weight: float) -> None:
    """Refuse, before the episode starts, a chaser policy made for another robot or control rate."""
    check_chaser_fits(actor, env.chaser_config.name, env.observation_space(CHASER).shape[0], env.dt,
                      symmetry_weight)  # fmt: skip


def check_chaser_fits(actor: Actor, robot: str, obs_dim: int, dt: float, symmetry_weight: float) -> None:
    """The rollouts' one check of a chaser policy against the game it is to play (``robot``'s
    ``obs_dim``-D observations, env steps of ``dt`` s): its observation size, its gait's control
    rate, and no episode state where the symmetry term queries it twice per step."""
    if symmetry_weight and actor.stateful:
        raise ValueError(
            f"symmetry_weight={symmetry_weight}: the symmetry term queries the chaser policy twice per step, "
            f"which a policy with episode state ({actor.name}) does not allow; use symmetry_weight=0"
        )
    want = getattr(actor.policy, "obs_dim", None)
    if want is not None and want != obs_dim:
        saved = getattr(actor.policy, "metadata", {}).get("robot", "?")
        raise ValueError(
            f"chaser policy: expects {want}-D observations (saved for robot {saved!r}), but this env's chaser "
            f"{robot!r} observes {obs_dim}-D; evaluate it with chaser={saved!r}"
        )
    control_dt = getattr(actor.policy, "control_dt", None)
    if control_dt is not None and not math.isclose(control_dt, dt):
        raise ValueError(
            f"chaser policy: its gait runs at control_dt={control_dt} s, but this env steps {dt} s "
            f"(action_repeat={round(dt / SIM_TIMESTEP)}); use action_repeat={round(control_dt / SIM_TIMESTEP)}"
        )


def symmetry_penalty(env: ChaseEscapeEnv, policy: Any, obs: np.ndarray, action: np.ndarray) -> float:
    """``||q(a) - q(Psi_a(pi(Psi_s(s))))||`` (Eq. 1's last term, before its weight w3)."""
    act = policy.act if hasattr(policy, "act") else policy  # a contract policy or a plain callable
    clipped = np.minimum(np.maximum(action, -1.0), 1.0)
    robot = env.chaser
    d = robot.desired_angles(clipped) - robot.desired_angles(mirrored_action(env, act, obs))
    return math.sqrt(d @ d)


def mirrored_action(mirror: Any, act: Callable[[np.ndarray], Any], obs: np.ndarray) -> np.ndarray:
    """``Psi_a(pi(Psi_s(s)))`` clipped to ``[-1, 1]``: the symmetry term's second query of the
    policy ``act``, with ``mirror``'s maps (an env or a robot class: ``mirror_observation`` and
    ``mirror_action``), for one observation or a batch of them."""
    m = mirror.mirror_action(np.asarray(act(mirror.mirror_observation(obs)), dtype=np.float64))
    return np.minimum(np.maximum(m, -1.0), 1.0)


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
    bounds each ``act`` of a user's escapee (see :class:`chase_escape.policies.actors.Actor`). ``chaser``
    may be an :class:`EpisodeSpec`: ``rollout(env, EpisodeSpec(policy, "flee", seed=3))``."""
    if isinstance(chaser, EpisodeSpec):
        spec = _only_spec(chaser, escapee, seed, options, symmetry_weight)
        chaser, escapee, seed, options, symmetry_weight, escapee_timeout = (
            spec.chaser, spec.escapee, spec.seed, spec.options, spec.symmetry_weight, spec.escapee_timeout)  # fmt: skip
    tally = EpisodeTally(1, env.observation_space(CHASER).shape[0] if obs_stats else None)
    traj: dict[str, list] = {"chaser_pose": [], "escapee_pose": [], "distance": []}
    escaped = False
    e_actor = Actor("escapee", escapee, env.escapee.config, escapee_timeout)
    for tr in play(env, chaser, e_actor, seed, options, symmetry_weight):
        info = tr.infos[CHASER]
        tally.add_one(tr.obs[CHASER], tr.rewards[CHASER], tr.rewards[ESCAPEE], info["distance"],
                      info["chaser_speed"], info["heading_error"], -info.get("reward_symmetry", 0.0),
                      info["caught"], info["fell"])  # fmt: skip
        escaped = info["escaped"]
        if record:
            traj["chaser_pose"].append(info["chaser_pose"])
            traj["escapee_pose"].append(info["escapee_pose"])
            traj["distance"].append(info["distance"])
        if on_step is not None:
            on_step(tr)
    trajectory = {k: np.asarray(v) for k, v in traj.items()} if record else None
    return tally.episode(0, seed, escaped, env.end_reason or "", e_actor.name, trajectory)
