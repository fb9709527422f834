"""Memory and start-up of a Laikago env, headless and rendering, against plain PyBullet clients.

Each figure is measured in a fresh process (so nothing is shared or cached between them): the
resident memory added and the wall-clock taken by creating ``--count`` of the thing, per copy.
The plain rows load the same URDF into a bare client, with and without PyBullet's
``URDF_IGNORE_VISUAL_SHAPES``; the env rows are ``ChaseEscapeEnv(chaser="laikago")`` without a
render mode (visual meshes skipped: only rendering draws them) and with ``render_mode="rgb_array"``.
Target: <= 50 MB per headless Laikago env.

    python benchmarks/env_memory.py [--count 4]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CASES = {
    "plain client, URDF with visuals": "plain:0",
    "plain client, URDF_IGNORE_VISUAL_SHAPES": "plain:1",
    "ChaseEscapeEnv headless": "env:None",
    "ChaseEscapeEnv rgb_array": "env:rgb_array",
}

CHILD = r"""
import json, os, sys, time
kind, arg = sys.argv[1].split(":")
count = int(sys.argv[2])
page = os.sysconf("SC_PAGE_SIZE")
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * page
import pybullet as p, pybullet_data
from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.robots.laikago import URDF
keep = []
if kind == "env":  # one throwaway first, so that module-level caches are not charged to the copies
    ChaseEscapeEnv(chaser="laikago").close()
else:
    c = p.connect(p.DIRECT); p.disconnect(c)
before, t0 = rss(), time.perf_counter()
for _ in range(count):
    if kind == "env":
        keep.append(ChaseEscapeEnv(chaser="laikago", render_mode=None if arg == "None" else arg))
    else:
        c = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        flags = p.URDF_IGNORE_VISUAL_SHAPES if arg == "1" else 0
        keep.append(p.loadURDF(URDF, (0, 0, 0.48), flags=flags, physicsClientId=c))
seconds = time.perf_counter() - t0
print(json.dumps({"mb": (rss() - before) / count / 2**20, "ms": 1000 * seconds / count}))
"""


def measure(spec: str, count: int) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", CHILD, spec, str(count)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=4, help="copies created per process")
    args = parser.parse_args()
    rows = {name: measure(spec, args.count) for name, spec in CASES.items()}
    print("| what | MB per copy | ms to create |\n|---|---|---|")
    for name, r in rows.items():
        print(f"| {name} | {r['mb']:.1f} | {r['ms']:.0f} |")
    env, drawn = rows["ChaseEscapeEnv headless"], rows["ChaseEscapeEnv rgb_array"]
    plain = rows["plain client, URDF with visuals"]
    print(f"\nheadless env / plain client with visuals: memory {env['mb'] / plain['mb']:.2f}, "
          f"start-up {env['ms'] / plain['ms']:.2f}; headless / rgb_array env: memory {env['mb'] / drawn['mb']:.2f}; "
          f"target <= 50 MB per headless env: {'met' if env['mb'] <= 50 else 'NOT met'}")  # fmt: skip


if __name__ == "__main__":
    main()
