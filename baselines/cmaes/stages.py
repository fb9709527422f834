"""Which stages each ``cmaes-*`` algorithm runs (paper Algorithm 1 and the baselines of Sec. V).

- ``cmaes-adversarial``: for generation g = 1..N: LearnToChase (generation 1 against the static
  zigzag escapee pi_a^0, later ones in the ``learned`` scenario against the ensemble), then, for
  g < N, LearnToEscape. The paper's 16 adversaries (8 + 8) are N - 1 = 2 escape stages of K = 8,
  so no escape stage follows the last chase stage.
- ``cmaes-single``: the same stages; each chase stage plays only the newest trained adversary.
- ``cmaes-cone`` / ``cmaes-circular`` / ``cmaes-zigzag``: the hand-designed environments, one
  chase stage of sum(N_p) iterations against a still target in that scenario (equal chaser
  budgets with Algorithm 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Stage:
    kind: str  # "chase" or "escape"
    generation: int
    iterations: int
    scenario: str


def plan_stages(algo: str, cfg: Any) -> list[Stage]:
    """The stages of ``algo`` (module docstring) for a :class:`~.config.CMAESConfig`."""
    n = cfg.generations
    if algo in ("cmaes-adversarial", "cmaes-single"):
        stages = []
        for g in range(1, n + 1):
            stages.append(Stage("chase", g, cfg.chase_iterations[g - 1], "static_zigzag" if g == 1 else "learned"))
            if g < n:
                stages.append(Stage("escape", g, cfg.escape_iterations, "learned"))
        return stages
    scenario = algo.removeprefix("cmaes-")
    return [Stage("chase", 1, sum(cfg.chase_iterations[:n]), scenario)]
