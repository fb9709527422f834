"""Kept so that checkpoints pickled before the trainer moved to :mod:`.cmaes_trainer` (and the
stages to :mod:`.stages`) still load: they name their classes by this module's path."""

from .cmaes_trainer import Adversary, CMAESTrainer, TrainState
from .stages import Stage, plan_stages

__all__ = ["Adversary", "CMAESTrainer", "Stage", "TrainState", "plan_stages"]
