"""The outside MARL libraries of docs/clients.md take the env their own documented way: each example
in docs/examples/clients/ runs in a process of its own and reports what it trained.

Marked ``clients``: ``pip install torch==2.13.0 && pip install -e ".[clients]"``, then
``python -m pytest -q -m clients`` (``.ci/run`` does both, last).
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.clients
EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples" / "clients"


def _run(script: str, module: str, tmp_path: Path) -> tuple[str, dict[str, float]]:
    """Run one example in a fresh process (fresh HOME, none of the caller's RAY_* settings); its last
    line and the ``key=value`` numbers in it."""
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (pip install -e '.[clients]')")
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")} | {"HOME": str(tmp_path)}
    out = subprocess.run([sys.executable, str(EXAMPLES / script)], capture_output=True, text=True, timeout=400,
                         cwd=tmp_path, env=env)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    last = out.stdout.strip().splitlines()[-1]
    assert last.endswith(" OK"), out.stdout[-2000:]
    return last, {k: float(v) for k, v in re.findall(r"(\w+)=(-?[\d.]+(?:e[-+]?\d+)?|nan)", last)}


def test_torchrl_checks_the_specs_and_rolls_out_every_chaser_parallel_and_aec(tmp_path):
    last, _ = _run("torchrl_check.py", "torchrl", tmp_path)
    assert "6 env/view checks passed, 60 steps" in last


def test_benchmarl_trains_mappo_on_a_custom_task(tmp_path):
    _, numbers = _run("benchmarl_mappo.py", "benchmarl", tmp_path)
    assert numbers["iterations"] == 3 and numbers["frames"] == 600
    assert {"chaser_return_last", "escapee_return_last"} <= set(numbers)


def test_rllib_trains_ppo_with_one_policy_per_agent(tmp_path):
    _, numbers = _run("rllib_ppo.py", "ray.rllib", tmp_path)
    assert numbers["iterations"] == 2 and numbers["env_steps"] >= 400
    assert {"chaser_0_return_mean", "escapee_0_return_mean"} <= set(numbers)


def test_tianshou_trains_ppo_per_agent_on_padded_observations(tmp_path):
    _, numbers = _run("tianshou_ppo.py", "tianshou", tmp_path)
    assert numbers["epochs"] == 2 and numbers["aec_steps"] >= 800 and numbers["updates"] > 0
    assert {"chaser_0_test_return", "escapee_0_test_return"} <= set(numbers)
