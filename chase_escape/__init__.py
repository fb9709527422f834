"""chase_escape: adversarial chase-and-escape locomotion (Tang, Tan & Harada) as a PettingZoo env.

>>> import chase_escape
>>> env = chase_escape.parallel_env(chaser="unicycle", scenario="cone")
>>> obs, infos = env.reset(seed=0)
>>> sorted(obs)
['chaser_0', 'escapee_0']
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"

# The public names load their modules on first use (PEP 562), so that importing a pure module such
# as ``chase_escape.rewards`` or ``chase_escape.metrics`` loads no simulator, PettingZoo or Gymnasium.
# No submodule shares a name with a public function (``env``, ``rollout``): the package is a plain
# module, which cloudpickle (RLlib's register_env, spawn-based vectorisers) can pickle by reference.
_LAZY = {
    "CHASER": "records", "ESCAPEE": "records", "Episode": "records", "EpisodeSpec": "records", "Transition": "records",
    "ChaseEscapeEnv": "pettingzoo_env",
    "Policy": "actors", "FunctionPolicy": "actors", "make_chaser": "actors", "register_chaser": "actors",
    "unregister_chaser": "actors", "list_chasers": "actors",
    "EscapeePolicy": "escapees", "list_escapees": "escapees", "make_escapee": "escapees",
    "register_escapee": "escapees", "unregister_escapee": "escapees",
    "Evaluation": "evaluation", "evaluate": "evaluation",
    "GaitPolicy": "policies", "MLPPolicy": "policies", "load_policy": "policies",
    "record_episode": "video", "save_video": "video",
    "DotBotConfig": "robots", "LaikagoConfig": "robots", "UnicycleConfig": "robots", "AgileConfig": "robots",
    "play": "rollouts", "rollout": "rollouts",
    "SCENARIOS": "scenarios", "Circular": "scenarios", "Cone": "scenarios", "Learned": "scenarios",
    "Sine": "scenarios", "StaticZigzag": "scenarios", "Zigzag": "scenarios",
    "ChaserEnv": "wrappers", "EscapeeEnv": "wrappers", "ChaserVectorEnv": "vector",
    "BatchedParallelEnv": "batched",
}  # fmt: skip
_SUBMODULES = ("geometry", "scripted")


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value  # later lookups skip this function
        return value
    raise AttributeError(f"module 'chase_escape' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, eagerly
    from .pettingzoo_env import ChaseEscapeEnv


def parallel_env(**kwargs: Any) -> ChaseEscapeEnv:
    """The PettingZoo ``ParallelEnv``; keywords as :class:`ChaseEscapeEnv`."""
    from .pettingzoo_env import ChaseEscapeEnv

    return ChaseEscapeEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC view, through PettingZoo's own ``parallel_to_aec`` conversion."""
    from pettingzoo.utils.conversions import parallel_to_aec

    from .pettingzoo_env import ChaseEscapeEnv

    return parallel_to_aec(ChaseEscapeEnv(**kwargs))


__all__ = [
    "CHASER",
    "ESCAPEE",
    "SCENARIOS",
    "ChaseEscapeEnv",
    "BatchedParallelEnv",
    "ChaserEnv",
    "ChaserVectorEnv",
    "Circular",
    "AgileConfig",
    "Cone",
    "DotBotConfig",
    "Episode",
    "EpisodeSpec",
    "EscapeeEnv",
    "EscapeePolicy",
    "FunctionPolicy",
    "Policy",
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
    "list_chasers",
    "list_escapees",
    "load_policy",
    "make_chaser",
    "make_escapee",
    "parallel_env",
    "play",
    "record_episode",
    "register_chaser",
    "register_escapee",
    "rollout",
    "save_video",
    "scripted",
    "unregister_chaser",
    "unregister_escapee",
]
