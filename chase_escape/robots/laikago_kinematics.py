"""The Laikago's leg kinematics in closed form: toe positions from joint angles and back.

Each leg is a hip abduction about the body's x axis followed by two parallel pitch joints (upper
leg, knee) about y. The numbers below are the joint origins, axes and toe of
``laikago_toes_zup.urdf`` at zero joint angles, in the base link's frame, read from PyBullet's
forward kinematics (``tests/test_laikago_kinematics.py`` checks them, and both maps, against
PyBullet). With those, forward kinematics is three rotations about fixed axes (the product of
exponentials), and inverse kinematics has a closed form: the abduction puts the toe in the leg's
plane, then a two-link planar solve gives the knee (law of cosines, the bent-back branch, within
the knee's range) and the upper leg. Pure numpy, no simulator: a gait generator calls it every
control step.
"""

from __future__ import annotations

import numpy as np

# per leg FR, FL, RR, RL (rows), at zero joint angles, base link frame (m)
ABDUCTION_POINT = np.array([[0.1991, -0.08171, -0.03], [0.1991, 0.08171, -0.03],
                            [-0.2382, -0.08171, -0.03], [-0.2382, 0.08171, -0.03]])  # fmt: skip
UPPER_POINT = np.array([[0.1991, -0.13528, -0.03], [0.1991, 0.13757, -0.03],
                        [-0.2382, -0.13528, -0.03], [-0.2382, 0.13757, -0.03]])  # fmt: skip
KNEE_POINT = np.array([[0.0569, -0.11459, -0.23833], [0.0569, 0.11688, -0.23833],
                       [-0.38039, -0.11459, -0.23833], [-0.38039, 0.11688, -0.23833]])  # fmt: skip
TOE_POINT = np.array([[0.0349, -0.11459, -0.48833], [0.0349, 0.11688, -0.48833],
                      [-0.40239, -0.11459, -0.48833], [-0.40239, 0.11688, -0.48833]])  # fmt: skip
#: the abduction axis is -x on the right legs and +x on the left ones; both pitch axes are +y
ABDUCTION_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
#: the knee's range (rad), for choosing the inverse kinematics' branch
KNEE_RANGE = (-2.164, 0.0)

_THIGH = (KNEE_POINT - UPPER_POINT)[:, (0, 2)]  # (x, z) of the upper leg at zero angles
_SHANK = (TOE_POINT - KNEE_POINT)[:, (0, 2)]
_LATERAL = (TOE_POINT - ABDUCTION_POINT)[:, 1]  # the leg plane's offset along y (kept by the pitches)
_THIGH_LEN, _SHANK_LEN = np.hypot(*_THIGH.T), np.hypot(*_SHANK.T)
_KNEE_ZERO = np.arctan2(_THIGH[:, 0] * _SHANK[:, 1] - _THIGH[:, 1] * _SHANK[:, 0], (_THIGH * _SHANK).sum(axis=1))


def _pitch(xz: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate ``(x, z)`` rows about +y by ``angle``: ``(x c + z s, -x s + z c)``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack((xz[:, 0] * c + xz[:, 1] * s, -xz[:, 0] * s + xz[:, 1] * c), axis=1)


def toe_positions(q: np.ndarray) -> np.ndarray:
    """Forward kinematics: the four toes ``(4, 3)`` in the base link's frame for joint angles ``(12,)``."""
    q = np.asarray(q, dtype=np.float64).reshape(4, 3)
    leg = _pitch(_THIGH + _pitch(_SHANK, q[:, 2]), q[:, 1])  # toe - upper joint, in the leg plane
    w_x = (UPPER_POINT - ABDUCTION_POINT)[:, 0] + leg[:, 0]
    w_y = _LATERAL
    w_z = (UPPER_POINT - ABDUCTION_POINT)[:, 2] + leg[:, 1]
    a = ABDUCTION_SIGN * q[:, 0]  # the abduction as a rotation about +x
    c, s = np.cos(a), np.sin(a)
    return ABDUCTION_POINT + np.stack((w_x, w_y * c - w_z * s, w_y * s + w_z * c), axis=1)


def joint_angles(toes: np.ndarray) -> np.ndarray:
    """Inverse kinematics: joint angles ``(12,)`` that put the toes at ``toes`` ``(4, 3)`` (base link
    frame). A toe out of reach gets the leg pointed at it, as stretched as the knee's range allows
    (or folded, for a toe inside the abduction axis's dead zone)."""
    u = np.asarray(toes, dtype=np.float64).reshape(4, 3) - ABDUCTION_POINT
    # abduction: rotate the toe into the leg's plane (offset _LATERAL along y), the leg below the axis
    rho = np.maximum(np.hypot(u[:, 1], u[:, 2]), np.abs(_LATERAL) + 1e-9)
    w_z = -np.sqrt(rho * rho - _LATERAL * _LATERAL)
    a = np.arctan2(u[:, 2], u[:, 1]) - np.arctan2(w_z, _LATERAL)
    a = (a + np.pi) % (2 * np.pi) - np.pi
    # the planar two-link problem from the upper joint
    v = np.stack((u[:, 0], w_z), axis=1) - (UPPER_POINT - ABDUCTION_POINT)[:, (0, 2)]
    reach = _THIGH_LEN + _SHANK_LEN - 1e-9
    r = np.minimum(np.maximum(np.hypot(v[:, 0], v[:, 1]), np.abs(_THIGH_LEN - _SHANK_LEN) + 1e-9), reach)
    cos_k = (r * r - _THIGH_LEN**2 - _SHANK_LEN**2) / (2 * _THIGH_LEN * _SHANK_LEN)
    bend = np.arccos(np.minimum(np.maximum(cos_k, -1.0), 1.0))
    # the knee bends back: of the two branches _KNEE_ZERO +- bend only the minus one is in its range
    # (the URDF's straight leg is at +0.51 rad, past the knee's upper limit 0, so a stretch stops there)
    knee = np.minimum(np.maximum(_KNEE_ZERO - bend, KNEE_RANGE[0]), KNEE_RANGE[1])
    leg = _THIGH + _pitch(_SHANK, knee)
    upper = np.arctan2(leg[:, 1], leg[:, 0]) - np.arctan2(v[:, 1], v[:, 0])
    upper = (upper + np.pi) % (2 * np.pi) - np.pi
    return np.stack((ABDUCTION_SIGN * a, upper, knee), axis=1).ravel()
