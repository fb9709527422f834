"""Where episodes run: in this process, in a local process pool (the default), or on Ray.

Every executor maps a list of :class:`EpisodeTask` to a list of :class:`~chase_escape.core.records.Episode`
in the same order. A task holds everything its episode depends on (env keywords, both policies, the
seed), and a reset env replays bit-identically whatever it ran before, so the same tasks give the
same episodes on every executor and worker count. Each worker keeps its envs (one PyBullet
client each) across tasks.

- ``SerialExecutor()``: in this process.
- ``ProcessExecutor(workers=2)``: a ``concurrent.futures`` pool of spawned processes. A worker
  that dies (even by SIGKILL) breaks the pool; the pool is rebuilt and the unfinished tasks are
  re-run, up to ``max_restarts`` times. Workers die with their parent (Linux's parent-death
  signal), however it ends, and an interrupted ``map`` (Ctrl-C, SIGTERM, an error) kills them at
  once instead of waiting for their tasks.
- ``RayExecutor(address=None, workers=2, temp_dir=...)``: ``address="auto"`` or ``"host:port"``
  (or the ``RAY_ADDRESS`` variable, which is how the CLI trainers join one) joins a running
  cluster, in whatever auth mode the user set for it; otherwise a local Ray is started on demand
  with its temp dir inside ``temp_dir`` (linked from there to a short path when ``temp_dir`` is too
  long for Ray's sockets) (extra ``ray``). Ray re-runs the tasks of a dead worker itself.

Ray's authentication mode (``RAY_AUTH_MODE``, token by default since Ray 2.60) is read once, when
``ray`` is imported, and the driver and the cluster it starts must agree on it. So a local start
sets ``RAY_AUTH_MODE=disabled`` (nothing written under ``~/.ray``) only when ``ray`` is not
imported yet and the user set no mode; when ``ray`` was imported first, the local cluster simply
runs in the driver's mode (with token mode, Ray creates ``~/.ray/auth_token``). Nothing here sets
the mode after the import: that is what broke Ray 2.61 (``AuthenticationError``).
"""

from __future__ import annotations

from typing import Any

from chase_escape.core.keywords import EXECUTORS
from chase_escape.runtime.pool import ProcessExecutor
from chase_escape.runtime.ray_executor import RayExecutor
from chase_escape.runtime.tasks import EpisodeTask, Executor, SerialExecutor, run_task, run_tasks


def make_executor(kind: str = "pool", workers: int = 2, **kwargs: Any) -> SerialExecutor:
    """``"serial"``, ``"pool"`` (default) or ``"ray"``."""
    if kind == "serial":
        return SerialExecutor()
    if kind == "pool":
        return ProcessExecutor(workers=workers, **kwargs)
    if kind == "ray":
        return RayExecutor(workers=workers, **kwargs)
    raise ValueError(f"executor: expected one of {EXECUTORS}, got {kind!r}")


__all__ = [
    "EXECUTORS",
    "EpisodeTask",
    "Executor",
    "ProcessExecutor",
    "RayExecutor",
    "SerialExecutor",
    "make_executor",
    "run_task",
    "run_tasks",
]
