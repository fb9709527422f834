"""Named configurations of the CMA-ES trainers, and why each field has its value.

- ``paper``: every number as in the paper (Laikago; days on 2 cores).
- ``small``: Algorithm 1 on the Laikago in about an hour on 2 cores. The paper's MLP at 125 Hz
  (``action_repeat=4``; the PD loop stays at 500 Hz) over 6-s episodes (``max_steps=750``);
  observations normalised by their running mean / std (``obs_norm``, ARS: as many catches with
  fewer falls over two seeds); ``fall_penalty=2`` (without it the chaser settles on lunging at the
  first target and falling) plus ``fall_time_penalty=2`` per second a fall cuts short (against
  escapees faster than the chaser an early fall otherwise beats walking); later generations
  warm-started at ``warm_sigma0=0.03``; population 32 with one rollout per candidate; 150 / 80 / 80
  chase iterations; 4 escapees per generation (2 held out) of 15 iterations each; no symmetry term
  (w3 = 0.0005 makes the population fall at once). Measurements: docs/experiments/laikago_learning_speed.md.
- ``demo``: the README's main job: Algorithm 1 in full (3 generations, learned escapees, held-out
  set) on the unicycle chaser, about 5 minutes on 2 cores.
- ``agile``: the paper's protocol structure (3 generations, K = 8 escapees per generation with 4
  held out: 8 + 8 adversaries) on the agile kinematic chaser (``chase_escape.robots.agile``); the
  fall terms of ``small`` (without them the chaser sprints into turns and tips over: 34 % falls on
  the sine curves against 0 %); generations 2 and 3 with three times generation 1's iterations
  (60 / 150 / 150: with fewer, the adversaries, nearly uncatchable in 4 s, leave the chaser too
  little to learn from). The hand-designed baselines train for the sum of the chase iterations.
  6-17 min per run on 2 cores (``chase-escape reproduce``; docs/experiments/agile_reproduction.md).
- ``smoke``: seconds, for tests.
"""

from __future__ import annotations

import dataclasses

from .config import CMAESConfig

PRESETS: dict[str, CMAESConfig] = {
    "paper": CMAESConfig(),
    "small": CMAESConfig(
        chase_iterations=(150, 80, 80),
        escape_iterations=15,
        escapees_per_generation=4,
        heldout_per_generation=2,
        chaser_popsize=32,
        escapee_popsize=16,
        chase_rollouts=1,
        max_steps=750,
        action_repeat=4,
        obs_norm=True,
        fall_penalty=2.0,
        fall_time_penalty=2.0,
        warm_sigma0=0.03,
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
    "agile": CMAESConfig(
        chaser="agile",
        chase_iterations=(60, 150, 150),
        escape_iterations=20,
        escapees_per_generation=8,
        heldout_per_generation=4,
        chaser_popsize=24,
        escapee_popsize=16,
        chase_rollouts=4,
        max_steps=2000,
        fall_penalty=2.0,
        fall_time_penalty=2.0,
        eval_every=5,
        eval_episodes=20,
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
