"""chase_escape: adversarial chase-and-escape locomotion (Tang, Tan & Harada) as a PettingZoo env.

>>> import chase_escape
>>> env = chase_escape.parallel_env(chaser="unicycle", scenario="cone")
>>> obs, infos = env.reset(seed=0)
>>> sorted(obs)
['chaser_0', 'escapee_0']
"""

from __future__ import annotations

import importlib
import sys
from typing import TYPE_CHECKING, Any

__version__ = "0.2.0"

# The public names load their modules on first use (PEP 562), so that importing a pure module such
# as ``chase_escape.core.rewards`` or ``chase_escape.core.metrics`` loads no simulator, PettingZoo or Gymnasium.
# No submodule shares a name with a public function (``env``, ``rollout``): the package is a plain
# module, which cloudpickle (RLlib's register_env, spawn-based vectorisers) can pickle by reference.
_LAZY = {
    name: module
    for module, names in {
        "core.records": (
            "CHASER",
            "ESCAPEE",
            "Episode",
            "EpisodeSpec",
            "Transition",
        ),
        "envs.pettingzoo_env": ("ChaseEscapeEnv",),
        "policies.actors": (
            "Policy",
            "FunctionPolicy",
            "make_chaser",
            "register_chaser",
            "unregister_chaser",
            "list_chasers",
        ),
        "policies.escapees": (
            "EscapeePolicy",
            "list_escapees",
            "make_escapee",
            "register_escapee",
            "unregister_escapee",
        ),
        "runtime.evaluation": (
            "Evaluation",
            "evaluate",
        ),
        "policies.gaits": (
            "GaitPolicy",
            "load_policy",
        ),
        "policies.mlp": ("MLPPolicy",),
        "runtime.video": (
            "record_episode",
            "save_video",
        ),
        "robots": (
            "DotBotConfig",
            "LaikagoConfig",
            "UnicycleConfig",
            "AgileConfig",
        ),
        "runtime.rollouts": (
            "play",
            "rollout",
        ),
        "core.keywords": ("GameKeywords",),
        "core.scenarios": (
            "SCENARIOS",
            "Circular",
            "Cone",
            "Learned",
            "Sine",
            "StaticZigzag",
            "Zigzag",
        ),
        "single_agent.wrappers": (
            "ChaserEnv",
            "ChaserParallelEnv",
            "EscapeeEnv",
        ),
        "single_agent.vector": ("ChaserVectorEnv",),
        "envs.batched": ("BatchedParallelEnv",),
    }.items()
    for name in names
}
#: the layers (docs/index.md), reachable as attributes: ``chase_escape.core.scenarios``
_SUBPACKAGES = ("core", "envs", "policies", "robots", "runtime", "single_agent")


# The Gymnasium ids (chase_escape/Chaser-v0, chase_escape/Escapee-v0) without loading Gymnasium
# here: registered now when a script has imported it first, else when the views are imported.
if "gymnasium" in sys.modules:
    importlib.import_module(".single_agent.registration", __name__)


def __getattr__(name: str) -> Any:
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value  # later lookups skip this function
        return value
    raise AttributeError(f"module 'chase_escape' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, eagerly
    from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv


def parallel_env(**kwargs: Any) -> ChaseEscapeEnv:
    """The PettingZoo ``ParallelEnv``; keywords as :class:`ChaseEscapeEnv`."""
    from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv

    return ChaseEscapeEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC view, through PettingZoo's own ``parallel_to_aec`` conversion."""
    from pettingzoo.utils.conversions import parallel_to_aec

    from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv

    return parallel_to_aec(ChaseEscapeEnv(**kwargs))


__all__ = [
    "CHASER",
    "ESCAPEE",
    "SCENARIOS",
    "ChaseEscapeEnv",
    "BatchedParallelEnv",
    "ChaserEnv",
    "ChaserParallelEnv",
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
    "GameKeywords",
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
    "unregister_chaser",
    "unregister_escapee",
]
