"""Episodes of the batched kinematic game, with every episode's own policies.

:func:`play_batch` is :func:`chase_escape.runtime.rollouts.play` for N (chaser, escapee, seed) at
once over one :class:`chase_escape.envs.batched.BatchedGame`, a :class:`BatchTransition` per step
(what the actor-critics store); :func:`rollout_batch` is :func:`chase_escape.runtime.rollouts.rollout`
for N, ``play_batch`` summed into episodes. ``MLPPolicy`` chasers and learned escapees are
evaluated as one batched forward (a weight set per distinct policy, stacked and broadcast over
the rows that play it; numpy's batched matrix product gives each row the single policy's bits,
whatever else shares the batch), the scripted ``pursuit`` chaser and the ``flee`` and still
escapees as array expressions, a learner's :class:`Batched` policy as one call for all rows, and
any other policy (a user's callable, ``random``...) is called episode by episode with the single
env's arguments. The executors call ``rollout_batch`` for every chunk of tasks on a kinematic
chaser (:attr:`chase_escape.runtime.executors.EpisodeTask.batched`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator, Sequence
from functools import partial
from typing import Any, cast

import numpy as np

from chase_escape.core.records import CHASER, ESCAPEE, BatchTransition, Episode
from chase_escape.envs.batched import BatchedGame, check_batch_actions
from chase_escape.envs.pettingzoo_env import check_action
from chase_escape.policies.actors import Actor, PursuitChaser, escapee_name
from chase_escape.policies.escapees import ESCAPEE_TIMEOUT, FleeEscapee, MLPEscapee, NamedEscapee, StaticEscapee
from chase_escape.policies.mlp import MLPPolicy, mlp_forward
from chase_escape.policies.scripted import pursuit_actions
from chase_escape.robots import KinematicConfig, robot_class
from chase_escape.robots.unicycle import commanded_twist
from chase_escape.runtime.rollouts import check_chaser_fits, escapee_rng, mirrored_action
from chase_escape.runtime.tally import EpisodeTally

#: Distinct MLP weight sets (chasers' and escapees' together) per batch. Every step reads each set
#: once, so a batch trades the per-step game overhead (shared by more episodes in a bigger batch)
#: against weights falling out of cache: with every episode's weights distinct (2x64 networks,
#: 36 KB each), caps of 128 / 256 / 384 / 512 sets ran 3.8-4.9 / 3.5-3.8 / 3.6-3.9 / 5.1 us per
#: episode step on one core (2-core EPYC, 1 MB L2 per core, 32 MB L3; benchmarks/batched_game.py).
#: Episodes sharing weights (a candidate's rollouts, an ensemble's escapees) count once: a CMA-ES
#: population of 256 episodes is one batch (2.4-2.9 us per episode step).
MAX_WEIGHT_SETS = 256
#: Episodes per batch at most, whatever they play
MAX_BATCH = 1024


class _StackedMLP:
    """Per-episode ``MLPPolicy`` s of one architecture as stacked weights: one batched forward.

    Episodes that play the same weights (a CMA-ES candidate's rollouts, the ensemble's escapees
    that every candidate meets, the one chaser of an escape iteration) share one weight set: the
    rows of each distinct policy are laid out side by side (padded to the largest group) against
    one copy of its weights, broadcast, so a step reads each distinct set once. Every row is still
    its own matrix-vector product, bit for bit the single policy's: a row's action never depends
    on which other episodes share its batch (a matrix-matrix product per group would be faster,
    but its rounding depends on the group's size, so results would change with the executor's
    chunking).
    """

    def __init__(self, policies: Sequence[Any]) -> None:
        first = policies[0]
        self.output, self.obs_dim = first.output, first.obs_dim
        index: dict[tuple | None, int] = {}
        distinct: list[Any] = []
        group = np.empty(len(policies), dtype=np.int64)
        for i, p in enumerate(policies):
            key = _weights_key(p)
            if key not in index:
                index[key] = len(distinct)
                distinct.append(p)
            group[i] = index[key]
        self.groups, self.width = len(distinct), int(np.bincount(group).max())
        if self.groups * self.width > 2 * len(policies):  # very uneven groups: padding would cost more
            distinct, group = list(policies), np.arange(len(policies))
            self.groups, self.width = len(policies), 1
        # row i of the batch sits at slot (group[i], its rank within the group) of a (groups, width) grid
        rank = np.zeros(len(policies), dtype=np.int64)
        seen = np.zeros(self.groups, dtype=np.int64)
        for i, g in enumerate(group):
            rank[i], seen[g] = seen[g], seen[g] + 1
        self.slot = group * self.width + rank
        # rows (groups, width, 1, in) against weights (groups, 1, in, out): one matrix-vector product
        # per row with the group's weights broadcast (no width axis when every row is alone)
        lead = (slice(None), None) if self.width > 1 else (slice(None),)
        self.shape = (self.groups, self.width, 1, self.obs_dim) if self.width > 1 else (self.groups, 1, self.obs_dim)
        self.layers = [
            (
                np.stack([p.layers[k][0] for p in distinct])[lead],
                np.stack([p.layers[k][1] for p in distinct])[lead][..., None, :],
            )
            for k in range(len(first.layers))
        ]
        normed = [p.obs_mean is not None for p in distinct]
        self.mean = self.std = None
        if any(normed):
            zeros, ones = np.zeros(self.obs_dim), np.ones(self.obs_dim)
            self.mean = np.stack([zeros if p.obs_mean is None else p.obs_mean for p in distinct])[lead][..., None, :]
            self.std = np.stack([ones if p.obs_std is None else p.obs_std for p in distinct])[lead][..., None, :]
            self.normed = np.array(normed)[lead][..., None, None]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(n, act_dim)`` for observations ``(n, obs_dim)``, row ``i`` by policy ``i``."""
        x = np.zeros((self.groups * self.width, self.obs_dim))
        x[self.slot] = obs
        x = x.reshape(self.shape)
        if self.mean is not None:
            x = np.where(self.normed, (x - self.mean) / self.std, x)
        # the single policy's forward on the stacked layers (its last step is elementwise, so
        # applying it before gathering the rows back changes no bit)
        return mlp_forward(x, self.layers, self.output).reshape(self.groups * self.width, -1)[self.slot]


