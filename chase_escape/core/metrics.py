"""Aggregate episodes into the paper's figures: fall / catch / escape rates (%), mean distance (m),
chaser speed (m/s) and heading error theta (rad) as in Table II, and mean returns as in Table I.

The three rates classify each episode by what came first (caught before any fall, fell before
any catch, neither) and sum to 100; ``any_fall_rate`` counts every episode with a fall, caught
before it or not, which matters for chasers that catch and then fall."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from chase_escape.core.records import CHASER, ESCAPEE, Episode


def summarize(episodes: Sequence[Episode]) -> dict[str, Any]:
    """Means over episodes; rates in percent; returns also with their standard deviation."""
    if not episodes:
        raise ValueError("summarize: expected at least one episode, got none")
    n = len(episodes)
    outcomes = [e.outcome for e in episodes]
    chaser = np.array([e.returns[CHASER] for e in episodes])
    escapee = np.array([e.returns[ESCAPEE] for e in episodes])
    return {
        "episodes": n,
        "fall_rate": 100.0 * outcomes.count("fall") / n,
        "catch_rate": 100.0 * outcomes.count("catch") / n,
        "escape_rate": 100.0 * outcomes.count("escape") / n,
        "mean_catches": float(np.mean([e.catches for e in episodes])),
        "any_fall_rate": 100.0 * sum(e.fall_step is not None for e in episodes) / n,
        "mean_distance": float(np.mean([e.mean_distance for e in episodes])),
        "mean_speed": float(np.mean([e.mean_speed for e in episodes])),
        "mean_heading_error": float(np.mean([e.mean_heading_error for e in episodes])),
        "chaser_return_mean": float(chaser.mean()),
        "chaser_return_std": float(chaser.std()),
        "escapee_return_mean": float(escapee.mean()),
        "escapee_return_std": float(escapee.std()),
        "mean_length": float(np.mean([e.length for e in episodes])),
    }


def format_summary(summary: dict[str, Any]) -> str:
    """A short human-readable block (what ``chase-escape eval`` prints)."""
    s = summary
    return (
        f"episodes {s['episodes']}: fall {s['fall_rate']:.0f}%  catch {s['catch_rate']:.0f}%  "
        f"escape {s['escape_rate']:.0f}%  catches/episode {s['mean_catches']:.2f}  "
        f"fell at some point {s['any_fall_rate']:.0f}%\n"
        f"distance {s['mean_distance']:.2f} m  speed {s['mean_speed']:.2f} m/s  "
        f"theta {s['mean_heading_error']:.2f} rad  length {s['mean_length']:.0f} steps\n"
        f"chaser return {s['chaser_return_mean']:.3f} +- {s['chaser_return_std']:.3f}  "
        f"escapee return {s['escapee_return_mean']:.3f} +- {s['escapee_return_std']:.3f}"
    )
