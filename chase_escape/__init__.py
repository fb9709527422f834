"""chase_escape: adversarial chase-and-escape locomotion (Tang, Tan & Harada) as a PettingZoo env.

>>> import chase_escape
>>> env = chase_escape.parallel_env(chaser="unicycle", scenario="cone")
>>> obs, infos = env.reset(seed=0)
>>> sorted(obs)
['chaser_0', 'escapee_0']
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec

from . import geometry, scripted
from .env import CHASER, ESCAPEE, ChaseEscapeEnv
from .escapees import EscapeePolicy, list_escapees, make_escapee, register_escapee, unregister_escapee
from .evaluation import Evaluation, evaluate
from .policies import GaitPolicy, MLPPolicy, load_policy
from .render import record_episode, save_video
from .robots import DotBotConfig, LaikagoConfig, UnicycleConfig
from .rollout import Episode, Transition, play, rollout
from .scenarios import SCENARIOS, Circular, Cone, Learned, Sine, StaticZigzag, Zigzag
from .wrappers import ChaserEnv, EscapeeEnv

__version__ = "0.1.0"


def parallel_env(**kwargs: Any) -> ChaseEscapeEnv:
    """The PettingZoo ``ParallelEnv``; keywords as :class:`ChaseEscapeEnv`."""
    return ChaseEscapeEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC view, through PettingZoo's own ``parallel_to_aec`` conversion."""
    return parallel_to_aec(ChaseEscapeEnv(**kwargs))


__all__ = [
    "CHASER",
    "ESCAPEE",
    "SCENARIOS",
    "ChaseEscapeEnv",
    "ChaserEnv",
    "Circular",
    "Cone",
    "DotBotConfig",
    "Episode",
    "EscapeeEnv",
    "EscapeePolicy",
    "Evaluation",
    "LaikagoConfig",
    "Learned",
    "GaitPolicy",
    "MLPPolicy",
    "Sine",
    "StaticZigzag",
    "Transition",
    "UnicycleConfig",
    "Zigzag",
    "env",
    "evaluate",
    "geometry",
    "list_escapees",
    "load_policy",
    "make_escapee",
    "parallel_env",
    "play",
    "record_episode",
    "register_escapee",
    "rollout",
    "save_video",
    "scripted",
    "unregister_escapee",
]