def _mlp_key(policy: Any) -> tuple | None:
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

    @classmethod
    def whole(cls, n: int, policy: Batched) -> _PolicyGroups:
        """Every row played by one :class:`Batched` policy."""
        groups = cls([], {}, None)
        groups.n, groups.groups = n, [(np.arange(n), policy)]
        return groups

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


def rollout_batch(
    env_kwargs: dict[str, Any],
    chasers: Sequence[Any],
    escapees: Sequence[Any],
    seeds: Sequence[int | None],
    options: Sequence[dict[str, Any] | None] | None = None,
    symmetry_weight: float = 0.0,
    obs_stats: bool = False,
    escapee_timeout: float | None = ESCAPEE_TIMEOUT,
    max_batch: int | None = MAX_BATCH,
    max_weight_sets: int | None = MAX_WEIGHT_SETS,
) -> list[Episode]:
    """Episode ``i``: ``rollout(env(**env_kwargs), chasers[i], escapees[i], seeds[i], options[i], ...)``,
    all stepped together in one :class:`BatchedGame` (see the module docstring for what is equal),
    or in consecutive batches of at most ``max_batch`` episodes and ``max_weight_sets`` distinct
    MLP weight sets (``None`` for both: one batch)."""
    n = len(seeds)
    if not (len(chasers) == len(escapees) == n):
        raise ValueError(f"rollout_batch: expected as many chasers, escapees and seeds, got {len(chasers)}, "
                         f"{len(escapees)}, {n}")  # fmt: skip
    opts = list(options) if options is not None else [None] * n
    out: list[Episode] = []
    for part in _batches(chasers, escapees, max_batch, max_weight_sets):
        out += _rollout_one_batch(env_kwargs, chasers[part], escapees[part], seeds[part], opts[part], symmetry_weight,
                                  obs_stats, escapee_timeout)  # fmt: skip
    return out


def _weights_key(spec: Any) -> tuple | None:
    """What identifies an MLP's weights (equal weights in separate objects count once); ``None``
    for anything that is not a batched MLP."""
    policy: Any = spec.policy if isinstance(spec, NamedEscapee) else spec
    policy = policy.policy if isinstance(policy, MLPEscapee) else policy
    if _mlp_key(policy) is None:
        return None
    normaliser = None if policy.obs_mean is None else (policy.obs_mean.tobytes(), policy.obs_std.tobytes())
    return (_mlp_key(policy), policy.get_params().tobytes(), normaliser)


def _batches(chasers: Sequence[Any], escapees: Sequence[Any], max_batch: int | None,
             max_weight_sets: int | None) -> list[slice]:  # fmt: skip
    """Consecutive slices of the episodes within both limits (each at least one episode)."""
    n = len(chasers)
    if max_batch is None and max_weight_sets is None:
        return [slice(0, n)]
    parts: list[slice] = []
    start = 0
    seen: set[tuple] = set()
    for i in range(n):
        own = {k for k in (_weights_key(chasers[i]), _weights_key(escapees[i])) if k is not None}
        keys = own - seen
        full = (max_batch is not None and i - start >= max_batch) or (
            max_weight_sets is not None and len(seen) + len(keys) > max_weight_sets
        )
        if full and i > start:
            parts.append(slice(start, i))
            start, seen, keys = i, set(), own
        seen |= keys
    parts.append(slice(start, n))
    return parts


