"""Unitree Laikago chaser: PD-controlled joints in PyBullet (paper, "Robots" and Fig. 4).

Model: ``pybullet_data``'s ``laikago/laikago_toes_zup.urdf`` (z up, facing +x, 25.6 kg) with the
joint limits of ``laikago/laikago_toes_limits.urdf`` applied through ``changeDynamics`` (the z-up
file declares its joints continuous). The 12 motors are the joints 0,1,2, 4,5,6, 8,9,10, 12,13,14:
legs in the order FR, FL, RR, RL, each (hip abduction, upper leg, knee).

Action ``a`` in ``[-1, 1]^12`` maps to desired angles ``q_des = clip(q_ref + action_scale * a,
lower, upper)`` (rad), which PD control turns into torques
``tau = clip(kp (q_des - q) - kd qdot, -max_torque, max_torque)`` at every 0.002 s simulation step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from chase_escape.core.geometry import Pose2D, up_z_from_quaternion, world_to_body, yaw_from_quaternion
from chase_escape.robots.bullet import pybullet as p
from chase_escape.robots.world import World

URDF = "laikago/laikago_toes_zup.urdf"
MOTOR_JOINTS = (0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14)
LEGS = ("FR", "FL", "RR", "RL")
JOINT_NAMES = tuple(f"{leg}_{j}" for leg in LEGS for j in ("abduction", "upper", "knee"))
#: Joint limits (rad) from ``laikago_toes_limits.urdf``, per leg: abduction, upper leg, knee.
LOWER_LIMITS = np.array([-0.873, -1.3, -2.164] * 4)
UPPER_LIMITS = np.array([1.0472, 3.4, 0.0] * 4)
#: Reference standing pose q_bar (paper Fig. 4, right); with the base at 0.48 m it stands at 0.49 m.
REFERENCE_POSE = np.array([0.0, -0.04, -0.5] * 4)
#: Mirror across the sagittal plane swaps FR<->FL and RR<->RL. In this URDF the left and right
#: abduction axes point opposite ways (0,0,-1 vs 0,0,1), so a mirrored pose keeps every angle's sign.
MIRROR_PERMUTATION = np.array([3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8])


@dataclass(frozen=True)
class LaikagoConfig:
    """Numbers of the Laikago chaser; every field is a keyword of ``parallel_env(chaser=...)``.

    Attributes:
        kp: PD position gain (paper: 180).
        kd: PD velocity gain (paper: 8).
        max_torque: torque clip (N m), the URDF's joint effort.
        action_scale: rad of desired-angle offset from ``q_ref`` per unit action.
        velocity_scale: factor applied to joint velocities (rad/s) in the observation.
        fall_min_up_z: fallen when the body's up-axis z-component drops below this (tilt > 31.8 deg).
        fall_min_height: fallen when the base is lower than this (m); a fallen chassis rests at ~0.08.
        start_height: base height (m) at which the robot is dropped before settling.
        settle_steps: simulation steps holding ``q_ref`` before the reset snapshot is taken.
        reference_pose: q_bar, the standing pose (rad).
    """

    name = "laikago"
    kp: float = 180.0
    kd: float = 8.0
    max_torque: float = 100.0
    action_scale: float = 0.5
    velocity_scale: float = 0.1
    fall_min_up_z: float = 0.85
    fall_min_height: float = 0.2
    start_height: float = 0.48
    settle_steps: int = 200
    reference_pose: tuple[float, ...] = field(default=tuple(REFERENCE_POSE))

    def build(self, world: World, visuals: bool = True) -> Laikago:
        """The robot in ``world``; ``visuals=False`` skips the URDF's meshes (about 160 MB per client),
        which only rendering needs; the physics is the same (collision shapes are separate)."""
        return Laikago(world, self, visuals)


class Laikago:
    """The simulated robot. ``apply_action`` + ``world.step`` + ``read_state`` make one sim step."""

    action_dim = 12
    own_obs_dim = 24
    state_dim = 37  # base position 3, quaternion 4, linear 3 and angular 3 velocity, q 12, qdot 12

    def __init__(self, world: World, config: LaikagoConfig, visuals: bool = True) -> None:
        self.world = world
        self.config = config
        cid = self.cid = world.client
        self.q_ref = np.asarray(config.reference_pose, dtype=np.float64)
        flags = 0 if visuals else p.URDF_IGNORE_VISUAL_SHAPES
        self.body = p.loadURDF(URDF, (0, 0, config.start_height), flags=flags, physicsClientId=cid)
        for k, j in enumerate(MOTOR_JOINTS):
            p.changeDynamics(
                self.body,
                j,
                jointLowerLimit=LOWER_LIMITS[k],
                jointUpperLimit=UPPER_LIMITS[k],
                physicsClientId=cid,
            )
            p.resetJointState(self.body, j, self.q_ref[k], physicsClientId=cid)
        # Switch off PyBullet's default velocity motors so that only our PD torques act.
        p.setJointMotorControlArray(self.body, MOTOR_JOINTS, p.VELOCITY_CONTROL, forces=[0.0] * 12, physicsClientId=cid)
        self.read_state()
        for _ in range(config.settle_steps):
            self.sim_step(self.q_ref, 0.0)

    def reset(self) -> None:
        """Re-read the state after ``World.restore`` put the robot back into the snapshot."""
        self.read_state()

    # --- control -------------------------------------------------------------------------------
    def desired_angles(self, action: np.ndarray) -> np.ndarray:
        """``q_des = clip(q_ref + action_scale * a, lower, upper)`` for a normalised action."""
        q_des = self.q_ref + self.config.action_scale * action
        return np.minimum(np.maximum(q_des, LOWER_LIMITS, out=q_des), UPPER_LIMITS, out=q_des)

    def pd_torques(self, q_des: np.ndarray) -> np.ndarray:
        """``clip(kp (q_des - q) - kd qdot, -max_torque, max_torque)`` from the last read state."""
        return np.array(self._pd_forces(np.asarray(q_des, dtype=np.float64).tolist()))

    def _pd_forces(self, targets: list[float]) -> list[float]:
        # On the 12 joints' Python floats: the same IEEE operations as numpy's, without a numpy call
        # per operation on 12-element arrays, which costs more than the arithmetic (about 2 us each
        # right after a physics step).
        c = self.config
        kp, kd, top, low = c.kp, c.kd, c.max_torque, -c.max_torque
        return [min(max(kp * (t - q) - kd * v, low), top) for t, q, v in zip(targets, self._q, self._qdot)]

    def apply_action(self, q_des: np.ndarray) -> None:
        """Set PD torques towards ``q_des`` (call once per simulation step)."""
        forces = self._pd_forces(q_des.tolist())
        p.setJointMotorControlArray(self.body, MOTOR_JOINTS, p.TORQUE_CONTROL, forces=forces, physicsClientId=self.cid)

    def sim_step(self, q_des: np.ndarray, dt: float) -> None:
        """One 0.002 s physics step under PD control (``dt`` is the world's fixed step)."""
        self.apply_action(q_des)
        p.stepSimulation(physicsClientId=self.cid)
        self.read_state()

    def read_state(self) -> None:
        """Read joints and base from PyBullet into ``q``, ``qdot``, ``position``, ``orientation``."""
        cid = self.cid
        js = p.getJointStates(self.body, MOTOR_JOINTS, physicsClientId=cid)
        self._q = [s[0] for s in js]
        self._qdot = [s[1] for s in js]
        self.position, self.orientation = p.getBasePositionAndOrientation(self.body, physicsClientId=cid)
        self.linear_velocity, self.angular_velocity = p.getBaseVelocity(self.body, physicsClientId=cid)

    @property
    def q(self) -> np.ndarray:
        """Joint angles (rad) as last read."""
        return np.array(self._q)

    @q.setter
    def q(self, value: np.ndarray) -> None:
        self._q = np.asarray(value, dtype=np.float64).tolist()

    @property
    def qdot(self) -> np.ndarray:
        """Joint velocities (rad/s) as last read."""
        return np.array(self._qdot)

    @qdot.setter
    def qdot(self, value: np.ndarray) -> None:
        self._qdot = np.asarray(value, dtype=np.float64).tolist()

    # --- what the env reads --------------------------------------------------------------------
    def pose2d(self) -> Pose2D:
        return Pose2D(self.position[0], self.position[1], yaw_from_quaternion(self.orientation))

    def speed(self) -> float:
        """Horizontal speed of the base (m/s)."""
        return math.hypot(self.linear_velocity[0], self.linear_velocity[1])

    def fallen(self) -> bool:
        c = self.config
        return up_z_from_quaternion(self.orientation) < c.fall_min_up_z or self.position[2] < c.fall_min_height

    def observation(self, target: tuple[float, float, float]) -> np.ndarray:
        """27-D: joint angles (12), joint velocities x velocity_scale (12), target in the base frame (3)."""
        pos, scale = self.position, self.config.velocity_scale
        local = world_to_body(self.orientation, (target[0] - pos[0], target[1] - pos[1], target[2] - pos[2]))
        return np.array([*self._q, *[scale * v for v in self._qdot], *local], dtype=np.float32)

    def pose_deviation(self, q_des: np.ndarray) -> float:
        """``||q_des - q_ref||``, the pose term of Eq. 1 on the commanded angles."""
        d = q_des - self.q_ref
        return math.sqrt(d.dot(d))

    def state(self) -> np.ndarray:
        return np.array([*self.position, *self.orientation, *self.linear_velocity, *self.angular_velocity, *self._q,
                         *self._qdot])  # fmt: skip

    def show(self) -> None:
        """The robot is a real body: nothing to move for rendering."""

    def park(self) -> int:
        """Body id to move away before a snapshot restore (see ``World.restore``)."""
        return self.body

    # --- mirror maps Psi_s / Psi_a (paper Eq. 1, Yu et al. 2018) -------------------------------
    @staticmethod
    def mirror_observation(obs: np.ndarray) -> np.ndarray:
        """Psi_s: swap left and right legs' angles and velocities, negate the target's lateral y."""
        obs = np.asarray(obs)
        out = obs.copy()
        out[..., 0:12] = obs[..., MIRROR_PERMUTATION]
        out[..., 12:24] = obs[..., 12 + MIRROR_PERMUTATION]
        out[..., 25] = -obs[..., 25]
        return out

    @staticmethod
    def mirror_action(action: np.ndarray) -> np.ndarray:
        """Psi_a: swap left and right legs' commands (normalised actions)."""
        return np.asarray(action)[..., MIRROR_PERMUTATION].copy()
