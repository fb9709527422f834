"""Whole episodes of the batched kinematic game, with every episode's own policies.

:func:`rollout_batch` is :func:`chase_escape.rollout.rollout` for N (chaser, escapee, seed) at once
over one :class:`chase_escape.batched.BatchedGame`: ``MLPPolicy`` chasers and learned escapees are
evaluated as one batched forward (a different weight set per row, stacked; numpy's batched matrix
product gives each row the single policy's bits), the scripted ``pursuit`` chaser and still
escapees as array expressions, and any other policy (a user's callable, ``flee``, ``random``...) is
called episode by episode with the single env's arguments. The executors call it for every chunk
of tasks on a kinematic chaser (:attr:`chase_escape.executors.EpisodeTask.batched`).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np

from .batched import BatchedGame, _check_batch_actions
from .escapees import ESCAPEE_TIMEOUT
from .records import CHASER, ESCAPEE, Episode

#: Episodes per batch: the stacked policy weights of 64 episodes (2 MB per 64 x 64 layer) stay in
#: cache; one batch of 256 or 1024 episodes ran 1.3x and 1.6x slower per episode
#: (benchmarks/batched_game.py, docs/benchmarks.md), so longer chunks run as batches of 64.
MAX_BATCH = 64


class _StackedMLP:
    """Per-episode ``MLPPolicy`` s of one architecture as stacked weights: one batched forward."""

    def __init__(self, policies: Sequence[Any]) -> None:
        first = policies[0]
        self.output = first.output
        self.layers = [(np.stack([p.layers[k][0] for p in policies]), np.stack([p.layers[k][1] for p in policies]))
                       for k in range(len(first.layers))]  # fmt: skip
        normed = [p.obs_mean is not None for p in policies]
        self.mean = self.std = None
        if any(normed):
            dim = first.obs_dim
            self.mean = np.stack([p.obs_mean if p.obs_mean is not None else np.zeros(dim) for p in policies])
            self.std = np.stack([p.obs_std if p.obs_std is not None else np.ones(dim) for p in policies])
            self.normed = np.array(normed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(n, act_dim)`` for observations ``(n, obs_dim)``, row ``i`` by policy ``i``."""
        x = np.asarray(obs, dtype=np.float64)
        if self.mean is not None:
            x = np.where(self.normed[:, None], (x - self.mean) / self.std, x)
        x = x[:, None, :]
        for w, b in self.layers[:-1]:
            x = np.tanh(x @ w + b[:, None, :])
        w, b = self.layers[-1]
        x = (x @ w + b[:, None, :])[:, 0, :]
        return np.tanh(x) if self.output == "tanh" else np.clip(x, -1.0, 1.0)


def _mlp_key(policy: Any) -> tuple | None:
    from .policies import MLPPolicy

    if type(policy) is not MLPPolicy:
        return None
    return (policy.obs_dim, policy.act_dim, policy.hidden, policy.output)


class _PolicyGroups:
    """Each episode's policy, batched where it is an ``MLPPolicy`` (grouped by architecture) or a
    vectorised built-in, else called one episode at a time by ``single(i, obs_row)``."""

    def __init__(self, policies: Sequence[Any], vectorised: dict[str, Any], single: Any) -> None:
        self.n = len(policies)
        self.groups: list[tuple[np.ndarray, Any]] = []  # (episode rows, batched function)
        self.fallback: list[int] = []
        by_key: dict[Any, list[int]] = {}
        for i, pol in enumerate(policies):
            key = _mlp_key(pol)
            if key is None and isinstance(pol, str) and pol in vectorised:
                key = ("builtin", pol)
            if key is None:
                self.fallback.append(i)
            else:
                by_key.setdefault(key, []).append(i)
        for key, rows in by_key.items():
            rows_arr = np.array(rows)
            fn = vectorised[key[1]] if key[0] == "builtin" else _StackedMLP([policies[i] for i in rows])
            self.groups.append((rows_arr, fn))
        self.single = single

    def __call__(self, obs: np.ndarray, active: np.ndarray, act_dim: int) -> np.ndarray:
        """Actions for every episode; rows of finished episodes are computed (on their frozen last
        observation, cheaper than gathering the live rows' weights) and ignored by the game."""
        out = np.zeros((self.n, act_dim))
        for rows, fn in self.groups:
            out[rows] = fn(obs[rows])
        for i in self.fallback:
            if active[i]:
                out[i] = self.single(i, obs[i])
        return out