class Batched:
    """A policy of the whole batch, for :func:`play_batch`: ``fn(obs)`` maps the observations of
    every episode, ``(N, obs_dim)``, to their normalised actions ``(N, 2)`` (a learner's actor with
    its exploration noise, one forward for all rows)."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], name: str = "batched policy") -> None:
        self.fn, self.name = fn, name

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.fn(obs)


def play_batch(
    game: BatchedGame,
    chasers: Sequence[Any] | Batched,
    escapees: Sequence[Any] | Batched,
    seeds: Sequence[int | None],
    options: Sequence[dict[str, Any] | None] | None = None,
    symmetry_weight: float = 0.0,
    escapee_timeout: float | None = ESCAPEE_TIMEOUT,
    with_state: bool = False,
) -> Iterator[BatchTransition]:
    """Yield the steps of ``len(seeds)`` episodes played side by side in ``game`` (reset here), one
    :class:`BatchTransition` per step until every episode has ended: episode ``i`` is
    :func:`chase_escape.runtime.rollouts.play` of ``chasers[i]``, ``escapees[i]``, ``seeds[i]``.
    ``chasers`` / ``escapees``: one policy per episode (batched where the module docstring says), or
    one :class:`Batched` policy of all rows. The chaser's reward includes the symmetry term."""
    n = len(seeds)
    for role, specs in (("chasers", chasers), ("escapees", escapees)):
        if not isinstance(specs, Batched) and len(specs) != n:
            raise ValueError(f"play_batch: expected as many {role} as seeds ({n}), got {len(specs)}")
    options = list(options) if options is not None else [None] * n
    d_mins = [float((o or {}).get("d_min", game.default_d_min)) for o in options]
    last_info: dict[int, dict[str, Any]] = {}  # for the policies called one episode at a time
    chaser_policy = _chaser_players(game, chasers, seeds, symmetry_weight, last_info)
    escapee_policy = _escapee_players(game, escapees, seeds, escapee_timeout, last_info)
    obs = game.reset(seeds, d_mins)
    last_info.update({i: game.info(i) for i in last_info})
    state = game.state() if with_state else None
    kinematic = cast(KinematicConfig, game.chaser_config)  # unicycle or agile: one command map and mirror maps
    robot = robot_class(game.chaser_config)
    # batched MLPs, built-ins and a Batched learner give actions in [-1, 1]: the env's action check
    # only matters (and only runs) when some policy is called one episode at a time
    check_c, check_e = bool(chaser_policy.fallback), bool(escapee_policy.fallback)
    sym = None
    while game.active.any():
        active = game.active.copy()
        a_c = chaser_policy(obs[CHASER], active, 2)
        a_e = escapee_policy(obs[ESCAPEE], active, 2)
        if check_c:
            a_c = check_batch_actions(CHASER, a_c, active, n, 2)
        if check_e:
            a_e = check_batch_actions(ESCAPEE, a_e, active, n, 2)
        if symmetry_weight:  # the single env's symmetry_penalty on arrays, with the robot's mirror maps
            m = mirrored_action(robot, partial(chaser_policy, active=active, act_dim=2), obs[CHASER])
            (v0, w0), (v1, w1) = commanded_twist(kinematic, a_c), commanded_twist(kinematic, m)
            d0, d1 = v0 - v1, w0 - w1
            sym = symmetry_weight * np.sqrt(d0 * d0 + d1 * d1)
        rewards = game.step(a_c, a_e)
        if sym is not None:
            rewards[CHASER] = rewards[CHASER] - sym
        next_obs = game.observations()
        for i in last_info:
            if active[i]:
                last_info[i] = game.info(i) | {"reward_distance": float(rewards[ESCAPEE][i])}
        terminated, truncated = game.ended()
        terminated, truncated = terminated & active, truncated & active
        next_state = game.state() if with_state else None
        yield BatchTransition({CHASER: obs[CHASER], ESCAPEE: obs[ESCAPEE]}, {CHASER: a_c, ESCAPEE: a_e}, rewards,
                              next_obs, terminated, truncated, active, state, next_state, sym)  # fmt: skip
        obs, state = next_obs, next_state


