"""How fast, and how sharply, can an open-loop trot move the Laikago? The envelope of two gait priors.

A gait prior (PMTG, Iscen, Tan et al. 2018: a policy modulating a trajectory generator) only
helps the chase if the generator itself can run and turn. This measures, with no learning:

- ``joint``: the package's joint-space ``TrotGenerator`` (``GaitPolicy``'s generator) with two
  steering attempts added: a left / right swing asymmetry ``k_swing`` and a phase-locked hip
  abduction ``k_abd`` (front feet stepping one way, rear feet the other);
- ``foot``: a foot-space trot (and, for comparison, a bound): each foot's path in the body frame
  (stance: the ground moving by the commanded twist ``(vx, omega)`` over half a period; swing:
  back to the front, lifted), turned into joint angles by PyBullet's inverse kinematics on a
  fixed-base copy of the robot (iterative, 1-3 cm off the targets); then the same paths through
  the package's ``FootTrotGenerator`` (``policy="foot-gait"``), whose closed-form inverse
  kinematics is exact.

Every case is one 4-s episode from the settled reference pose (``escape`` mode, so a fall does
not end it), at the ``small`` preset's control rate (action repeat 4, 125 Hz), the command ramped
up over the first second; it prints the measured forward and lateral speed, the yaw rate and
whether the robot fell. Then the foot-space trot closed by pure pursuit (``omega = clip(k theta,
+-4)``, ``vx = vmax max(0, cos theta)``) on the learning-speed benchmark's test, 10 held-out
static-zigzag seeds of 6 s (M1: no fall on 10 / 10 and a catch on each; M2: 4 catches).

    python benchmarks/gait_envelope.py
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pybullet_data

from chase_escape.envs.pettingzoo_env import ChaseEscapeEnv
from chase_escape.policies.gaits import FootTrotGenerator, TrotGenerator
from chase_escape.robots.laikago import MOTOR_JOINTS, REFERENCE_POSE, URDF, LaikagoConfig

TOES = (3, 7, 11, 15)  # the toe links of FR, FL, RR, RL
TROT_OFFSETS = np.array(TrotGenerator().phase_offsets)  # FR, FL, RR, RL: diagonal pairs in phase
BOUND_OFFSETS = np.array([0.0, 0.0, math.pi, math.pi])  # front pair, then rear pair
YAW_STEP = np.array([-1.0, 1.0, 1.0, -1.0])  # abduction that steps the front feet left, rear right
SIDE = np.array([-1.0, 1.0, -1.0, 1.0])  # right legs -1, left legs +1
ACTION_REPEAT, SECONDS, RAMP = 4, 4.0, 1.0
ZIGZAG_SEED = 7_000_000  # learning_speed.py's held-out static-zigzag seeds


class FootTrot:
    """``FootTrotGenerator``'s feet paths, joint angles by PyBullet's iterative inverse kinematics."""

    def __init__(self, frequency: float, lift: float, offsets: np.ndarray = TROT_OFFSETS) -> None:
        self.paths = FootTrotGenerator(frequency=frequency, lift=lift, phase_offsets=tuple(offsets))
        self.frequency = frequency
        self.cid = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.cid)
        self.body = p.loadURDF(URDF, (0, 0, 0), useFixedBase=True, flags=p.URDF_IGNORE_VISUAL_SHAPES,
                               physicsClientId=self.cid)  # fmt: skip
        for k, j in enumerate(MOTOR_JOINTS):  # the solver starts from the reference pose every call
            p.resetJointState(self.body, j, REFERENCE_POSE[k], physicsClientId=self.cid)

    def action(self, phase: float, vx: float, omega: float) -> np.ndarray:
        targets = [list(f) for f in self.paths.feet(phase, vx, omega)]
        q = np.array(p.calculateInverseKinematics2(self.body, list(TOES), targets, maxNumIterations=30,
                                                   residualThreshold=1e-4, physicsClientId=self.cid))  # fmt: skip
        return np.clip((q - REFERENCE_POSE) / LaikagoConfig.action_scale, -1.0, 1.0)  # the env's default robot

    def close(self) -> None:
        p.disconnect(self.cid)


def joint_trot_action(phase: float, turn: float, k_abd: float, k_swing: float) -> np.ndarray:
    """``TrotGenerator``'s trot plus the two steering terms, ``turn`` in [-1, 1]."""
    tg = TrotGenerator()
    phases = phase + TROT_OFFSETS
    a = tg.action(phase)
    a[0::3] = k_abd * turn * YAW_STEP * np.sin(phases)
    a[1::3] *= 1.0 + k_swing * turn * SIDE
    return np.clip(a, -1.0, 1.0)


