"""Frames: PyBullet's TinyRenderer (headless) with both agents' trails drawn on top.

TinyRenderer ignores debug lines, so trails are projected into the image with the camera's own
view and projection matrices and painted into the pixel array.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from chase_escape.core.geometry import Pose2D
from chase_escape.robots.bullet import pybullet as p

CHASER_TRAIL = (40, 90, 230)  # blue, as in the paper's Fig. 1
ESCAPEE_TRAIL = (220, 30, 30)  # red
TRAIL_HEIGHT = 0.02
MAX_TRAIL_POINTS = 400


def place_marker(client: int, body: int, pose: Pose2D, height: float) -> None:
    orn = p.getQuaternionFromEuler((0, 0, pose.yaw))
    p.resetBasePositionAndOrientation(body, (pose.x, pose.y, height), orn, physicsClientId=client)


def frame(client: int, trails: tuple[Sequence, Sequence], size: tuple[int, int]) -> np.ndarray:
    """An ``(H, W, 3)`` uint8 frame looking at both agents, trails drawn (chaser blue, escapee red)."""
    width, height = size
    (cx, cy), (ex, ey) = trails[0][-1], next(p for p in reversed(trails[1]) if p is not None)
    separation = math.hypot(ex - cx, ey - cy)
    view = p.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=((cx + ex) / 2, (cy + ey) / 2, 0.2),
        distance=max(2.5, 1.1 * separation + 1.5),
        yaw=0,
        pitch=-50,
        roll=0,
        upAxisIndex=2,
    )
    proj = p.computeProjectionMatrixFOV(fov=60, aspect=width / height, nearVal=0.05, farVal=100)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=client)
    image = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    transform = np.asarray(proj).reshape(4, 4).T @ np.asarray(view).reshape(4, 4).T
    for trail, colour in ((trails[0], CHASER_TRAIL), (trails[1], ESCAPEE_TRAIL)):
        for run in _runs(trail):
            _draw_polyline(image, _project(transform, run, width, height), colour)
    return image


def _runs(trail: Sequence) -> list[list]:
    """The trail split at ``None`` entries (a re-placed escapee jumps: no line across the jump)."""
    runs: list[list] = [[]]
    for point in trail:
        if point is None:
            runs.append([])
        else:
            runs[-1].append(point)
    return [r for r in runs if r]


def _project(transform: np.ndarray, trail: Sequence, width: int, height: int) -> np.ndarray:
    pts = np.asarray(trail, dtype=np.float64)
    if len(pts) > MAX_TRAIL_POINTS:
        pts = pts[np.linspace(0, len(pts) - 1, MAX_TRAIL_POINTS).astype(int)]
    homo = np.column_stack((pts, np.full(len(pts), TRAIL_HEIGHT), np.ones(len(pts))))
    clip = homo @ transform.T
    visible = clip[:, 3] > 1e-6
    ndc = clip[visible, :2] / clip[visible, 3:4]
    return np.column_stack(((ndc[:, 0] + 1) * 0.5 * width, (1 - ndc[:, 1]) * 0.5 * height))


def _draw_polyline(image: np.ndarray, pts: np.ndarray, colour: tuple[int, int, int]) -> None:
    if len(pts) == 0:
        return
    if len(pts) == 1:
        pts = np.vstack((pts, pts))
    segs = []
    for a, b in zip(pts[:-1], pts[1:]):
        n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
        if n > 4 * max(image.shape):  # a point behind the camera projected far away: skip
            continue
        t = np.linspace(0.0, 1.0, n)[:, None]
        segs.append(a + t * (b - a))
    if not segs:
        return
    xy = np.rint(np.vstack(segs)).astype(int)
    h, w = image.shape[:2]
    for dx in (0, 1):
        for dy in (0, 1):
            x, y = xy[:, 0] + dx, xy[:, 1] + dy
            ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
            image[y[ok], x[ok]] = colour
