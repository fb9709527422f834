"""Named configurations.

- ``paper``: every number as in the paper (Laikago; days on 2 cores).
- ``small``: a Laikago run that learns on a 2-core machine in a few hours: population 32, one
  rollout per candidate, 3000-step episodes (shorter ones were too short to learn from a fall in
  our feasibility runs), 150 / 100 / 100 chaser iterations, 4 escapees per generation (2 held
  out), and no symmetry term: with w3 = 0.0005 the population learned to fall at once (a fall ends
  the style penalties; measured: 100 % falls from iteration 25 on, see docs/results.md).
- ``demo``: the README's main job: Algorithm 1 in full (3 generations, learned escapees, held-out
  set) on the unicycle chaser, about 5 minutes on 2 cores.
- ``smoke``: seconds, for tests.
"""

from __future__ import annotations

import dataclasses

from .config import CMAESConfig

PRESETS: dict[str, CMAESConfig] = {
    "paper": CMAESConfig(),
    "small": CMAESConfig(
        chase_iterations=(150, 100, 100),
        escape_iterations=30,
        escapees_per_generation=4,
        heldout_per_generation=2,
        chaser_popsize=32,
        escapee_popsize=16,
        chase_rollouts=1,
        max_steps=3000,
        symmetry_weight=0.0,
        eval_every=10,
        eval_episodes=10,
    ),
    "demo": CMAESConfig(
        chaser="unicycle",
        chase_iterations=(30, 25, 25),
        escape_iterations=15,
        escapees_per_generation=4,
        heldout_per_generation=2,
        chaser_popsize=24,
        escapee_popsize=16,
        chase_rollouts=2,
        max_steps=2000,
        eval_every=5,
        eval_episodes=10,
    ),
    "smoke": CMAESConfig(
        chaser="unicycle",
        generations=2,
        chase_iterations=(3, 3),
        escape_iterations=2,
        escapees_per_generation=2,
        heldout_per_generation=1,
        chaser_popsize=6,
        escapee_popsize=6,
        chase_rollouts=2,
        max_steps=200,
        eval_every=2,
        eval_episodes=2,
        executor="serial",
    ),
}


def preset(name: str, **overrides) -> CMAESConfig:
    if name not in PRESETS:
        raise ValueError(f"preset: expected one of {sorted(PRESETS)}, got {name!r}")
    return dataclasses.replace(PRESETS[name], **overrides) if overrides else PRESETS[name]
