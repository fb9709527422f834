"""Env steps/s against a plain PyBullet loop doing the same physics, for 1 and 2 processes, at
``action_repeat`` 1 (the default: the policy at the paper's 500 Hz) and 4 (the ``small`` preset's
125 Hz), from one run.

The plain loop loads the same Laikago URDF with the same joint limits, solver settings and PD
control, and makes the same state reads per simulation step (joint states, base pose, base
velocity) as the env; it just skips everything the env adds (validation, observations, rewards,
infos). Both stand in the reference pose (a fallen robot simulates faster and would flatter the
figure). Rounds are interleaved and the median kept, since the machine is shared. Printed: steps/s
counted in simulation steps, env / plain, and the env's **own work per env step**,
``action_repeat x (1/env - 1/plain)`` in us (target: <= 25 us at ``action_repeat=1``).

    python benchmarks/throughput.py [--steps 4000] [--rounds 5] [--action-repeat 1 --action-repeat 4]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import time

import numpy as np
import pybullet as p

import chase_escape
from chase_escape.robots.laikago import LOWER_LIMITS, MOTOR_JOINTS, REFERENCE_POSE, UPPER_LIMITS, URDF
from chase_escape.robots.world import World


class PlainLoop:
    def __init__(self) -> None:
        self.world = World()
        cid = self.cid = self.world.client
        self.body = p.loadURDF(URDF, (0, 0, 0.48), physicsClientId=cid)
        for k, j in enumerate(MOTOR_JOINTS):
            p.changeDynamics(self.body, j, jointLowerLimit=LOWER_LIMITS[k], jointUpperLimit=UPPER_LIMITS[k],
                             physicsClientId=cid)  # fmt: skip
            p.resetJointState(self.body, j, REFERENCE_POSE[k], physicsClientId=cid)
        p.setJointMotorControlArray(self.body, MOTOR_JOINTS, p.VELOCITY_CONTROL, forces=[0.0] * 12,
                                    physicsClientId=cid)  # fmt: skip
        self.run(200)

    def run(self, steps: int) -> float:
        cid, body = self.cid, self.body
        t0 = time.perf_counter()
        for _ in range(steps):
            js = p.getJointStates(body, MOTOR_JOINTS, physicsClientId=cid)
            q = np.array([s[0] for s in js])
            qdot = np.array([s[1] for s in js])
            p.getBasePositionAndOrientation(body, physicsClientId=cid)
            p.getBaseVelocity(body, physicsClientId=cid)
            tau = 180.0 * (REFERENCE_POSE - q) - 8.0 * qdot
            tau = np.minimum(np.maximum(tau, -100.0, out=tau), 100.0, out=tau)  # the env's clip
            p.setJointMotorControlArray(body, MOTOR_JOINTS, p.TORQUE_CONTROL, forces=tau, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
        return steps / (time.perf_counter() - t0)


class EnvLoop:
    """The env, counting simulation steps: ``action_repeat`` per env step."""

    def __init__(self, action_repeat: int = 1) -> None:
        self.repeat = action_repeat
        self.env = chase_escape.parallel_env(chaser="laikago", scenario="cone", action_repeat=action_repeat)
        self.env.reset(seed=0)
        self.action = {"chaser_0": np.zeros(12), "escapee_0": np.zeros(2)}

    def run(self, steps: int) -> float:
        env, action = self.env, self.action
        t0 = time.perf_counter()
        for _ in range(steps // self.repeat):
            env.step(action)
            if not env.agents:
                env.reset()
        return (steps // self.repeat) * self.repeat / (time.perf_counter() - t0)


def measure(steps: int, rounds: int, action_repeat: int = 1) -> tuple[float, float]:
    plain, env = PlainLoop(), EnvLoop(action_repeat)
    plain_sps, env_sps = [], []
    for _ in range(rounds):
        plain_sps.append(plain.run(steps))
        env_sps.append(env.run(steps))
    return statistics.median(plain_sps), statistics.median(env_sps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--action-repeat", type=int, action="append",
                        help="the env's action_repeat (repeat the option; default 1 and 4); steps/s count "
                             "simulation steps")  # fmt: skip
    parser.add_argument("--processes", type=int, action="append", help="process counts (default 1 and 2)")
    args = parser.parse_args()
    repeats, counts = args.action_repeat or [1, 4], args.processes or [1, 2]
    print(f"{'action_repeat':>13} {'processes':>9} {'plain steps/s':>14} {'env steps/s':>12} {'env/plain':>10} "
          f"{'own work us/env step':>21}")  # fmt: skip
    for repeat in repeats:
        for procs in counts:
            with mp.get_context("spawn").Pool(procs) as pool:
                results = pool.starmap(measure, [(args.steps, args.rounds, repeat)] * procs)
            plain = sum(r[0] for r in results)
            env = sum(r[1] for r in results)
            own = 1e6 * procs * repeat * (1 / env - 1 / plain)
            print(f"{repeat:>13} {procs:>9} {plain:>14.0f} {env:>12.0f} {env / plain:>10.3f} {own:>21.1f}")


if __name__ == "__main__":
    main()
