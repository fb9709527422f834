"""The local process pool executor (:class:`ProcessExecutor`, the default): spawned workers that die
with their parent and a pool rebuilt when one dies. See :mod:`chase_escape.runtime.executors`."""

from __future__ import annotations

import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable

from chase_escape.core.records import Episode
from chase_escape.runtime.tasks import EpisodeTask, SerialExecutor, check_workers, run_tasks, split_into_chunks


class ProcessExecutor(SerialExecutor):
    """A local pool of ``workers`` processes (spawned: no PyBullet or torch state is forked)."""

    def __init__(self, workers: int = 2, max_restarts: int = 3, chunks_per_worker: int = 4) -> None:
        self.workers, self.max_restarts, self.chunks_per_worker = (
            check_workers(workers),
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
        chunks = split_into_chunks(tasks, self.workers * per_worker)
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
