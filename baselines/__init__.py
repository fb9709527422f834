"""Trainers for chase_escape: CMA-ES against an adversary ensemble (the paper's Algorithm 1) and
the hand-designed-environment baselines. Needs the ``baselines`` extra (cma, tqdm, matplotlib).

``chase-escape train --algo NAME --preset PRESET --out runs/NAME`` runs one; see ``docs/training.md``.
"""

from __future__ import annotations

from .algorithms import ALGORITHMS, default_config, make_algorithm

__all__ = ["ALGORITHMS", "default_config", "make_algorithm"]
