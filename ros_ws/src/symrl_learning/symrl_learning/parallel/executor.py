"""Where learning's independent runs are computed: the executor seam. No ROS.

Learning is many independent runs (SNGP runs per output, value-iteration
runs). Each goes through an executor's ``map_unordered(fn, jobs, shared)``,
which calls ``fn(job, **shared)`` for every job and yields the results as
they finish; ``shared`` holds what every job needs (training data, the
model). Results carry their own index, so callers order them and the
artifacts do not depend on the executor or on how many workers it has.

- ``InlineExecutor``: in this process, one job after another (``--jobs 1``);
- ``DaskExecutor``: the workers of a Dask cluster (``--scheduler tcp://HOST:PORT``
  to use a running one, ``--scheduler local:N`` to start a LocalCluster of N
  worker processes for the run). ``shared`` is scattered to every worker once;
  a job whose worker dies is run again on another (each job is seeded by its
  index, so the result is the same); a lost scheduler is an ``ExecutorError``.
- ``LocalExecutor``: worker processes on this machine (``--jobs N``), started
  at the first map and kept until ``close()`` (or the end of a ``with``
  block), so a learn run pays their start (imports, about 2 s) once. The
  shared data travels with each job, pickled through a pipe (tens of kB
  here). An exception in the caller, or Ctrl-C, stops it at once: queued jobs
  are dropped and busy workers killed (loky's executor does this through its
  public ``shutdown(kill_workers=True)``; the standard library's cannot before
  Python 3.14).
"""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import CancelledError, as_completed
from typing import Callable, Iterable, Iterator

log = logging.getLogger(__name__)


class InlineExecutor:
    """Every job in this process, in order."""

    n_workers = 1

    def map_unordered(self, fn: Callable, jobs: Iterable, shared: dict | None = None) -> Iterator:
        shared = shared or {}
        for job in jobs:
            yield fn(job, **shared)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _call(fn: Callable, job, shared: dict):
    return fn(job, **shared)


class LocalExecutor(InlineExecutor):
    """Worker processes on this machine."""

    def __init__(self, n_workers: int | None = None):
        if n_workers is None or n_workers < 1:
            n_workers = os.cpu_count() or 1
        self.n_workers = int(n_workers)
        self._pool = None

    def map_unordered(self, fn: Callable, jobs: Iterable, shared: dict | None = None) -> Iterator:
        jobs = list(jobs)
        if self.n_workers == 1 or len(jobs) <= 1:
            yield from super().map_unordered(fn, jobs, shared)
            return
        if self._pool is None:
            from loky import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=self.n_workers)
        finished = False
        try:
            futures = [self._pool.submit(_call, fn, job, shared or {}) for job in jobs]
            for future in as_completed(futures):
                yield future.result()
            finished = True
        finally:
            if not finished:
                # An error here or in the caller, Ctrl-C, or the caller closing this
                # generator early: stop now, and start afresh at the next map.
                self._pool.shutdown(wait=False, kill_workers=True)
                self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


class ExecutorError(RuntimeError):
    """The executor itself failed (a lost scheduler), not a job; the message says where."""


# Dask's defaults wake every worker and the scheduler many times a second for the dashboard's sake:
# the statistical profiler samples every thread's stack every 10 ms, the event loop checks its own
# health every 20 ms, the system monitor samples psutil every 500 ms, the memory monitor every 100 ms.
# Each wake takes the GIL from a run that is numpy calls on small arrays. Measured at the arm's demo
# preset (benchmarks/bench_scaleout.py): with the defaults, Dask cost 26 % (1 worker) and 40 % (2) of wall
# time against the embedded engine; with the profiler off, 14 % and 27 %; with the slower ticks below,
# a run's own CPU time still 10-25 % above the same run inline.
#
# That last gap is the nanny's MALLOC_TRIM_THRESHOLD_=65536 (set in every worker's environment before it
# starts). Setting any glibc malloc threshold by hand turns off glibc's moving mmap threshold, so every
# array of 128 KiB or more is a fresh mmap and munmap, and its pages fault in again each time. Measured
# with `perf stat` on one value-iteration run of the arm's demo preset (2026-12-17): 18.3 s and 51 000 page
# faults as it is, 22.4 s and 794 000 page faults with the nanny's variable. Dask sets it so that freed
# memory goes back to the system; a value-iteration worker here stays flat at about 290 MB without it
# (benchmarks/bench_scaleout.py prints each worker's peak). None unsets it (Dask's own convention), and the
# nanny's other variables (one BLAS thread per worker) stay.
#
# These settings change no result; they go to LocalCluster's workers (local:N); workers started by hand
# take them as DASK_* environment variables (worker_environment(); docs/howto/dask-cluster.md).
NANNY_ENVIRON = "distributed.nanny.pre-spawn-environ"
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    NANNY_ENVIRON + ".MALLOC_TRIM_THRESHOLD_": None,
}


def _dask_variable(key: str) -> str:
    return "DASK_" + key.upper().replace(".", "__").replace("-", "_")


