"""Where episodes run: in this process, in a local process pool (the default), or on Ray.

Every executor maps a list of :class:`EpisodeTask` to a list of :class:`~chase_escape.records.Episode`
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

import numbers
import os
import sys
import tempfile
import time
import warnings
from collections import OrderedDict
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol

from .keywords import EXECUTORS
from .pettingzoo_env import ChaseEscapeEnv
from .records import Episode, EpisodeSpec
from .rollouts import rollout


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run: ``rollout(env(**env_kwargs), episode, record=..., obs_stats=...)``."""

    env_kwargs: dict[str, Any]
    episode: EpisodeSpec
    record: bool = False
    obs_stats: bool = False
    #: run with the other batchable tasks of its chunk in one array-stepped game (kinematic chasers
    #: only; see :mod:`chase_escape.batched`); ``False`` forces the single-env loop
    batched: bool = True

    def batch_key(self) -> str | None:
        """Tasks with equal keys can share one :func:`chase_escape.batched.rollout_batch`; ``None``:
        this task runs on its own."""
        from .batched import is_batchable

        e = self.episode
        if not self.batched or self.record or not is_batchable(self.env_kwargs):
            return None
        if e.options and set(e.options) - {"d_min"}:
            return None
        return repr((sorted(self.env_kwargs.items()), e.symmetry_weight, self.obs_stats, e.escapee_timeout))


_ENV_CACHE: OrderedDict[str, Any] = OrderedDict()
_ENV_CACHE_SIZE = 4


def _cached_env(env_kwargs: dict[str, Any]) -> ChaseEscapeEnv:
    key = repr(sorted(env_kwargs.items()))
    env = _ENV_CACHE.get(key)
    if env is None:
        env = ChaseEscapeEnv(**env_kwargs)
        _ENV_CACHE[key] = env
        if len(_ENV_CACHE) > _ENV_CACHE_SIZE:
            _ENV_CACHE.popitem(last=False)[1].close()
    else:
        _ENV_CACHE.move_to_end(key)
    return env


def run_task(task: EpisodeTask) -> Episode:
    """Run one task on this process's cached env."""
    env = _cached_env(task.env_kwargs)
    return rollout(env, task.episode, record=task.record, obs_stats=task.obs_stats)


def run_tasks(tasks: list[EpisodeTask]) -> list[Episode]:
    """Run tasks in order: the batchable ones together (one batch per key), the rest one by one."""
    from .batched_rollout import rollout_batch

    out: list[Episode | None] = [None] * len(tasks)
    batches: dict[str, list[int]] = {}
    for i, task in enumerate(tasks):
        key = task.batch_key()
        if key is None:
            out[i] = run_task(task)
        else:
            batches.setdefault(key, []).append(i)
    for rows in batches.values():
        batch = [tasks[i] for i in rows]
        first, specs = batch[0], [t.episode for t in batch]
        episodes = rollout_batch(first.env_kwargs, [e.chaser for e in specs], [e.escapee for e in specs],
                                 [e.seed for e in specs], [e.options for e in specs], specs[0].symmetry_weight,
                                 first.obs_stats, specs[0].escapee_timeout)  # fmt: skip
        for i, episode in zip(rows, episodes):
            out[i] = episode
    return out  # type: ignore[return-value]


