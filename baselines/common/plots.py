"""The learning curve of paper Fig. 5 (left): the chaser's fitness, mean +- std per iteration,
one colour per generation, with the CMA mean's evaluations as points; escapee stages below."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .run_folder import standard_row


def learning_curve(log: list[dict[str, Any]], path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = [standard_row(r) for r in log]  # rows of older runs plot too
    chase = [r for r in log if r["kind"] == "chase"]
    escape = [r for r in log if r["kind"] == "escape"]
    fig, axes = plt.subplots(2 if escape else 1, 1, figsize=(8, 6 if escape else 4), squeeze=False)
    ax = axes[0, 0]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    x0 = 0
    for g in sorted({r["generation"] for r in chase}):
        rows = [r for r in chase if r["generation"] == g]
        x = x0 + np.arange(1, len(rows) + 1)
        mean = np.array([r["charts/fitness_mean"] for r in rows])
        std = np.array([r["charts/fitness_std"] for r in rows])
        colour = colours[(g - 1) % len(colours)]
        ax.plot(x, mean, color=colour, label=f"generation {g}")
        ax.fill_between(x, mean - std, mean + std, color=colour, alpha=0.25)
        ev = [(xi, r["eval/chaser_return"]) for xi, r in zip(x, rows) if "eval/chaser_return" in r]
        if ev:
            ax.plot(*zip(*ev), "o", color=colour, markersize=4, markeredgecolor="black")
        x0 += len(rows)
    ax.set_xlabel("chaser CMA-ES iteration")
    ax.set_ylabel("chaser return")
    ax.set_title("LearnToChase: population mean +- std (points: CMA mean, evaluated)")
    ax.legend(loc="lower right")
    if escape:
        ax2 = axes[1, 0]
        for g in sorted({r["generation"] for r in escape}):
            rows = [r for r in escape if r["generation"] == g]
            best = np.array([r["escapee_mean"] for r in rows])
            for k in range(best.shape[1]):
                ax2.plot(np.arange(1, len(rows) + 1), best[:, k], color=colours[(g - 1) % len(colours)], alpha=0.7)
        ax2.set_xlabel("escapee CMA-ES iteration")
        ax2.set_ylabel("escapee return (population mean)")
        ax2.set_title("LearnToEscape: one line per escapee, coloured by generation")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def actor_critic_curves(log: list[dict[str, Any]], path: str | Path, window: int = 10) -> Path:
    """Per-episode returns of both agents (moving average over ``window``), as paper Fig. 5 right."""
    import matplotlib.pyplot as plt

    fig = actor_critic_figure(log, window)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def actor_critic_figure(log: list[dict[str, Any]], window: int = 10) -> Any:
    """The figure of :func:`actor_critic_curves`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    x = np.array([r["total_steps"] for r in log])
    agents = (("charts/episodic_return_chaser", "chaser", "tab:blue"),
              ("charts/episodic_return_escapee", "escapee", "tab:orange"))  # fmt: skip
    for key, label, colour in agents:  # one colour per agent: its raw line pale, its moving mean solid
        y = np.array([r[key] for r in log])
        smooth = np.convolve(y, np.ones(window) / window, mode="valid") if len(y) >= window else y
        ax.plot(x, y, color=colour, alpha=0.25)
        ax.plot(x[len(x) - len(smooth) :], smooth, color=colour, label=f"{label} (moving mean of {window})")
    ax.set_xlabel("env steps")
    ax.set_ylabel("episode return")
    ax.set_title("Simultaneous training: both agents' episode returns")
    ax.legend()
    fig.tight_layout()
    return fig
