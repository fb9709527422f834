"""The PyBullet world: one physics client, the ground plane, visual markers and the reset snapshot.

Nothing here knows about PettingZoo, agents or rewards (the simulator layer of PettingZoo's
``multiwalker_base.py`` pattern). One :class:`World` owns one PyBullet client for its whole life;
resets restore a saved snapshot instead of reloading, which costs microseconds instead of ~150 ms.
"""

from __future__ import annotations

import os
import re
import sys

import pybullet_data

from chase_escape.robots.bullet import pybullet as p

#: PyBullet simulation step (s); the paper's 2000 steps = 4 s.
SIM_TIMESTEP = 0.002
SPHERE = p.GEOM_SPHERE


class World:
    """A PyBullet client with gravity, a ground plane and deterministic contact handling.

    Args:
        gui: connect with the OpenGL GUI (``render_mode="human"``) instead of ``DIRECT``.
        num_solver_iterations: PyBullet's constraint-solver iterations (its default is 50).
    """

    #: the client id of this process's GUI world, if one is open (PyBullet allows one GUI per process)
    _gui_client: int | None = None

    def __init__(self, gui: bool = False, num_solver_iterations: int = 50) -> None:
        self.client = -1
        if gui:
            check_display()
            if World._gui_client is not None and p.isConnected(World._gui_client):
                raise RuntimeError(
                    "render_mode='human': another env of this process has PyBullet's GUI open and PyBullet allows "
                    "one GUI per process; close() that env first, or use render_mode='rgb_array'"
                )
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("PyBullet could not open a physics client (GUI needs a display).")
        if gui:
            World._gui_client = self.client
        cid = self.client
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        p.setGravity(0, 0, -9.8, physicsClientId=cid)
        p.setTimeStep(SIM_TIMESTEP, physicsClientId=cid)
        # Sorted overlapping pairs make contact solving independent of insertion history,
        # which (with the park-step-restore reset below) makes reused worlds replay exactly.
        p.setPhysicsEngineParameter(
            numSolverIterations=num_solver_iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
        self.plane = p.loadURDF("plane.urdf", physicsClientId=cid)
        self._snapshot: int | None = None

    def add_marker(
        self, shape: int, rgba: tuple[float, float, float, float], **shape_kwargs: float | tuple[float, ...]
    ) -> int:
        """Add a visual-only body (no collision, no mass) used to show kinematic robots."""
        visual = p.createVisualShape(shape, rgbaColor=rgba, physicsClientId=self.client, **shape_kwargs)
        return p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=visual,
            basePosition=(0, 0, -10),
            physicsClientId=self.client,
        )

    def snapshot(self) -> None:
        """Save the current world as the state every :meth:`restore` returns to."""
        self._snapshot = p.saveState(physicsClientId=self.client)

    def restore(self, park_body: int | None = None) -> None:
        """Return to the snapshot, bit-identically whatever ran before.

        ``restoreState`` alone is history-dependent (cached contact manifolds survive it), so the
        body that touches the ground is first parked far away and the world stepped once, which
        drops every cached contact pair; then the snapshot is restored.
        """
        if self._snapshot is None:
            raise RuntimeError("World.restore() called before World.snapshot().")
        if park_body is not None:
            p.resetBasePositionAndOrientation(park_body, (0, 0, 1000.0), (0, 0, 0, 1), physicsClientId=self.client)
            p.stepSimulation(physicsClientId=self.client)
        p.restoreState(self._snapshot, physicsClientId=self.client)

    def step(self) -> None:
        p.stepSimulation(physicsClientId=self.client)

    @property
    def connected(self) -> bool:
        return self.client >= 0 and p.isConnected(self.client)

    def close(self) -> None:
        """Disconnect; calling it again is harmless."""
        if self.client >= 0 and p.isConnected(self.client):
            p.disconnect(self.client)
        if World._gui_client == self.client:
            World._gui_client = None
        self.client = -1


def check_display() -> None:
    """Raise a clear error where PyBullet's GUI cannot open: without an X display it would end the
    whole process (exit status 1, no Python exception) instead of raising."""
    if sys.platform != "linux":
        return  # macOS and Windows have a desktop session; PyBullet raises there if it cannot open
    display = os.environ.get("DISPLAY", "")
    hint = "use render_mode='rgb_array' (headless), or run under a display (e.g. xvfb-run)"
    if not display:
        raise RuntimeError(f"render_mode='human' needs a display and DISPLAY is not set: {hint}")
    local = re.fullmatch(r"(?:unix)?:(\d+)(?:\.\d+)?", display)
    if local and not os.path.exists(f"/tmp/.X11-unix/X{local.group(1)}"):
        raise RuntimeError(f"render_mode='human': no X server answers at DISPLAY={display}: {hint}")