def rollout(action_at, frequency: float) -> tuple[float, float, float, bool]:
    """Forward and lateral speed (m/s, start frame), yaw rate (rad/s) and whether it fell."""
    dt = 0.002 * ACTION_REPEAT
    env = ChaseEscapeEnv(chaser="laikago", scenario="cone", mode="escape", action_repeat=ACTION_REPEAT,
                         max_steps=int(SECONDS / dt))  # fmt: skip
    _, info = env.reset(seed=0)
    start = info["chaser_0"]["chaser_pose"]
    yaws, phase, t, fell = [start.yaw], 0.0, 0.0, False
    while env.agents:
        _, _, _, _, info = env.step({"chaser_0": action_at(phase, min(1.0, t / RAMP)), "escapee_0": np.zeros(2)})
        phase, t = phase + 2 * math.pi * frequency * dt, t + dt
        fell = fell or info["chaser_0"]["fell"]
        yaws.append(info["chaser_0"]["chaser_pose"].yaw)
    end = info["chaser_0"]["chaser_pose"]
    env.close()
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    dx, dy = end.x - start.x, end.y - start.y
    yaw_rate = float(np.sum(np.diff(np.unwrap(yaws)))) / SECONDS
    return (c * dx + s * dy) / SECONDS, (-s * dx + c * dy) / SECONDS, yaw_rate, fell


def pursuit_episode(trot: FootTrot, seed: int, vmax: float, gain: float) -> tuple[int, bool]:
    """Catches and fall of one 6-s static-zigzag episode, the foot trot steered at the target."""
    dt = 0.002 * ACTION_REPEAT
    env = ChaseEscapeEnv(chaser="laikago", scenario="static_zigzag", action_repeat=ACTION_REPEAT,
                         max_steps=int(6.0 / dt))  # fmt: skip
    obs, info = env.reset(seed=seed)
    phase, t = 0.0, 0.0
    while env.agents:
        x, y = obs["chaser_0"][-3], obs["chaser_0"][-2]  # the target in the base frame
        theta, ramp = math.atan2(y, x), min(1.0, t / 0.5)
        omega = max(-4.0, min(4.0, gain * theta))
        action = trot.action(phase, ramp * vmax * max(0.0, math.cos(theta)), ramp * omega)
        obs, _, _, _, info = env.step({"chaser_0": action, "escapee_0": np.zeros(2)})
        phase, t = phase + 2 * math.pi * trot.frequency * dt, t + dt
    env.close()
    return info["chaser_0"]["catches"], info["chaser_0"]["fell"]


def main() -> None:
    print("| generator | command | forward m/s | lateral m/s | yaw rad/s | fell |\n|---|---|---|---|---|---|")
    row = "| {} | {} | {:+.2f} | {:+.2f} | {:+.2f} | {} |"
    tg = TrotGenerator()
    for k_abd, k_swing in ((0.0, 0.0), (0.0, 0.5), (0.2, 0.0), (0.4, 0.0)):
        for turn in (-1.0, 1.0) if (k_abd or k_swing) else (0.0,):
            result = rollout(lambda ph, ramp: joint_trot_action(ph, ramp * turn, k_abd, k_swing), tg.frequency)  # noqa: B023
            print(row.format("joint", f"2 Hz, k_abd {k_abd}, k_swing {k_swing}, turn {turn:+.0f}", *result))
    for gait, offsets, frequency, lift, commands in (
        ("trot", TROT_OFFSETS, 2.0, 0.06, ((0.4, 0.0), (0.8, 0.0), (0.4, 2.0), (0.4, 4.0), (0.4, -4.0), (0.0, 4.0))),
        ("trot", TROT_OFFSETS, 2.5, 0.08, ((1.2, 0.0), (2.0, 0.0))),
        ("trot", TROT_OFFSETS, 3.0, 0.10, ((2.0, 0.0), (3.0, 0.0), (2.0, 2.0))),
        ("trot", TROT_OFFSETS, 3.5, 0.10, ((1.6, 0.0), (2.5, 0.0))),
        ("bound", BOUND_OFFSETS, 3.0, 0.10, ((2.0, 0.0), (3.0, 0.0))),
    ):
        trot = FootTrot(frequency, lift, offsets)
        for vx, omega in commands:
            result = rollout(lambda ph, ramp: trot.action(ph, ramp * vx, ramp * omega), frequency)  # noqa: B023
            print(row.format(f"foot {gait}", f"{frequency} Hz, lift {lift} m, vx {vx}, omega {omega}", *result))
        trot.close()
    package = FootTrotGenerator()  # the package's generator: the same feet, exact closed-form inverse kinematics
    for vx, omega in ((0.4, 0.0), (0.8, 0.0), (0.4, 3.0), (0.4, -3.0), (0.0, 3.0)):
        result = rollout(lambda ph, ramp: package.action(ph, ramp * vx, ramp * omega), package.frequency)  # noqa: B023
        label = f"{package.frequency} Hz, lift {package.lift} m, vx {vx}, omega {omega}"
        print(row.format("FootTrotGenerator (exact IK)", label, *result))
    print("\n| foot trot + pursuit | catches on 10 static-zigzag seeds (6 s) | mean | fell |\n|---|---|---|---|")
    for frequency, lift, vmax, gain in (
        (2.0, 0.06, 0.8, 4.0),
        (2.0, 0.06, 0.8, 8.0),
        (2.5, 0.08, 1.2, 4.0),
        (3.0, 0.10, 2.0, 4.0),
    ):
        trot = FootTrot(frequency, lift)
        results = [pursuit_episode(trot, ZIGZAG_SEED + k, vmax, gain) for k in range(10)]
        trot.close()
        catches = [c for c, _ in results]
        print(f"| {frequency} Hz, vmax {vmax}, k {gain} | {catches} | {np.mean(catches):.1f} | "
              f"{sum(f for _, f in results)} / 10 |")  # fmt: skip


if __name__ == "__main__":
    main()