def _pursuit(obs: np.ndarray, gain: float = 2.0) -> np.ndarray:
    """``scripted.pursuit_action`` on a batch."""
    x, y = obs[:, -3].astype(np.float64), obs[:, -2].astype(np.float64)
    turn = np.maximum(-1.0, np.minimum(1.0, gain * np.arctan2(y, x)))
    return np.stack((np.ones(len(obs)), turn), axis=1)


def rollout_batch(
    env_kwargs: dict[str, Any],
    chasers: Sequence[Any],
    escapees: Sequence[Any],
    seeds: Sequence[int],
    options: Sequence[dict[str, Any] | None] | None = None,
    symmetry_weight: float = 0.0,
    obs_stats: bool = False,
    escapee_timeout: float | None = ESCAPEE_TIMEOUT,
    max_batch: int | None = MAX_BATCH,
) -> list[Episode]:
    """Episode ``i``: ``rollout(env(**env_kwargs), chasers[i], escapees[i], seeds[i], options[i], ...)``,
    all stepped together in one :class:`BatchedGame` (see the module docstring for what is equal),
    or in consecutive batches of at most ``max_batch`` episodes (``None``: one batch)."""
    n = len(seeds)
    if max_batch is not None and n > max_batch:
        if not (len(chasers) == len(escapees) == n):
            raise ValueError(f"rollout_batch: expected as many chasers, escapees and seeds, got {len(chasers)}, "
                             f"{len(escapees)}, {n}")  # fmt: skip
        opts = list(options) if options is not None else [None] * n
        out: list[Episode] = []
        for k in range(0, n, max_batch):
            part = slice(k, k + max_batch)
            out += rollout_batch(env_kwargs, chasers[part], escapees[part], seeds[part], opts[part], symmetry_weight,
                                 obs_stats, escapee_timeout, None)  # fmt: skip
        return out
    return _rollout_one_batch(env_kwargs, chasers, escapees, seeds, options, symmetry_weight, obs_stats,
                              escapee_timeout)  # fmt: skip