def worker_environment() -> dict[str, str]:
    """WORKER_CONFIG as the DASK_* environment variables a worker started by hand reads.

    The nanny's variables go as one dict literal: Dask lower-cases the name of a DASK_* variable,
    and an environment variable's name is case-sensitive."""
    env, nanny = {}, {}
    for key, value in WORKER_CONFIG.items():
        if key.startswith(NANNY_ENVIRON + "."):
            nanny[key[len(NANNY_ENVIRON) + 1:]] = value
        else:
            env[_dask_variable(key)] = str(value)
    if nanny:
        env[_dask_variable(NANNY_ENVIRON)] = repr(nanny)
    return env


class DaskExecutor(InlineExecutor):
    """The workers of a Dask cluster: ``tcp://HOST:PORT`` (a running scheduler) or ``local:N``."""

    RETRIES = 3  # a job is given to another worker this many times when its worker dies

    def __init__(self, scheduler: str, connect_timeout_s: float = 10.0):
        import logging

        import dask
        from distributed import Client, LocalCluster

        self.address = scheduler
        self.cluster = None
        try:
            if scheduler.startswith("local:"):
                n = int(scheduler.split(":", 1)[1])
                if n < 1:
                    raise ValueError
                with dask.config.set(WORKER_CONFIG):
                    self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
                self.client = Client(self.cluster, set_as_default=False)
            else:
                self.client = Client(scheduler, timeout=f"{connect_timeout_s}s", set_as_default=False)
        except ValueError:
            raise ExecutorError(f"--scheduler {scheduler!r}: give tcp://HOST:PORT or local:N (N >= 1)") from None
        except OSError as err:  # includes timeouts of the connection
            raise ExecutorError(f"cannot reach the Dask scheduler at {scheduler}: {err}") from None
        workers = self.client.scheduler_info().get("workers", {})
        self.n_workers = max(1, sum(w.get("nthreads", 1) for w in workers.values()))

    @property
    def dashboard_link(self) -> str | None:
        try:
            return self.client.dashboard_link
        except Exception:  # noqa: BLE001 - no dashboard (bokeh missing): there is simply no link
            return None

    def map_unordered(self, fn: Callable, jobs: Iterable, shared: dict | None = None) -> Iterator:
        from distributed import as_completed as dask_completed

        jobs = list(jobs)
        futures = []
        finished = False
        try:
            # Once per worker, not once per job: the training data, the model. As one object: a
            # dict given to scatter would become one Dask key per entry, named by the entry
            # ('n_climbs', ...), which the next map's scatter would then overwrite.
            shared_ref = self._scatter(shared or {})
            futures = [self.client.submit(_call, fn, job, shared_ref, pure=False, retries=self.RETRIES)
                       for job in jobs]
            for future in dask_completed(futures, loop=self.client.loop):
                yield future.result()
            finished = True
        except (OSError, TimeoutError, CancelledError) as err:
            # A job's own exception propagates as it is; these mean the cluster went away.
            first_line = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise ExecutorError(f"lost the Dask scheduler at {self.address}: {first_line}") from None
        finally:
            if not finished and futures and self.client.status == "running":
                self.client.cancel(futures, force=True)  # Ctrl-C, an error, an early close

    def _scatter(self, shared: dict):
        """``shared`` on every worker, once; scattered again when a worker dies while it is sent.

        A worker killed during the broadcast fails the whole scatter with a closed stream (seen: a
        worker killed a second after a learn started), though the scheduler and the other workers
        are fine; its jobs would be retried, so the data must not end the learn either. A worker
        killed just before it can fail it with a KeyError of that worker's address, raised by the
        scheduler's replicate, which still listed the worker it had removed (seen 2026-12-18, the
        fault test's next map after its SIGKILL)."""
        for attempt in range(1, self.RETRIES + 2):
            try:
                (ref,) = self.client.scatter([shared], broadcast=True, hash=False)
                return ref
            except (OSError, TimeoutError, KeyError) as err:
                if attempt > self.RETRIES:
                    raise  # map_unordered says the cluster went
                why = (str(err).splitlines() or [type(err).__name__])[0]
                log.warning(f"Dask: the shared data did not reach every worker ({why}); sending it again")
                # The scheduler may drop the client's connection with the failed broadcast: the client
                # reconnects within a second or so, or the scheduler is gone.
                deadline = time.monotonic() + 5.0
                while self.client.status != "running" and time.monotonic() < deadline:
                    time.sleep(0.1)
                if self.client.status != "running":
                    raise
                time.sleep(0.5)  # let the scheduler notice the dead worker

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def make_executor(jobs: int | None = None, scheduler: str | None = None):
    """The executor of ``--jobs N`` (inline for 1, local worker processes otherwise; -1 or None: all
    cores), or of ``--scheduler ADDRESS`` (Dask)."""
    if scheduler:
        return DaskExecutor(scheduler)
    return InlineExecutor() if jobs == 1 else LocalExecutor(jobs)
