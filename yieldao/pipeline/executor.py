"""Where the demo's pieces run and how long they take: the shared process pool
(:class:`Jobs`), the stage clock and progress bar (:class:`StageClock`), joined
futures (:class:`Joined`) and the one table writer (:func:`write_table`)."""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import time
from pathlib import Path

import pandas as pd
from tqdm.auto import tqdm

from .._io import atomic_path
from .._pool import process_pool, resolve_scheduler

__all__ = ["Jobs", "StageClock", "Joined", "write_table", "thread_map"]


class Jobs:
    """Where the demo's independent pieces run: one process pool shared by every stage
    when the scheduler resolves to local processes ("auto" on a multi-core machine), else
    in this process at submission (serial; a Dask address takes the contrast sweep only).
    Every piece is a pure function of its inputs with its products cached by content, so
    the numbers are the same whichever way they run (``results.json`` of a serial and a
    pooled demo compared equal key for key; the sweep runner's own test compares serial,
    own-pool and shared-pool results bit for bit)."""

    def __init__(self, scheduler, n_workers):
        sched = resolve_scheduler(scheduler)
        self.pool = process_pool(n_workers) if sched == "processes" else None
        #: what the contrast sweep runs on: the shared pool, or the scheduler as given
        self.sweep = self.pool if self.pool is not None else sched

    def submit(self, fn, *args, **kw) -> cf.Future:
        if self.pool is not None:
            return self.pool.submit(fn, *args, **kw)
        done = cf.Future()
        done.set_result(fn(*args, **kw))
        return done

    def close(self, failed: bool):
        if self.pool is not None:
            self.pool.shutdown(wait=not failed, cancel_futures=failed)


class StageClock:
    """Progress bars per stage and wall-time bookkeeping."""

    def __init__(self, progress: bool, n_stages: int = 5):
        self.bar = tqdm(total=n_stages, desc="yieldao demo", unit="stage",
                        disable=not progress)
        self.times = {}
        self.t0 = time.perf_counter()

    def done(self, name):
        now = time.perf_counter()
        self.times[name] = now - self.t0
        self.t0 = now
        self.bar.set_postfix_str(name)
        self.bar.update(1)

    def close(self):
        self.bar.close()


class Joined:
    """The (summary, allocations) of several :func:`run_yields_cached` futures, one per
    floor fraction, concatenated in their order (a future's ``result()``)."""

    def __init__(self, futures):
        self.futures = list(futures)

    def result(self):
        parts = [f.result() for f in self.futures]
        return (pd.concat([p[0] for p in parts], ignore_index=True),
                pd.concat([p[1] for p in parts], ignore_index=True))


@contextlib.contextmanager
def thread_map(n_workers: int | None = None):
    """A ``map`` over ``n_workers`` threads (default: the machine's cores), for work whose
    compiled kernels release the GIL (the yield scenarios' completeness curves,
    :func:`yieldao.yields.scenarios.run_scenarios`): no pickling, the inputs shared. One
    worker is the builtin ``map``."""
    n = int(n_workers or os.cpu_count() or 1)
    if n <= 1:
        yield map
        return
    with cf.ThreadPoolExecutor(n) as pool:
        yield pool.map


def write_table(df: pd.DataFrame, path: Path):
    """Write ``df`` atomically with 6 significant digits (tables for people)."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.6g")
