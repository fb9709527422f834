"""The end rules written once (chase_escape.core.rules), on hand-built rows: the order of the
reasons, re-placement versus end on catch, escapes and the time limit."""

from __future__ import annotations

import numpy as np
import pytest

from chase_escape.core import rules


def test_the_first_reason_wins_and_escapes_count_beside_it():
    fell = [True, False, False, False, True, False]
    caught = [True, True, False, False, False, False]
    distance = [0.4, 0.4, 3.5, 1.0, 3.5, 1.0]
    steps = [5, 5, 5, 10, 10, 9]
    reasons, escaped = rules.end_of_step(fell, caught, distance, steps, mode="chase", end_on_catch=True,
                                         escape_distance=3.0, max_steps=10)  # fmt: skip
    assert reasons == ["chaser fell", "escapee caught", "escapee escaped", "time limit", "chaser fell", None]
    # not caught by the time limit is an escape where a catch ends the episode; a far fall is one too
    assert escaped.tolist() == [False, False, True, True, True, False]


def test_without_end_on_catch_a_catch_goes_on_and_escape_mode_ignores_falls():
    reasons, escaped = rules.end_of_step([True, False], [True, True], [0.2, 0.2], [3, 10], mode="escape",
                                         end_on_catch=False, escape_distance=None, max_steps=10)  # fmt: skip
    assert reasons == [None, "time limit"] and not escaped.any()


@pytest.mark.parametrize(("mode", "expected"), [("chase", 2.0 + 3.0 * 6 * 0.5), ("escape", 2.0)])
def test_the_fall_cost_charges_the_time_a_fall_cuts_short_in_chase_mode(mode, expected):
    assert rules.fall_cost(2.0, 3.0, mode, 10, 4, 0.5) == expected
    np.testing.assert_array_equal(rules.fall_cost(2.0, 3.0, mode, 10, np.array([4, 4]), 0.5), [expected] * 2)
    assert rules.fall_cost(2.0, 0.0, "chase", 10, 4, 0.5) == 2.0


def test_a_batch_decides_each_row_as_the_single_episode_rule_does():
    import itertools

    grid = list(itertools.product([False, True], [False, True], [0.2, 2.9, 3.0, 3.1, float("nan")], [9, 10, 11]))
    fell, caught, distance, steps = (list(column) for column in zip(*grid))
    for mode, end_on_catch, escape_distance in itertools.product(("chase", "escape"), (False, True), (None, 3.0)):
        kw = {"mode": mode, "end_on_catch": end_on_catch, "escape_distance": escape_distance, "max_steps": 10}
        reasons, escaped = rules.end_of_step(fell, caught, np.array(distance), np.array(steps), **kw)
        assert list(zip(reasons, escaped.tolist())) == [rules.end_reason(*row, **kw) for row in grid]
    assert rules.end_reason(True, True, 3.5, 10, mode="chase", end_on_catch=True, escape_distance=3.0,
                            max_steps=10) == ("chaser fell", True)  # fmt: skip
