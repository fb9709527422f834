"""The episode's end rules (paper Sec. IV "Environments" and the tests of Sec. V), written once for
one episode (:func:`end_reason`): the single env applies them to its episode, the batched game to
each row where one may apply (:func:`end_of_step`). Only comparisons and boolean logic, so a single
episode and a batched row decide alike bit for bit.

Per step, in this order (the first reason that applies is the episode's):

1. ``"chaser fell"``: the chaser fell this step, in ``chase`` mode;
2. ``"escapee caught"``: caught (distance <= d_min) where a catch ends the episode (the sine and
   unseen tests); elsewhere the escapee is re-placed and the episode goes on;
3. ``"escapee escaped"``: farther than the scenario's escape distance (the escape also counts
   when an earlier reason ended the episode);
4. ``"time limit"``: ``max_steps`` reached; where a catch ends the episode, not being caught in
   time is an escape too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from chase_escape.core.geometry import SCALAR
from chase_escape.core.rewards import chaser_reward, escapee_reward

FELL, CAUGHT, ESCAPED, TIME_LIMIT = "chaser fell", "escapee caught", "escapee escaped", "time limit"


def end_reason(fell: bool, caught: bool, distance: float, steps: int, *, mode: str, end_on_catch: bool,
               escape_distance: float | None, max_steps: int) -> tuple[str | None, bool]:  # fmt: skip
    """Why one episode ends at this step (``None``: it goes on) and whether it counts as an escape,
    from this step's ``fell`` (a new fall), ``caught``, ``distance`` and ``steps`` taken: the rules
    (module docstring), written once, for the single env and for each batched row alike."""
    reason = FELL if fell and mode == "chase" else None
    if caught and end_on_catch:
        reason = reason or CAUGHT
    escaped = escape_distance is not None and distance > escape_distance
    if escaped:
        reason = reason or ESCAPED
    if steps >= max_steps and reason is None:
        reason = TIME_LIMIT
        escaped = escaped or end_on_catch
    return reason, bool(escaped)


def end_of_step(fell: ArrayLike, caught: ArrayLike, distance: ArrayLike, steps: ArrayLike, *, mode: str,
                end_on_catch: bool, escape_distance: float | None, max_steps: int,
                ) -> tuple[list[str | None], np.ndarray]:  # fmt: skip
    """:func:`end_reason` for each of a batch of episodes (arrays of the episodes stepped). Only the
    rows where a rule may apply (a fall, a catch, a distance beyond the escape distance, the time
    limit) are decided; for any other row the rules give ``(None, False)``."""
    fell_rows, caught_rows = np.asarray(fell, dtype=bool), np.asarray(caught, dtype=bool)
    distance_rows, step_rows = np.asarray(distance), np.asarray(steps)
    maybe = fell_rows | caught_rows | (step_rows >= max_steps)
    if escape_distance is not None:
        maybe |= distance_rows > escape_distance
    reasons: list[str | None] = [None] * len(caught_rows)
    escaped = np.zeros(len(caught_rows), dtype=bool)
    for i in np.flatnonzero(maybe):
        reasons[i], escaped[i] = end_reason(bool(fell_rows[i]), bool(caught_rows[i]), float(distance_rows[i]),
                                            int(step_rows[i]), mode=mode, end_on_catch=end_on_catch,
                                            escape_distance=escape_distance, max_steps=max_steps)  # fmt: skip
    return reasons, escaped


def score_step(keywords: Any, d_prev: Any, d: Any, heading_error: Any, d_min: Any, pose_deviation: Any,
               first_fall: Any, steps: Any, dt: float, xp: Any = SCALAR) -> tuple[Any, ...]:  # fmt: skip
    """One step's catch test (``d_t <= d_min``) and both agents' rewards (Eq. 1 with the fall term
    of :func:`fall_cost`; "Learn to Escape"), for the game's ``keywords``
    (:class:`chase_escape.core.keywords.GameKeywords`): ``(caught, chaser reward, its terms,
    escapee reward, its terms)``; the single env's floats (``xp=SCALAR``) or the batched game's
    arrays (``xp=numpy``)."""
    caught = d <= d_min
    cost = fall_cost(keywords.fall_penalty, keywords.fall_time_penalty, keywords.mode, keywords.episode_steps,
                     steps, dt)  # fmt: skip
    r_chaser, chaser_terms = chaser_reward(d_prev, d, heading_error, caught, pose_deviation,
                                           keywords.catch_bonus, keywords.pose_weight, first_fall, cost,
                                           keywords.progress_discount, xp)  # fmt: skip
    r_escapee, escapee_terms = escapee_reward(d_prev, d)
    return caught, r_chaser, chaser_terms, r_escapee, escapee_terms


def fall_cost(fall_penalty: float, fall_time_penalty: float, mode: str, max_steps: int, steps, dt: float):
    """What a first fall costs the chaser: ``fall_penalty``, plus in ``chase`` mode
    ``fall_time_penalty`` per second of episode the fall cuts short (not in the paper: both 0)."""
    if fall_time_penalty and mode == "chase":
        return fall_penalty + fall_time_penalty * (max_steps - steps) * dt
    return fall_penalty


__all__ = ["CAUGHT", "ESCAPED", "FELL", "TIME_LIMIT", "end_of_step", "end_reason", "fall_cost", "score_step"]