def _chunks(tasks: list[EpisodeTask], n: int) -> list[list[EpisodeTask]]:
    """At most ``n`` consecutive chunks of near-equal size (a few per worker balances the load)."""
    size = max(1, -(-len(tasks) // n))
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


class Executor(Protocol):
    workers: int

    def map(self, tasks: list[EpisodeTask]) -> list[Episode]: ...

    def call(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]: ...

    def close(self) -> None: ...


class SerialExecutor:
    workers = 1

    def map(self, tasks: list[EpisodeTask]) -> list[Episode]:
        return run_tasks(list(tasks))

    def call(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        """``[fn(item) for item in items]``: any work, not only episodes (e.g. grid-search trials)."""
        return [fn(item) for item in items]

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class ProcessExecutor(SerialExecutor):
    """A local pool of ``workers`` processes (spawned: no PyBullet or torch state is forked)."""

    def __init__(self, workers: int = 2, max_restarts: int = 3, chunks_per_worker: int = 4) -> None:
        self.workers, self.max_restarts, self.chunks_per_worker = (
            _check_workers(workers),
            max_restarts,
            chunks_per_worker,
        )
        self.restarts = 0
        self._pool: ProcessPoolExecutor | None = None

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            import multiprocessing as mp

            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=mp.get_context("spawn"), initializer=_die_with_parent, initargs=(os.getpid(),)
            )
            # When a worker dies, the pool's manager thread joins the task queue's feeder thread,
            # which may be blocked writing a task into a pipe no worker reads any more: the manager,
            # and with it the interpreter's exit, then hang for ever (CPython 3.11; seen as a test
            # run that never exited). Told before its feeder starts, the queue is never joined.
            queue = getattr(self._pool, "_call_queue", None)
            if queue is not None:
                queue.cancel_join_thread()
        return self._pool

    def worker_pids(self) -> list[int]:
        """PIDs of the live worker processes (for monitoring, and for the fault-tolerance test)."""
        pool = self._pool
        return [] if pool is None else list(getattr(pool, "_processes", {}) or {})

    def map(self, tasks: list[EpisodeTask]) -> list[Episode]:
        tasks = list(tasks)
        # batched episodes take near-equal time: one chunk per worker makes the biggest batches
        per_worker = 1 if tasks and all(t.batch_key() is not None for t in tasks) else self.chunks_per_worker
        chunks = _chunks(tasks, self.workers * per_worker)
        return [ep for chunk in self.call(run_tasks, chunks) for ep in chunk]

    def call(self, fn: Callable[[Any], Any], items: list[Any]) -> list[Any]:
        """``[fn(item) for item in items]`` on the workers, in order; ``fn`` must be importable.
        Items whose worker died are re-run on a rebuilt pool."""
        pending = dict(enumerate(items))
        results: dict[int, Any] = {}
        while pending:
            pool = self._ensure_pool()
            futures = {i: pool.submit(fn, item) for i, item in pending.items()}
            broken = False
            try:
                for i, fut in futures.items():
                    try:
                        results[i] = fut.result()
                        del pending[i]
                    except BrokenProcessPool:
                        broken = True
            except BaseException:  # Ctrl-C, SIGTERM or a task's error: nobody will wait for the rest
                self.terminate()
                raise
            if broken:
                self._restart()
        return [results[i] for i in range(len(items))]

    def terminate(self) -> None:
        """Kill the workers now (their running tasks are lost) and drop the pool."""
        pool, self._pool = self._pool, None
        if pool is not None:
            _kill_workers(pool)
            pool.shutdown(wait=False, cancel_futures=True)

    def _restart(self) -> None:
        self.restarts += 1
        if self.restarts > self.max_restarts:
            raise RuntimeError(f"ProcessExecutor: workers died {self.restarts} times; giving up")
        warnings.warn("ProcessExecutor: a worker died; restarting the pool and re-running its tasks", stacklevel=3)
        self.terminate()

    def close(self, timeout: float = 10.0) -> None:
        """Stop the workers: they get ``timeout`` seconds to exit, then are killed, so that closing
        after an interrupt (when a worker or the pool's own bookkeeping may hang) cannot hang."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + timeout
        for proc in procs:
            proc.join(max(0.0, deadline - time.monotonic()))
        if any(proc.is_alive() for proc in procs):
            _kill_workers(pool)


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """SIGKILL the pool's live workers (its task queue is never joined: ``_ensure_pool``)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.kill()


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

        self.workers = _check_workers(workers)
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
        chunks = _chunks(list(tasks), self.workers * 4)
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


def _check_workers(workers: Any) -> int:
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
    return int(workers)


def _die_with_parent(parent: int) -> None:
    """Pool worker initializer: ask Linux to SIGKILL this worker when its parent dies, so that a
    killed trainer leaves no workers (nor, once they are gone, multiprocessing's resource tracker)."""
    import ctypes
    import signal

    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:
            pass
        if os.getppid() != parent:  # the parent died before prctl took effect
            os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle, once


def make_executor(kind: str = "pool", workers: int = 2, **kwargs: Any) -> SerialExecutor:
    """``"serial"``, ``"pool"`` (default) or ``"ray"``."""
    if kind == "serial":
        return SerialExecutor()
    if kind == "pool":
        return ProcessExecutor(workers=workers, **kwargs)
    if kind == "ray":
        return RayExecutor(workers=workers, **kwargs)
    raise ValueError(f"executor: expected one of {EXECUTORS}, got {kind!r}")
