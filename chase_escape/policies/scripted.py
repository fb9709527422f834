"""Hand-written controllers used by the demo, the benchmarks and the tests.

They are not learned policies: ``pursuit_action`` steers a unicycle chaser straight at the
escapee and ``stand_action`` holds the Laikago in its reference pose (the rollout API's chaser
policies ``"pursuit"`` and ``"stand"``); ``pursuit`` and ``stand`` map a whole observation dict to
an action dict, for driving a ``ParallelEnv`` by hand.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from chase_escape.core.geometry import SCALAR
from chase_escape.core.records import CHASER, ESCAPEE


def pursuit_turn(x: Any, y: Any, gain: float = 2.0, xp: Any = SCALAR) -> Any:
    """Pure pursuit's turn command: ``gain`` x the bearing of the target at ``(x, y)`` in the
    chaser's frame, clipped to ``[-1, 1]``; on floats (``xp=SCALAR``) or arrays (``xp=numpy``)."""
    return xp.maximum(-1.0, xp.minimum(1.0, gain * xp.arctan2(y, x)))


def pursuit_action(chaser_obs: np.ndarray, gain: float = 2.0) -> np.ndarray:
    """Unicycle pure pursuit: full speed, turn command proportional to the target's bearing."""
    return np.array([1.0, pursuit_turn(float(chaser_obs[-3]), float(chaser_obs[-2]), gain)])


def pursuit_actions(chaser_obs: np.ndarray, gain: float = 2.0) -> np.ndarray:
    """:func:`pursuit_action` for a batch of observations ``(n, obs_dim)`` (the batched game)."""
    x, y = chaser_obs[:, -3].astype(np.float64), chaser_obs[:, -2].astype(np.float64)
    return np.stack((np.ones(len(chaser_obs)), pursuit_turn(x, y, gain, np)), axis=1)


def pursuit(observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Unicycle chaser pursues; the escapee idles."""
    return {CHASER: pursuit_action(observations[CHASER]), ESCAPEE: np.zeros(2)}


def stand(observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Laikago holds ``q_ref`` (action 0); the escapee idles."""
    return {CHASER: stand_action(observations[CHASER]), ESCAPEE: np.zeros(2)}


def stand_action(chaser_obs: np.ndarray) -> np.ndarray:
    """Laikago: action 0 holds the reference pose."""
    return np.zeros(12)
