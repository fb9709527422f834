"""Register your own escapee and use it by name (run: python docs/examples/custom_escapee.py)."""

from __future__ import annotations

import math

import numpy as np

import chase_escape
from chase_escape.runtime.executors import ProcessExecutor


@chase_escape.register_escapee("juke")
class Juke:
    """Waits until the chaser is within ``trigger`` m, then dashes sideways at full speed."""

    def __init__(self, trigger: float = 1.5) -> None:
        self.trigger = trigger

    def reset(self, rng: np.random.Generator) -> None:
        self.side = rng.choice([-1.0, 1.0])

    def act(self, observation: np.ndarray, info: dict) -> tuple[float, float]:
        x, y, _ = observation  # the chaser in this dot-bot's frame
        if math.hypot(x, y) > self.trigger:
            return 0.0, 0.0
        # turn to put the chaser at +-90 deg, then run
        bearing = math.atan2(y, x)
        turn = chase_escape.core.geometry.wrap_angle(bearing - self.side * math.pi / 2 + math.pi)
        return 2.0, max(-2.0, min(2.0, 4.0 * turn))


def main() -> None:
    # 1. The single-agent Gymnasium view, against an ensemble drawn per episode.
    env = chase_escape.ChaserEnv(escapee=["juke", "flee", "static"], chaser="unicycle")
    obs, info = env.reset(seed=0)
    print("ChaserEnv drew:", info["escapee"])
    env.close()

    # 2. Evaluation through the local process pool (pool workers resolve nothing by name:
    #    the escapee is resolved here and shipped to them).
    with ProcessExecutor(workers=2) as pool:
        result = chase_escape.evaluate(
            {"chaser": "unicycle", "scenario": "learned"}, "pursuit", "juke", episodes=8, executor=pool
        )
    print(result)


if __name__ == "__main__":
    main()
