"""The Ray executor (:class:`RayExecutor`): join a running cluster or start a local one (extra
``ray``). See :mod:`chase_escape.runtime.executors` for the authentication mode."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

from chase_escape.core.records import Episode
from chase_escape.runtime.tasks import EpisodeTask, SerialExecutor, check_workers, run_tasks, split_into_chunks


class _RayWorker:
    """A persistent Ray actor: its envs live as long as it does, like a pool worker's."""

    def run(self, tasks: list[EpisodeTask]) -> list[Episode]:
        return run_tasks(tasks)


class RayExecutor(SerialExecutor):
    """``workers`` Ray actors fed chunks of episodes as they free up (``ray.util.ActorPool``).

    An actor that dies is restarted by Ray and its chunk re-run (``max_task_retries``).
    """

    def __init__(
        self,
        address: str | None = None,
        workers: int = 2,
        temp_dir: str | Path | None = None,
        max_retries: int = 3,
    ) -> None:
        address = address or os.environ.get("RAY_ADDRESS") or None  # Ray's own convention for joining
        ray = _import_ray(local=address is None)
        from ray.util import ActorPool

        self.workers = check_workers(workers)
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            if address is not None:
                ray.init(address=address, log_to_driver=False)
            else:
                root = _ray_temp_dir(temp_dir)
                ray.init(
                    num_cpus=self.workers,
                    include_dashboard=False,
                    log_to_driver=False,
                    _temp_dir=str(root.resolve()),
                    # Ray nices its workers to 15 by default; on a small machine they then lose the
                    # CPU to everything else (measured: ~10 % slower episodes).
                    _system_config={"worker_niceness": 0},
                )
            self._started = True
        actor = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=max_retries)(_RayWorker)
        self._actors = [actor.remote() for _ in range(self.workers)]
        self._pool = ActorPool(self._actors)

    def map(self, tasks: list[EpisodeTask]) -> list[Episode]:
        chunks = split_into_chunks(list(tasks), self.workers * 4)
        return [ep for chunk in self._pool.map(lambda a, c: a.run.remote(c), chunks) for ep in chunk]

    def call(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        remote = self._ray.remote(num_cpus=1, max_retries=3)(fn)
        return self._ray.get([remote.remote(item) for item in items])

    def close(self) -> None:
        for a in getattr(self, "_actors", []):
            self._ray.kill(a)
        self._actors = []
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False


def _import_ray(local: bool):
    """Import Ray; before the first import for a local start, turn token auth off unless the user
    chose a mode (Ray reads ``RAY_AUTH_MODE`` at import: later changes leave driver and cluster
    in different modes)."""
    if local and "ray" not in sys.modules:
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    try:
        import ray
    except ImportError as exc:
        raise ImportError("RayExecutor needs Ray: pip install 'chase_escape[ray]'") from exc
    return ray


# Ray puts AF_UNIX sockets ~60 characters below its temp dir, and such paths may not exceed 107 bytes.
_RAY_MAX_TEMP_DIR = 45


def _ray_temp_dir(temp_dir: str | Path | None) -> Path:
    """Ray's temp dir: ``temp_dir`` itself, or, when its path is too long for Ray's sockets, a short
    folder under the system temp dir that ``temp_dir/ray_tmp`` links to."""
    if temp_dir is None:
        return Path(tempfile.mkdtemp(prefix="ce-ray-"))
    root = Path(temp_dir).resolve()
    root.mkdir(parents=True, exist_ok=True)
    if len(str(root)) <= _RAY_MAX_TEMP_DIR:
        return root
    short = Path(tempfile.mkdtemp(prefix="ce-ray-"))
    link = root / "ray_tmp"
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(short, target_is_directory=True)
    return short
