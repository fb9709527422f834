"""What an episode is summarised from, written once for ``rollout`` and ``rollout_batch``.

:class:`EpisodeTally` keeps, for N episodes, the sums an :class:`~chase_escape.core.records.Episode`
reports (both returns, the Table II means' distance, speed and heading error, the symmetry
penalty), the catch count, the first catch and the first fall, and the chaser's observation sums
(ARS-style normalisation). The batched rollout adds rows of arrays (:meth:`EpisodeTally.add`);
the single env's rollout adds one episode's floats (:meth:`EpisodeTally.add_one`: plain float
sums, with no numpy call per term on its every step), which the summary reads as row 0. Both are
float64 sums of the same terms in the same order, so an episode keeps its bits either way.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from chase_escape.core.records import CHASER, ESCAPEE, Episode

#: the summed columns: both returns, then the means' numerators; add_one's list goes on with the
#: length, the catches, the first catch's step and the first fall's (-1: none yet)
_RETURN_C, _RETURN_E, _DISTANCE, _SPEED, _HEADING, _SYMMETRY, _LENGTH, _CATCHES, _FIRST_CATCH, _FALL = range(10)


class EpisodeTally:
    """Running sums of ``n`` episodes; ``obs_dim``: also sum the chaser's observations."""

    def __init__(self, n: int, obs_dim: int | None = None) -> None:
        self.sums = np.zeros((n, 6))
        self.length = np.zeros(n, dtype=np.int64)
        self.catches = np.zeros(n, dtype=np.int64)
        self.first_catch = np.full(n, -1)
        self.fall = np.full(n, -1)
        self.obs_sum = None if obs_dim is None else np.zeros((n, obs_dim))
        self.obs_sq = None if obs_dim is None else np.zeros((n, obs_dim))
        # add_one's running values for row 0: sums, length, catches, first catch, first fall
        self._one: list[Any] | None = None

    def add(self, rows: Any, obs: np.ndarray, r_chaser: np.ndarray, r_escapee: np.ndarray, distance: np.ndarray,
            speed: np.ndarray, heading_error: np.ndarray, symmetry: np.ndarray | None, caught: np.ndarray,
            fell: np.ndarray) -> None:  # fmt: skip
        """One step of the episodes in ``rows`` (a boolean mask, or ``slice(None)`` for all), from
        arrays over all ``n`` episodes: the chaser observations they acted on, the rewards (the
        chaser's with the symmetry term), the step's distance, chaser speed, heading error,
        weighted symmetry penalty (``None``: no symmetry term), catch and fall (sticky) flags."""
        if self.obs_sum is not None and self.obs_sq is not None:
            o = obs[rows].astype(np.float64)
            self.obs_sum[rows] += o
            self.obs_sq[rows] += o * o
        s = self.sums
        s[rows, _RETURN_C] += r_chaser[rows]
        s[rows, _RETURN_E] += r_escapee[rows]
        s[rows, _DISTANCE] += distance[rows]
        s[rows, _SPEED] += speed[rows]
        s[rows, _HEADING] += np.abs(heading_error[rows])
        if symmetry is not None:
            s[rows, _SYMMETRY] += symmetry[rows]
        self.length[rows] += 1
        caught, fell = caught[rows], fell[rows]
        self.catches[rows] += caught
        length = self.length[rows]
        self.first_catch[rows] = np.where(caught & (self.first_catch[rows] < 0), length, self.first_catch[rows])
        self.fall[rows] = np.where(fell & (self.fall[rows] < 0), length, self.fall[rows])

    def add_one(self, obs: Any, r_chaser: float, r_escapee: float, distance: float, speed: float,
                heading_error: float, symmetry: float, caught: bool, fell: bool) -> None:  # fmt: skip
        """:meth:`add` for a tally of one episode, on its floats."""
        one = self._one
        if one is None:
            one = self._one = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, -1, -1]
        if self.obs_sum is not None and self.obs_sq is not None:
            o = np.asarray(obs, dtype=np.float64)
            self.obs_sum[0] += o
            self.obs_sq[0] += o * o
        one[_RETURN_C] += r_chaser
        one[_RETURN_E] += r_escapee
        one[_DISTANCE] += distance
        one[_SPEED] += speed
        one[_HEADING] += abs(heading_error)
        one[_SYMMETRY] += symmetry
        one[_LENGTH] += 1
        if caught:
            one[_CATCHES] += 1
            if one[_FIRST_CATCH] < 0:
                one[_FIRST_CATCH] = one[_LENGTH]
        if fell and one[_FALL] < 0:
            one[_FALL] = one[_LENGTH]

    def episode(self, i: int, seed: int | None, escaped: bool, end_reason: str, escapee: str,
                trajectory: dict[str, np.ndarray] | None = None) -> Episode:  # fmt: skip
        """Episode ``i`` summarised (its means over its length)."""
        if self._one is not None:  # add_one's values are row 0's
            self.sums[0] = self._one[:_LENGTH]
            self.length[0], self.catches[0], self.first_catch[0], self.fall[0] = self._one[_LENGTH:]
        s, n = self.sums[i], int(self.length[i])
        m = max(n, 1)
        first_catch, fall = int(self.first_catch[i]), int(self.fall[i])
        stats = None
        if self.obs_sum is not None and self.obs_sq is not None and n:
            stats = (n, self.obs_sum[i], self.obs_sq[i])
        return Episode(
            seed=seed, returns={CHASER: float(s[_RETURN_C]), ESCAPEE: float(s[_RETURN_E])}, length=n,
            catches=int(self.catches[i]), first_catch_step=None if first_catch < 0 else first_catch,
            fall_step=None if fall < 0 else fall, escaped=bool(escaped), end_reason=end_reason,
            symmetry_penalty=float(s[_SYMMETRY]), mean_distance=float(s[_DISTANCE] / m),
            mean_speed=float(s[_SPEED] / m), mean_heading_error=float(s[_HEADING] / m), escapee=escapee,
            trajectory=trajectory, obs_stats=stats,
        )  # fmt: skip
