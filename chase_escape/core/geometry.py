"""Planar poses and frame changes shared by the robots, the scenarios and the env.

Everything here is plain ``math`` on floats: these run every control step, where numpy's
per-call overhead on 2- and 3-vectors would dominate. The formulas the batched game also needs
(:func:`wrap_angle`, :func:`unicycle_advance`) are written once over a math namespace ``xp``:
:data:`SCALAR` (the ``math`` functions, on floats: the single env) or ``numpy`` (on arrays of
episodes: the batched game), so each path evaluates the same expression with its own functions;
numpy's vector kernels may round the last bit unlike ``math`` (``envs.batched``).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any, NamedTuple

#: numpy's names for what the shared formulas call, on Python floats
SCALAR: Any = SimpleNamespace(cos=math.cos, sin=math.sin, exp=math.exp, sqrt=math.sqrt, arctan=math.atan,
                             arctan2=math.atan2, hypot=math.hypot, minimum=min, maximum=max,
                             where=lambda condition, a, b: a if condition else b,
                             logical_and=lambda a, b: bool(a and b), logical_not=lambda a: not a)  # fmt: skip


class Pose2D(NamedTuple):
    """A pose in the horizontal plane: position (m) and heading ``yaw`` (rad, CCW from +x)."""

    x: float
    y: float
    yaw: float


def wrap_angle(angle: Any) -> Any:
    """Wrap an angle (or an array of them) to ``[-pi, pi)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def unicycle_advance(x: Any, y: Any, yaw: Any, v: Any, omega: Any, dt: float, xp: Any = SCALAR) -> tuple[Any, Any, Any]:
    """One explicit-Euler step of the unicycle model (the paper's dot-bot equations), on floats
    (``xp=SCALAR``) or arrays (``xp=numpy``): the new ``(x, y, yaw)``."""
    return x + v * xp.cos(yaw) * dt, y + v * xp.sin(yaw) * dt, wrap_angle(yaw + omega * dt)


def target_distance(x: Any, y: Any, target_x: Any, target_y: Any, xp: Any = SCALAR) -> Any:
    """Horizontal distance from ``(x, y)`` to the target (the game's ``d_t``), on floats or arrays."""
    return xp.hypot(target_x - x, target_y - y)


def heading_error(x: Any, y: Any, yaw: Any, target_x: Any, target_y: Any, xp: Any = SCALAR) -> Any:
    """theta: the angle from the heading ``yaw`` at ``(x, y)`` to the direction of the target, in
    ``[-pi, pi)`` (Eq. 1's heading error), on floats or arrays."""
    return wrap_angle(xp.arctan2(target_y - y, target_x - x) - yaw)


def yaw_from_quaternion(q: tuple[float, float, float, float]) -> float:
    """Heading of a body's x-axis projected onto the ground plane, from an ``(x, y, z, w)`` quaternion."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def up_z_from_quaternion(q: tuple[float, float, float, float]) -> float:
    """World z-component of a body's up (z) axis: 1 upright, 0 on its side, -1 upside down."""
    x, y, _, _ = q
    return 1.0 - 2.0 * (x * x + y * y)


def world_to_body(q: tuple[float, float, float, float], d: tuple[float, float, float]) -> tuple[float, float, float]:
    """Express a world-frame vector ``d`` in the frame of a body with orientation ``q`` (R^T d)."""
    x, y, z, w = q
    # Rows of R^T are the columns of the rotation matrix R(q).
    r00 = 1 - 2 * (y * y + z * z)
    r10 = 2 * (x * y + w * z)
    r20 = 2 * (x * z - w * y)
    r01 = 2 * (x * y - w * z)
    r11 = 1 - 2 * (x * x + z * z)
    r21 = 2 * (y * z + w * x)
    r02 = 2 * (x * z + w * y)
    r12 = 2 * (y * z - w * x)
    r22 = 1 - 2 * (x * x + y * y)
    dx, dy, dz = d
    return (
        r00 * dx + r10 * dy + r20 * dz,
        r01 * dx + r11 * dy + r21 * dz,
        r02 * dx + r12 * dy + r22 * dz,
    )


def yaw_frame_vector(yaw: Any, dx: Any, dy: Any, dz: Any, xp: Any = SCALAR) -> tuple[Any, Any, Any]:
    """A world vector in the frame of a body turned by ``yaw`` about z: :func:`world_to_body` with
    the yaw quaternion ``(0, 0, sin(yaw / 2), cos(yaw / 2))``, its exactly-zero terms left out (the
    kinematic chasers' observation of the target, on floats or arrays of episodes)."""
    half = 0.5 * yaw
    z, w = xp.sin(half), xp.cos(half)
    zz, wz = z * z, w * z
    r00 = 1 - 2 * zz
    return r00 * dx + 2 * wz * dy, 2 * -wz * dx + r00 * dy, dz


def planar_offset(origin_x: Any, origin_y: Any, origin_yaw: Any, x: Any, y: Any, yaw: Any,
                  xp: Any = SCALAR) -> tuple[Any, Any, Any]:  # fmt: skip
    """The pose ``(x, y, yaw)`` seen from the planar frame of ``(origin_x, origin_y, origin_yaw)``:
    local x, local y and the relative heading (the dot-bot's observation of the chaser, on floats
    or arrays of episodes)."""
    dx, dy = x - origin_x, y - origin_y
    c, s = xp.cos(origin_yaw), xp.sin(origin_yaw)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(yaw - origin_yaw)


def planar_to_local(origin: Pose2D, x: float, y: float) -> tuple[float, float]:
    """Coordinates of the world point ``(x, y)`` in the planar frame of ``origin``."""
    dx, dy = x - origin.x, y - origin.y
    c, s = math.cos(origin.yaw), math.sin(origin.yaw)
    return c * dx + s * dy, -s * dx + c * dy


def local_to_planar(origin: Pose2D, x: float, y: float) -> tuple[float, float]:
    """World coordinates of the point ``(x, y)`` given in the planar frame of ``origin``."""
    c, s = math.cos(origin.yaw), math.sin(origin.yaw)
    return origin.x + c * x - s * y, origin.y + s * x + c * y
