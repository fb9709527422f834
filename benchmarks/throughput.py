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

A third loop, ``inlined``, is a yardstick for that target: the plain loop plus, written inline
with no function calls of the package, what a PettingZoo step of this env cannot leave out (both
actions checked, desired angles, the observation built and clipped, distance, heading, fall test,
the Eq. 1 terms, the five dicts). Its own work is what the same work costs in place, after each
``stepSimulation``, with no structure around it.

``--cpu-time`` counts each process's CPU time instead of wall-clock, which leaves out the time a
shared machine's other jobs take the core away (their effect on the caches stays in).

    python benchmarks/throughput.py [--steps 4000] [--rounds 5] [--action-repeat 1 --action-repeat 4] [--cpu-time]
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import statistics
import time

import numpy as np
import pybullet as p

import chase_escape
from chase_escape.robots.laikago import LOWER_LIMITS, MOTOR_JOINTS, REFERENCE_POSE, UPPER_LIMITS, URDF
from chase_escape.robots.world import World

#: the clock every loop reads (``--cpu-time`` sets it to this process's CPU time)
clock = time.perf_counter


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
        t0 = clock()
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
        return steps / (clock() - t0)


class InlinedLoop(PlainLoop):
    """The plain loop plus the least a PettingZoo step of this env does, inline (module docstring)."""

    def run(self, steps: int) -> float:
        cid, body = self.cid, self.body
        actions = {"chaser_0": np.zeros(12, np.float32), "escapee_0": np.zeros(2, np.float32)}
        low, high = np.full(27, -1e3, np.float32), np.full(27, 1e3, np.float32)
        e_low, e_high = np.full(3, -1e3, np.float32), np.full(3, 1e3, np.float32)
        target_x, target_y, d_prev = 2.5, 0.5, 2.55
        t0 = clock()
        for t in range(steps):
            for agent, shape in (("chaser_0", (12,)), ("escapee_0", (2,))):
                a = actions[agent]
                if type(a) is not np.ndarray or a.shape != shape:
                    raise ValueError(agent)
                values = a.tolist()
                if not (min(values) >= -1.0 and max(values) <= 1.0 and math.isfinite(sum(values))):
                    raise ValueError(agent)
            q_des = REFERENCE_POSE + 0.5 * actions["chaser_0"]
            q_des = np.minimum(np.maximum(q_des, LOWER_LIMITS, out=q_des), UPPER_LIMITS, out=q_des)
            js = p.getJointStates(body, MOTOR_JOINTS, physicsClientId=cid)
            q = np.array([s[0] for s in js])
            qdot = np.array([s[1] for s in js])
            pos, (x, y, z, w) = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            lin, _ = p.getBaseVelocity(body, physicsClientId=cid)
            tau = 180.0 * (q_des - q) - 8.0 * qdot
            tau = np.minimum(np.maximum(tau, -100.0, out=tau), 100.0, out=tau)
            p.setJointMotorControlArray(body, MOTOR_JOINTS, p.TORQUE_CONTROL, forces=tau, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
            yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            fell = 1.0 - 2.0 * (x * x + y * y) < 0.85 or pos[2] < 0.2
            dx, dy = target_x - pos[0], target_y - pos[1]
            d = math.hypot(dx, dy)
            heading = (math.atan2(dy, dx) - yaw + math.pi) % (2.0 * math.pi) - math.pi
            dev = q_des - REFERENCE_POSE
            pose = -0.0005 * math.sqrt(dev.dot(dev))
            progress = math.exp(-abs(heading)) * (d_prev - d)
            c, s_ = math.cos(yaw), math.sin(yaw)
            obs = np.array([*q, *(0.1 * qdot), c * dx + s_ * dy, -s_ * dx + c * dy, 0.1 - pos[2]], np.float32)
            bad = not math.isfinite(np.add.reduce(obs))
            obs = np.minimum(np.maximum(obs, low, out=obs), high, out=obs)
            e_obs = np.array((-c * dx - s_ * dy, s_ * dx - c * dy, yaw), np.float32)
            e_obs = np.minimum(np.maximum(e_obs, e_low, out=e_obs), e_high, out=e_obs)
            info = {"distance": d, "heading_error": heading, "chaser_speed": math.hypot(lin[0], lin[1]),
                    "caught": d <= 0.5, "catches": 0, "fell": fell, "escaped": False, "d_min": 0.5, "step": t,
                    "chaser_pose": (pos[0], pos[1], yaw), "escapee_pose": (target_x, target_y, 0.0),
                    "physics_error": bad}  # fmt: skip
            chaser_terms = {"reward_progress": progress, "reward_catch": 0.0, "reward_pose": pose, "reward_fall": 0.0}
            self.out = (
                {"chaser_0": obs, "escapee_0": e_obs},
                {"chaser_0": progress + pose, "escapee_0": d - d_prev},
                {"chaser_0": False, "escapee_0": False},
                {"chaser_0": False, "escapee_0": False},
                {"chaser_0": info | chaser_terms, "escapee_0": info | {"reward_distance": d - d_prev}},
            )
            d_prev = d
        return steps / (clock() - t0)


class EnvLoop:
    """The env, counting simulation steps: ``action_repeat`` per env step."""

    def __init__(self, action_repeat: int = 1) -> None:
        self.repeat = action_repeat
        self.env = chase_escape.parallel_env(chaser="laikago", scenario="cone", action_repeat=action_repeat)
        self.env.reset(seed=0)
        self.action = {"chaser_0": np.zeros(12), "escapee_0": np.zeros(2)}

    def run(self, steps: int) -> float:
        env, action = self.env, self.action
        t0 = clock()
        for _ in range(steps // self.repeat):
            env.step(action)
            if not env.agents:
                env.reset()
        return (steps // self.repeat) * self.repeat / (clock() - t0)


def measure(steps: int, rounds: int, action_repeat: int = 1, cpu_time: bool = False) -> tuple[float, float, float]:
    """Median steps/s of the plain, env and inlined loops (the inlined one at ``action_repeat`` 1 only:
    0 otherwise), rounds interleaved."""
    global clock
    clock = time.process_time if cpu_time else time.perf_counter
    plain, env, inlined = PlainLoop(), EnvLoop(action_repeat), InlinedLoop() if action_repeat == 1 else None
    plain_sps, env_sps, inlined_sps = [], [], []
    for _ in range(rounds):
        plain_sps.append(plain.run(steps))
        env_sps.append(env.run(steps))
        if inlined is not None:
            inlined_sps.append(inlined.run(steps))
    inlined_median = statistics.median(inlined_sps) if inlined_sps else 0.0
    return statistics.median(plain_sps), statistics.median(env_sps), inlined_median


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--action-repeat", type=int, action="append",
                        help="the env's action_repeat (repeat the option; default 1 and 4); steps/s count "
                             "simulation steps")  # fmt: skip
    parser.add_argument("--processes", type=int, action="append", help="process counts (default 1 and 2)")
    parser.add_argument("--cpu-time", action="store_true", help="each process's CPU time instead of wall-clock")
    args = parser.parse_args()
    repeats, counts = args.action_repeat or [1, 4], args.processes or [1, 2]
    print(f"clock: {'CPU time per process' if args.cpu_time else 'wall-clock'}")
    print(f"{'action_repeat':>13} {'processes':>9} {'plain steps/s':>14} {'env steps/s':>12} {'env/plain':>10} "
          f"{'own work us/env step':>21} {'inlined own work us':>20}")  # fmt: skip
    for repeat in repeats:
        for procs in counts:
            with mp.get_context("spawn").Pool(procs) as pool:
                results = pool.starmap(measure, [(args.steps, args.rounds, repeat, args.cpu_time)] * procs)
            plain = sum(r[0] for r in results)
            env = sum(r[1] for r in results)
            own = 1e6 * procs * repeat * (1 / env - 1 / plain)
            inlined = sum(r[2] for r in results)
            inlined_own = f"{1e6 * procs * (1 / inlined - 1 / plain):.1f}" if inlined else "-"
            print(f"{repeat:>13} {procs:>9} {plain:>14.0f} {env:>12.0f} {env / plain:>10.3f} {own:>21.1f} "
                  f"{inlined_own:>20}")  # fmt: skip


if __name__ == "__main__":
    main()
