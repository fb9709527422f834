"""TorchRL: wrap chase_escape with ``PettingZooWrapper``, check its specs and roll it out.

Shows that every chaser (``unicycle``, ``agile``, ``laikago``), in both the ``ParallelEnv`` and the
AEC view, goes through TorchRL's own PettingZoo wrapper
(``torchrl.envs.libs.pettingzoo.PettingZooWrapper``): ``check_env_specs`` passes and a 10-step
random rollout runs. The two agents have different observation sizes; the wrapper's default
group map puts each in a group of its own (``chaser``/``escapee`` for the parallel view, named by
agent, ``chaser_0``/``escapee_0``, for the AEC one).

Install::

    pip install torch==2.13.0 && pip install -e ".[clients]"

Tested with torchrl 0.11.1, tensordict 0.11.0, torch 2.13.0 (CPU), pettingzoo 1.28.0.

Wrapper switches used (no workaround needed):

* ``use_mask=True`` for the AEC view (only the acting agent's entries are valid at a step),
  ``False`` for the parallel one;
* ``categorical_actions=False``: the actions are continuous boxes, nothing to make categorical;
* ``done_on_any=False``: the episode ends when all agents are done (they end together anyway).

Run: ``python docs/examples/clients/torchrl_check.py``
"""

from __future__ import annotations

import time

from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

import chase_escape

CHASERS = ("unicycle", "agile", "laikago")


def wrap(chaser: str, parallel: bool, max_steps: int = 20) -> PettingZooWrapper:
    """chase_escape as a TorchRL env: the ParallelEnv (``parallel=True``) or the AEC view."""
    make = chase_escape.parallel_env if parallel else chase_escape.env
    pz = make(chaser=chaser, max_steps=max_steps)
    return PettingZooWrapper(env=pz, use_mask=not parallel, categorical_actions=False, done_on_any=False)


def main(tmp_dir: str | None = None) -> dict:
    """Check specs and roll out 10 steps for every chaser and both views; ``tmp_dir`` is unused
    (nothing is written). Returns the number of checks passed and the steps rolled out."""
    checks, steps = 0, 0
    for chaser in CHASERS:
        for parallel in (True, False):
            env = wrap(chaser, parallel)
            env.set_seed(0)
            check_env_specs(env)
            td = env.rollout(10)
            steps += td.batch_size[0]
            view = "parallel" if parallel else "AEC"
            print(f"  {chaser:8s} {view:8s} groups {dict(env.group_map)} rollout {tuple(td.batch_size)}")
            env.close()
            checks += 1
    return {"checks": checks, "steps": steps}


if __name__ == "__main__":
    t0 = time.perf_counter()
    result = main()
    took = time.perf_counter() - t0
    print(f"torchrl_check: {result['checks']} env/view checks passed, {result['steps']} steps in {took:.1f} s OK")
