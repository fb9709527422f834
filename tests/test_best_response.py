"""``chase-escape best-response``: fresh escapees trained against each chaser alone, the rate at
which they escape it, row by row into one file that a rerun completes without measuring a row
twice, and the refusals that keep one file to one budget."""

from __future__ import annotations

import json
from pathlib import Path

from chase_escape_baselines.cli import BEST_RESPONSE_BUDGETS, main
from chase_escape_baselines.experiments.best_response import PRESETS

TINY = ["--robot", "agile", "--budget", "smoke", "--set", "escapees=1", "--set", "iterations=2",
        "--set", "test_episodes=4"]  # fmt: skip


def _rows(out) -> dict:
    return json.loads((out / "best_response.json").read_text())["rows"]


def test_each_row_is_measured_once_and_a_rerun_measures_only_the_new_ones(tmp_path):
    assert main(["best-response", "--policy", "pursuit", "--policy", "twin=pursuit", *TINY,
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    rows = _rows(tmp_path)
    for row in rows.values():
        assert row["escape_rate"] == sum(e["not_caught"] for e in row["per_escapee"]) / len(row["per_escapee"])
        assert row["wall_clock_s"] > 0.0
    # every row plays the same seeds: the same chaser gets the same escapees and the same episodes
    assert rows["twin"]["per_escapee"] == rows["pursuit"]["per_escapee"]
    assert rows["twin"]["fall_rate"] == rows["pursuit"]["fall_rate"]
    assert "| twin |" in (tmp_path / "best_response.md").read_text()

    saved = json.loads((tmp_path / "best_response.json").read_text())
    saved["rows"]["pursuit"]["escape_rate"] = -1.0  # a mark a second measurement would overwrite
    (tmp_path / "best_response.json").write_text(json.dumps(saved))
    assert main(["best-response", "--policy", "pursuit", "--policy", "twin=pursuit", "--policy", "third=pursuit",
                 *TINY, "--out", str(tmp_path)]) == 0  # fmt: skip
    rerun = _rows(tmp_path)
    assert rerun["pursuit"]["escape_rate"] == -1.0  # kept, not trained again
    assert rerun["third"]["per_escapee"] == rows["pursuit"]["per_escapee"]
    assert list(rerun) == ["pursuit", "twin", "third"]


def test_a_file_of_another_budget_or_a_relabelled_row_is_refused_in_one_line(tmp_path, capsys):
    assert main(["best-response", "--policy", "pursuit", *TINY, "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["best-response", "--policy", "pursuit", *TINY, "--set", "seed=1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "measured with budget" in err and "'seed': 0" in err and "'seed': 1" in err, err
    other = str(Path(__file__).resolve().parents[1] / "docs" / "results" / "agile_reproduction" / "cone" / "chaser.npz")
    assert main(["best-response", "--policy", f"pursuit={other}", *TINY, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "chaser 'pursuit'" in err and other in err, err
    assert main(["best-response", "--policy", "pursuit", *TINY, "--set", "iterations=0", "--out", str(tmp_path)]) == 2
    assert "iterations: expected an integer >= 1, got 0" in capsys.readouterr().err
    assert list(_rows(tmp_path)) == ["pursuit"]  # the refused runs left the file as it was


def test_the_command_line_offers_every_budget_preset():
    assert BEST_RESPONSE_BUDGETS == tuple(PRESETS)
