"""Hand-written controllers used by the demo, the benchmarks and the tests.

They are not learned policies: ``pursuit_action`` steers a unicycle chaser straight at the
escapee and ``stand_action`` holds the Laikago in its reference pose (the rollout API's chaser
policies ``"pursuit"`` and ``"stand"``); ``pursuit`` and ``stand`` map a whole observation dict to
an action dict, for driving a ``ParallelEnv`` by hand.
"""

from __future__ import annotations

import math

import numpy as np

from chase_escape.core.records import CHASER, ESCAPEE


def pursuit_action(chaser_obs: np.ndarray, gain: float = 2.0) -> np.ndarray:
    """Unicycle pure pursuit: full speed, turn command proportional to the target's bearing."""
    x, y = float(chaser_obs[-3]), float(chaser_obs[-2])
    return np.array([1.0, max(-1.0, min(1.0, gain * math.atan2(y, x)))])


def pursuit(observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Unicycle chaser pursues; the escapee idles."""
    return {CHASER: pursuit_action(observations[CHASER]), ESCAPEE: np.zeros(2)}


def stand(observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Laikago holds ``q_ref`` (action 0); the escapee idles."""
    return {CHASER: stand_action(observations[CHASER]), ESCAPEE: np.zeros(2)}


def stand_action(chaser_obs: np.ndarray) -> np.ndarray:
    """Laikago: action 0 holds the reference pose."""
    return np.zeros(12)