def _chaser_players(game: BatchedGame, chasers: Sequence[Any] | Batched, seeds: Sequence[int | None],
                    symmetry_weight: float, last_info: dict[int, dict[str, Any]]) -> _PolicyGroups:  # fmt: skip
    """The chasers of a batch: MLPs and ``pursuit`` batched, anything else one episode at a time."""
    if isinstance(chasers, Batched):
        return _PolicyGroups.whole(len(seeds), chasers)
    actors: dict[int, Actor] = {}
    chaser_specs: list[Any] = []
    for i, spec in enumerate(chasers):
        actor = Actor("chaser", spec)
        pol = actor.policy
        check_chaser_fits(actor, game.chaser_config.name, 5, game.dt, symmetry_weight)
        if type(pol) is PursuitChaser:
            chaser_specs.append("pursuit")
        else:
            chaser_specs.append(pol)
            if _mlp_key(pol) is None:  # called per episode: its own copy, as for escapees below
                actors[i] = Actor("chaser", copy.deepcopy(spec))
                seed = seeds[i]
                actors[i].reset(None if seed is None else np.random.default_rng([int(seed), 3]))
                last_info[i] = {}
    return _PolicyGroups(chaser_specs, {"pursuit": pursuit_actions},
                         lambda i, o: check_action(CHASER, actors[i].act(o, last_info[i]), (2,)))  # fmt: skip


def _escapee_players(game: BatchedGame, escapees: Sequence[Any] | Batched, seeds: Sequence[int | None],
                     escapee_timeout: float | None, last_info: dict[int, dict[str, Any]]) -> _PolicyGroups:  # fmt: skip
    """The escapees of a batch: still ones cost nothing, MLPs batched (normalised actions, as
    ``MLPEscapee`` gives them), anything else one episode at a time."""
    if isinstance(escapees, Batched):
        return _PolicyGroups.whole(len(seeds), escapees)
    escapee_specs: list[Any] = []
    e_actors: dict[int, Actor] = {}
    vectorised: dict[str, Any] = {"still": lambda o: np.zeros((len(o), 2))}
    resolved: dict[int, Any] = {}  # an escapee spec shared by many rows is looked up once
    for i, spec in enumerate(escapees):
        policy = (spec.policy if isinstance(spec, NamedEscapee) else spec) if spec is not None else None
        if id(spec) not in resolved:
            resolved[id(spec)] = _built_in_flee(spec, game, escapee_timeout)
        flee = resolved[id(spec)]
        if policy is None or policy == "static" or isinstance(policy, StaticEscapee):
            escapee_specs.append("still")
        elif isinstance(policy, MLPEscapee):
            escapee_specs.append(policy.policy)
        elif flee is not None:  # one array expression for every row that flees alike
            key = f"flee {flee[0].speed!r} {flee[0].gain!r} {flee[0].limits!r}"
            vectorised.setdefault(key, lambda o, f=flee: f[0].act_batch(o) * f[1])
            escapee_specs.append(key)
        else:
            escapee_specs.append(None)
            # its own copy: episodes of a batch run side by side, and one stateful policy object
            # (``random``'s generator, a user's memory) shared by several would mix their states
            e_actors[i] = Actor("escapee", copy.deepcopy(spec), game.escapee_config, escapee_timeout)
            e_actors[i].reset(escapee_rng(seeds[i]))
            last_info[i] = {}
    return _PolicyGroups(escapee_specs, vectorised, lambda i, o: e_actors[i].act(o, last_info[i]))


def _built_in_flee(spec: Any, game: BatchedGame, escapee_timeout: float | None) -> tuple[Any, np.ndarray] | None:
    """``(the policy, its twist-to-action scale)`` where ``spec`` is the built-in ``flee`` escapee
    (not a subclass, whose ``act`` may differ), else ``None``."""
    if spec is None or not isinstance(spec, (str, NamedEscapee, FleeEscapee)):
        return None
    actor = Actor("escapee", spec, game.escapee_config, escapee_timeout)
    inner = actor.policy.policy if isinstance(actor.policy, NamedEscapee) else actor.policy
    return (inner, actor.scale) if type(inner) is FleeEscapee else None


def _rollout_one_batch(env_kwargs, chasers, escapees, seeds, options, symmetry_weight, obs_stats, escapee_timeout):
    n = len(seeds)
    game = BatchedGame(**env_kwargs)
    names = [escapee_name(spec) for spec in escapees]
    tally = EpisodeTally(n, 5 if obs_stats else None)
    for t in play_batch(game, chasers, escapees, seeds, options, symmetry_weight, escapee_timeout):
        rows = slice(None) if t.active.all() else t.active
        tally.add(rows, t.obs[CHASER], t.rewards[CHASER], t.rewards[ESCAPEE], game.distance, game.v,
                  game.heading_error, t.symmetry, game.caught, game.fallen)  # fmt: skip
    return [tally.episode(i, seeds[i], game.escaped[i], f"{game.end_reason[i]} at step {int(game.steps[i])}", names[i])
            for i in range(n)]  # fmt: skip
