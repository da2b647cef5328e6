"""Local process pools of the package's sweeps and of the demo, and their workers' set-up.

This module imports only the standard library and ``threadpoolctl``, so that the command
line can start the workers' server (:func:`start_worker_server`) before it imports the
package's numerical modules itself: the server then imports them on the second core
while the command does the same on the first.

Start method: "forkserver" where the platform has it (Linux, macOS), else "spawn".

* Not the POSIX default "fork": the parent may hold threads (BLAS, and JAX when yippy was
  imported) that a forked child would inherit half-locked.
* The fork server is a fresh interpreter (started like a "spawn" child, with one BLAS
  thread, so it runs no thread of its own), which imports :data:`WORKER_MODULES` once;
  each worker is then a fork of that single-threaded server, so it starts with every
  module imported. With "spawn" each worker imported them again: 5-7 s of CPU per
  worker on the demo's 2-vCPU machine.
* As with "spawn", a worker gets the parent's ``sys.path`` and working directory at its
  start; unlike it, its environment variables are those of the server, i.e. of the
  parent when the server started (its first pool, or :func:`start_worker_server`).
"""
from __future__ import annotations

import concurrent.futures as cf
import ctypes
import multiprocessing
import os

from threadpoolctl import threadpool_limits

__all__ = ["WORKER_MODULES", "DEFAULT_SCHEDULER", "resolve_scheduler", "worker_context",
           "start_worker_server", "process_pool", "one_blas_thread", "reuse_freed_memory",
           "init_worker"]

#: Where the demo runs its pieces unless told otherwise (``DemoSettings.scheduler``, the
#: ``--scheduler`` option of ``yieldao demo``): see :func:`resolve_scheduler`.
DEFAULT_SCHEDULER = "auto"

#: Modules the fork server imports for its workers: every stage and the pipeline that
#: composes them (what the demo's jobs need), and the parent's main module, as
#: multiprocessing does by default.
WORKER_MODULES = ("__main__", "yieldao.pipeline")

#: Environment variables that set the thread count of BLAS/OpenMP libraries loaded later.
_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: glibc ``mallopt`` parameters (malloc.h) and the values :func:`reuse_freed_memory` sets.
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4
_TRIM_THRESHOLD_BYTES = 1 << 30


def resolve_scheduler(scheduler):
    """``"auto"`` -> ``"processes"`` on a multi-core machine, else None (serial); any
    other value unchanged."""
    if isinstance(scheduler, str) and scheduler == "auto":
        return "processes" if (os.cpu_count() or 1) > 1 else None
    return scheduler


def worker_context():
    """The multiprocessing context of :func:`process_pool` (module notes): "forkserver",
    preloading :data:`WORKER_MODULES`, where available, else "spawn"."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    # process-wide setting; it applies when the server starts (a running one keeps its own)
    ctx.set_forkserver_preload(list(WORKER_MODULES))
    return ctx


def start_worker_server() -> bool:
    """Start the fork server of :func:`process_pool` now, in the background, if the
    platform has one (returns False where it has not; nothing is started then).

    The command line calls this first for commands that run a pool (``yieldao demo``),
    so that the server's imports overlap the command's own: measured on the cold demo
    (2 vCPUs), the first worker job started ~6 s sooner. A server with no pool to serve
    costs one background import and ends with the process. Returns False too when the
    server cannot start (it needs a Unix socket in the temporary directory): the pools
    then use "spawn".
    """
    ctx = worker_context()
    if ctx.get_start_method() != "forkserver":
        return False
    # POSIX-only in use: imported here, so that this module imports on every platform
    from multiprocessing import forkserver

    # the server inherits this environment: one BLAS thread, so that it holds no thread
    # when it forks (its workers set the same in init_worker); restored at once
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    os.environ.update({name: "1" for name in _THREAD_VARIABLES})
    try:
        forkserver.ensure_running()
    except OSError:          # no socket here (e.g. a read-only temporary directory)
        return False
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
    return True


def one_blas_thread():
    """Limit this process's BLAS/OpenMP libraries to one thread (the initializer of
    :func:`process_pool`'s workers): those already loaded through ``threadpoolctl``, those
    loaded later through the environment variables (this worker's own environment).

    Parallelism comes from the processes; BLAS threads on top oversubscribe the cores and
    OpenBLAS's idle threads spin. Measured on the cold demo (2 vCPUs): 287 s wall and 519 s
    of user CPU with the default threads, 213 s and 343 s with one thread each.
    """
    for name in _THREAD_VARIABLES:
        os.environ[name] = "1"
    threadpool_limits(1)


def reuse_freed_memory() -> bool:
    """Keep the memory this process frees for its next arrays instead of returning it to
    the system (glibc ``mallopt``: no ``mmap`` for large blocks, trim above 1 GiB); an
    initializer of :func:`process_pool`'s workers. Returns False where the C library has
    no ``mallopt`` (nothing is changed there).

    The pieces allocate and free arrays of 10-100 MB thousands of times (the yield
    photometry of millions of planets). glibc serves every block above 32 MiB by a fresh
    ``mmap`` and unmaps it when freed, so each new array is paid again in page faults,
    and page faults are dear in a virtual machine. Measured on the demo's revisit yield
    run (2-vCPU VM, alone): 13.3 s user + 10.3 s system CPU by default, 12.0 s + 5.5 s
    with this (228k -> 102k page faults), the same peak RSS (3.7 GB). The cost: a worker
    keeps its largest heap until the pool closes. It changes no number.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError, TypeError):   # no C library or no mallopt
        return False
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD,
                                                          _TRIM_THRESHOLD_BYTES))


def init_worker():
    """Initializer of :func:`process_pool`'s workers: :func:`one_blas_thread` and
    :func:`reuse_freed_memory`."""
    one_blas_thread()
    reuse_freed_memory()


def process_pool(n_workers: int | None = None) -> cf.ProcessPoolExecutor:
    """A local process pool of ``n_workers`` (None: every core) started by
    :func:`worker_context` (module notes; "spawn" when the fork server cannot start).
    Each worker uses one BLAS thread and reuses the memory it frees (:func:`init_worker`)."""
    ctx = worker_context()
    # no-op when the server runs already; "spawn" when it cannot start
    if ctx.get_start_method() == "forkserver" and not start_worker_server():
        ctx = multiprocessing.get_context("spawn")
    return cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx,
                                  initializer=init_worker)
