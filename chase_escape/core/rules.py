"""The episode's end rules (paper Sec. IV "Environments" and the tests of Sec. V), written once over
arrays of episodes: the single env applies them to an episode of one, the batched game to N.
Only comparisons and boolean logic, so a single episode and a batched row decide alike bit for bit.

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

import numpy as np
from numpy.typing import ArrayLike

FELL, CAUGHT, ESCAPED, TIME_LIMIT = "chaser fell", "escapee caught", "escapee escaped", "time limit"


def end_of_step(fell: ArrayLike, caught: ArrayLike, distance: ArrayLike, steps: ArrayLike, *, mode: str,
                end_on_catch: bool, escape_distance: float | None, max_steps: int,
                ) -> tuple[list[str | None], np.ndarray]:  # fmt: skip
    """Why each episode ends at this step (``None``: it goes on) and whether it counts as an escape,
    from this step's ``fell`` (a new fall), ``caught``, ``distance`` and ``steps`` taken (arrays of
    the episodes stepped)."""
    fell_rows, caught_rows = np.asarray(fell, dtype=bool), np.asarray(caught, dtype=bool)
    reasons: list[str | None] = [None] * len(caught_rows)
    if mode == "chase":
        for i in np.flatnonzero(fell_rows):
            reasons[i] = FELL
    if end_on_catch:
        for i in np.flatnonzero(caught_rows):
            reasons[i] = reasons[i] or CAUGHT
    if escape_distance is not None:
        escaped = np.asarray(distance) > escape_distance
        for i in np.flatnonzero(escaped):
            reasons[i] = reasons[i] or ESCAPED
    else:
        escaped = np.zeros(len(caught_rows), dtype=bool)
    for i in np.flatnonzero(np.asarray(steps) >= max_steps):
        if reasons[i] is None:
            reasons[i] = TIME_LIMIT
            escaped[i] = escaped[i] or end_on_catch
    return reasons, escaped


def fall_cost(fall_penalty: float, fall_time_penalty: float, mode: str, max_steps: int, steps, dt: float):
    """What a first fall costs the chaser: ``fall_penalty``, plus in ``chase`` mode
    ``fall_time_penalty`` per second of episode the fall cuts short (not in the paper: both 0)."""
    if fall_time_penalty and mode == "chase":
        return fall_penalty + fall_time_penalty * (max_steps - steps) * dt
    return fall_penalty


__all__ = ["CAUGHT", "ESCAPED", "FELL", "TIME_LIMIT", "end_of_step", "fall_cost"]
