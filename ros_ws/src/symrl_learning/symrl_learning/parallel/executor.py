"""Where learning's independent runs are computed: the executor seam. No ROS.

Learning is many independent runs (SNGP runs per output, value-iteration
runs). Each goes through an executor's ``map_unordered(fn, jobs, shared)``,
which calls ``fn(job, **shared)`` for every job and yields the results as
they finish; ``shared`` holds what every job needs (training data, the
model). Results carry their own index, so callers order them and the
artifacts do not depend on the executor or on how many workers it has.

- ``InlineExecutor``: in this process, one job after another (``--jobs 1``);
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

import os
from concurrent.futures import as_completed
from typing import Callable, Iterable, Iterator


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


def make_executor(jobs: int | None):
    """The executor of ``--jobs N``: inline for 1, local worker processes otherwise (-1 or None: all cores)."""
    return InlineExecutor() if jobs == 1 else LocalExecutor(jobs)
