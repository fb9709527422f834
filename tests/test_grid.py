"""The grid search runs one training per point through an executor and tabulates the results."""

from __future__ import annotations

import csv

import pytest

from chase_escape.runtime.executors import ProcessExecutor
from chase_escape_baselines.experiments.grid import grid_points, grid_search

BASE = ["episodes=4", "learning_starts=100", "batch_size=32", "eval_every=4", "eval_episodes=2", "max_steps=50",
        "escapee_learns=false"]  # fmt: skip


def test_grid_points_are_the_product():
    assert grid_points({"a": ["1", "2"], "b": ["x", "y", "z"]})[4] == ["a=2", "b=y"]
    assert len(grid_points({"a": ["1", "2"], "b": ["x", "y", "z"]})) == 6


@pytest.mark.slow
def test_grid_search_through_the_pool(tmp_path):
    grid = {"actor_lr": ["0.01", "0.0001"], "n_critics": ["1", "2"]}
    with ProcessExecutor(workers=2) as pool:
        rows = grid_search("matd3", grid, tmp_path / "g", pool, base=BASE)
    assert len(rows) == 4 and {(r["actor_lr"], r["n_critics"]) for r in rows} == {
        (a, c) for a in grid["actor_lr"] for c in grid["n_critics"]
    }
    returns = [r["eval/chaser_return"] for r in rows]
    assert returns == sorted(returns, reverse=True) and len(set(returns)) > 1  # the settings matter
    with open(tmp_path / "g" / "results.csv") as f:
        assert len(list(csv.DictReader(f))) == 4
    assert (tmp_path / "g" / "results.md").read_text().count("\n") == 6
    with ProcessExecutor(workers=1) as pool:  # finished trials are read back, not trained again
        again = grid_search("matd3", grid, tmp_path / "g", pool, base=BASE)
    assert again == rows


def test_a_new_grid_in_the_same_folder_trains_its_own_trials(tmp_path):
    from chase_escape.runtime.executors import SerialExecutor

    base = [*BASE, "episodes=2"]
    first = grid_search("matd3", {"actor_lr": ["0.01"]}, tmp_path / "g", SerialExecutor(), base=base)
    second = grid_search("matd3", {"actor_lr": ["0.0001"]}, tmp_path / "g", SerialExecutor(), base=base)
    assert [r["actor_lr"] for r in second] == ["0.0001"]
    assert first[0]["run"] != second[0]["run"]
    assert len(list((tmp_path / "g").glob("trial_*"))) == 2