def _rollout_one_batch(env_kwargs, chasers, escapees, seeds, options, symmetry_weight, obs_stats, escapee_timeout):
    from .actors import Actor, PursuitChaser, escapee_name
    from .env import _check_action
    from .escapees import MLPEscapee, NamedEscapee, StaticEscapee
    from .rollout import escapee_rng

    n = len(seeds)
    if not (len(chasers) == len(escapees) == n):
        raise ValueError(f"rollout_batch: expected as many chasers, escapees and seeds, got {len(chasers)}, "
                         f"{len(escapees)}, {n}")  # fmt: skip
    game = BatchedGame(**env_kwargs)
    limits = game.escapee_config
    options = list(options) if options is not None else [None] * n
    d_mins = [float((o or {}).get("d_min", game.default_d_min)) for o in options]

    # chasers: MLPs and "pursuit" batched, anything else one episode at a time
    actors: dict[int, Actor] = {}
    chaser_specs = []
    for i, spec in enumerate(chasers):
        actor = Actor("chaser", spec)
        pol = actor.policy
        if getattr(pol, "obs_dim", 5) != 5:
            raise ValueError(
                f"chaser policy: expects {pol.obs_dim}-D observations, but the "
                f"{game.chaser_config.name} chaser observes 5-D"
            )
        if symmetry_weight and actor.stateful:
            raise ValueError(f"symmetry_weight={symmetry_weight}: a chaser with episode state ({actor.name}) cannot "
                             "be queried twice per step; use symmetry_weight=0")  # fmt: skip
        if type(pol) is PursuitChaser:
            chaser_specs.append("pursuit")
        else:
            chaser_specs.append(pol)
            if _mlp_key(pol) is None:  # called per episode: its own copy, as for escapees below
                actors[i] = Actor("chaser", copy.deepcopy(spec))
    chaser_policy = _PolicyGroups(chaser_specs, {"pursuit": _pursuit},
                                  lambda i, o: _check_action(CHASER, actors[i].act(o, last_info[i]), (2,)))  # fmt: skip

    # escapees: still ones cost nothing, MLPs batched (normalised actions, as MLPEscapee gives them)
    names, escapee_specs, e_actors = [], [], {}
    for i, spec in enumerate(escapees):
        names.append(escapee_name(spec))
        policy = (spec.policy if isinstance(spec, NamedEscapee) else spec) if spec is not None else None
        if policy is None or policy == "static" or isinstance(policy, StaticEscapee):
            escapee_specs.append("still")
        elif isinstance(policy, MLPEscapee):
            escapee_specs.append(policy.policy)
        else:
            escapee_specs.append(None)
            # its own copy: episodes of a batch run side by side, and one stateful policy object
            # (``random``'s generator, a user's memory) shared by several would mix their states
            e_actors[i] = Actor("escapee", copy.deepcopy(spec), limits, escapee_timeout)
            e_actors[i].reset(escapee_rng(seeds[i]))
    escapee_policy = _PolicyGroups(escapee_specs, {"still": lambda o: np.zeros((len(o), 2))},
                                   lambda i, o: e_actors[i].act(o, last_info[i]))  # fmt: skip
    for i, actor in actors.items():
        actor.reset(None if seeds[i] is None else np.random.default_rng([int(seeds[i]), 3]))

    obs = game.reset(seeds, d_mins)
    last_info = {i: game.info(i) for i in (*e_actors, *actors)}  # for the policies called one by one
    returns_c, returns_e = np.zeros(n), np.zeros(n)
    sums = np.zeros((n, 4))  # distance, speed, |heading error|, symmetry
    first_catch = np.full(n, -1)
    obs_sum = np.zeros((n, 5)) if obs_stats else None
    obs_sq = np.zeros((n, 5)) if obs_stats else None
    kinematic = game.chaser_config  # unicycle or agile: the same command map
    while game.active.any():
        active = game.active.copy()
        o_c = obs[CHASER]
        if obs_stats:
            o64 = o_c.astype(np.float64)
            obs_sum[active] += o64[active]
            obs_sq[active] += (o64 * o64)[active]
        a_c = _check_batch_actions(CHASER, chaser_policy(o_c, active, 2), active, n, 2)
        a_e = _check_batch_actions(ESCAPEE, escapee_policy(obs[ESCAPEE], active, 2), active, n, 2)
        if symmetry_weight:
            mirrored_obs = o_c.copy()
            mirrored_obs[:, 1] = -mirrored_obs[:, 1]
            mirrored_obs[:, 3] = -mirrored_obs[:, 3]
            m = chaser_policy(mirrored_obs, active, 2)
            m[:, 1] = -m[:, 1]
            m = np.minimum(np.maximum(m, -1.0), 1.0)
            d0 = kinematic.max_speed * 0.5 * (a_c[:, 0] + 1.0) - kinematic.max_speed * 0.5 * (m[:, 0] + 1.0)
            d1 = kinematic.max_turn_rate * a_c[:, 1] - kinematic.max_turn_rate * m[:, 1]
            sym = np.sqrt(d0 * d0 + d1 * d1)
        rewards = game.step(a_c, a_e)
        r_c = rewards[CHASER] - symmetry_weight * sym if symmetry_weight else rewards[CHASER]
        returns_c[active] += r_c[active]
        returns_e[active] += rewards[ESCAPEE][active]
        sums[active, 0] += game.distance[active]
        sums[active, 1] += game.v[active]
        sums[active, 2] += np.abs(game.heading_error[active])
        if symmetry_weight:
            sums[active, 3] += -(-symmetry_weight * sym[active])
        new_catch = active & game.caught & (first_catch < 0)
        first_catch[new_catch] = game.steps[new_catch]
        obs = game.observations()
        for i in last_info:
            if active[i]:
                last_info[i] = game.info(i) | {"reward_distance": float(rewards[ESCAPEE][i])}

    episodes = []
    for i in range(n):
        length = int(game.steps[i])
        m = max(length, 1)
        episodes.append(Episode(
            seed=seeds[i], returns={CHASER: float(returns_c[i]), ESCAPEE: float(returns_e[i])}, length=length,
            catches=int(game.catches[i]), first_catch_step=None if first_catch[i] < 0 else int(first_catch[i]),
            fall_step=None if game.fall_step[i] < 0 else int(game.fall_step[i]), escaped=bool(game.escaped[i]),
            end_reason=f"{game.end_reason[i]} at step {length}",
            symmetry_penalty=float(sums[i, 3]), mean_distance=float(sums[i, 0] / m), mean_speed=float(sums[i, 1] / m),
            mean_heading_error=float(sums[i, 2] / m), escapee=names[i],
            obs_stats=(length, obs_sum[i], obs_sq[i]) if obs_stats and length else None,
        ))  # fmt: skip
    return episodes
