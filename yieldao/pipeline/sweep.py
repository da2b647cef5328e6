"""Resumable parameter sweeps: serial, local processes, or a running Dask cluster.

A sweep is a list of hashable, frozen scenario objects and a pure function
``compute(scenario) -> dict[str, ndarray]``. Each finished scenario is written at once,
atomically, to ``<out>/<label>-<key>.npz`` where ``key`` is the content key of the
scenario (:func:`yieldao._io.content_key`: every field plus the package version); a rerun
loads what is there (the key stored in the file must match) and computes only the rest.
Because ``compute`` is pure and results are stored exactly, the numbers are identical
whichever way the sweep runs.

Execution: ``scheduler=None`` or ``"serial"`` (default), ``"processes"`` (a local
``ProcessPoolExecutor`` with ``n_workers``, :func:`process_pool`), ``"auto"`` (processes
on a multi-core machine), an open ``concurrent.futures.Executor`` (shared with other work
of the caller, left open), or the address of a running Dask scheduler
(``"tcp://host:8786"``) or a ``distributed.Client``.
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import sys
from pathlib import Path

from tqdm.auto import tqdm

from .._io import content_key
from .._pool import (init_worker, one_blas_thread, process_pool, resolve_scheduler,
                     reuse_freed_memory)
from ..errors import InputError
from .store import ProductStore

__all__ = ["scenario_label", "run_sweep", "check_scheduler", "check_scheduler_reachable",
           "process_pool",
           "resolve_scheduler", "one_blas_thread", "reuse_freed_memory", "init_worker"]


def _key(scenario) -> str:
    """Content key of a scenario; objects may define ``cache_key()`` to exclude fields
    that do not change the result (e.g. a cache directory)."""
    return scenario.cache_key() if hasattr(scenario, "cache_key") else content_key(scenario)


def scenario_label(scenario) -> str:
    """Short file-name-safe label of a scenario (its ``label()`` or its field values)."""
    if callable(getattr(scenario, "label", None)):
        label = scenario.label()
        return "".join(c if c.isalnum() or c in "-_.+" else "-" for c in label)[:80]
    if dataclasses.is_dataclass(scenario):
        parts = [str(getattr(scenario, f.name)) for f in dataclasses.fields(scenario)][:5]
    else:
        parts = [str(scenario)]
    label = "_".join(parts)
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in label)[:80]


#: The schedulers given by name (:func:`run_sweep`).
LOCAL_SCHEDULERS = ("serial", "auto", "processes")
#: The address schemes of a Dask scheduler.
DASK_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://")


def _host_port(address: str):
    """(host, port) of a ``tcp://`` / ``tls://`` address, or an InputError."""
    from urllib.parse import urlsplit
    try:
        parts = urlsplit(address)
        host, port = parts.hostname, parts.port
    except ValueError:            # "tcp://[::1", a port out of 0-65535 or not a number
        host = port = None
    if not host or not port or any(c.isspace() for c in host):
        raise InputError(f"scheduler address {address!r} must look like tcp://host:port "
                         "(port 1-65535)")
    return host, port


def check_scheduler(scheduler: str) -> str:
    """``scheduler`` if it is one of :data:`LOCAL_SCHEDULERS` or a well-formed Dask
    address (``tcp://host:port`` with a port in 1-65535, ``tls://``, ``inproc://``,
    ``ucx://``), else an :class:`InputError` naming the allowed forms. The form only: see
    :func:`check_scheduler_reachable` for whether a scheduler answers there."""
    text = str(scheduler).strip()
    if text in LOCAL_SCHEDULERS:
        return text
    if not text.startswith(DASK_SCHEMES):
        raise InputError(f"scheduler {text!r} must be 'serial', 'auto', 'processes' or a "
                         "Dask address such as tcp://127.0.0.1:8786")
    if text.startswith(("tcp://", "tls://")):
        _host_port(text)
    return text


def check_scheduler_reachable(address: str, timeout_s: float) -> None:
    """Fail fast, before any work, when no Dask scheduler answers at a ``tcp://`` or
    ``tls://`` ``address``: one TCP connect within ``timeout_s`` (a refused port or an
    unknown host, named by its reason), then a client opened and closed (a service that
    is not a Dask scheduler, :func:`_open_client`). Other values return at once."""
    import socket
    if not str(address).startswith(("tcp://", "tls://")):
        return
    host, port = _host_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address} within "
                         f"{timeout_s:g} s ({exc.strerror or exc}); start it with "
                         "`dask scheduler` or drop --scheduler to run serially") from None
    _open_client(address, timeout_s).close()


def _open_client(address: str, timeout_s: float):
    """A ``distributed.Client`` of the scheduler at ``address``, or an InputError: a
    refused or silent port (OSError, TimeoutError), and a service that is not a Dask
    scheduler, whose answer distributed reads as a frame length (measured: MemoryError
    "Unable to allocate 3.07 EiB"), are the user's input, not a bug."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover
        raise InputError("a Dask scheduler needs the 'distributed' package") from exc
    try:
        return Client(address, timeout=timeout_s)
    except Exception as exc:
        raise InputError(f"cannot connect to the Dask scheduler at {address} within "
                         f"{timeout_s:g} s: {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]} (is a Dask scheduler "
                         "listening there? start one with `dask scheduler`)") from None


def _submit_all(todo, compute, scheduler, n_workers, connect_timeout_s=10.0):
    """Yield (scenario, result) as they complete."""
    scheduler = resolve_scheduler(scheduler)
    if scheduler in (None, "serial"):
        for sc in todo:
            yield sc, compute(sc)
        return
    if isinstance(scheduler, cf.Executor):        # the caller's pool: left open
        futures = {scheduler.submit(compute, sc): sc for sc in todo}
        try:
            for fut in cf.as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:                       # Ctrl-C: drop what has not started
                fut.cancel()
            raise
        return
    if scheduler == "processes":
        pool = process_pool(n_workers)
        try:
            futures = {pool.submit(compute, sc): sc for sc in todo}
            for fut in cf.as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)   # Ctrl-C: do not wait for all
            raise
        pool.shutdown(wait=True)
        return
    own = isinstance(scheduler, str)
    if own:
        check_scheduler(scheduler)
        client = _open_client(scheduler, connect_timeout_s)
    else:
        client = scheduler
    from distributed import as_completed
    try:
        futures = client.map(compute, todo, pure=False)
        owner = {f.key: sc for f, sc in zip(futures, todo)}
        for fut in as_completed(futures):
            yield owner[fut.key], fut.result()
    finally:
        if own:
            client.close()


def run_sweep(scenarios, compute, out_dir, *, scheduler=None, n_workers: int | None = None,
              progress: bool = True, desc: str = "scenarios",
              connect_timeout_s: float = 10.0) -> dict:
    """Evaluate ``compute`` on every scenario, saving each result as it completes.

    Parameters
    ----------
    scenarios : sequence of frozen dataclasses (or other content-hashable values)
    compute : callable
        Pure, picklable (module-level) function returning a dict of numpy arrays.
    out_dir : path
    scheduler : None, "serial", "auto" (processes on a multi-core machine, else serial),
        "processes", an open concurrent.futures.Executor, a Dask address, or a
        distributed.Client
    n_workers : int, optional
        Local processes (``scheduler="processes"``).
    progress : bool
        Show a tqdm bar of scenarios done / total.
    connect_timeout_s : float
        Seconds to wait for a Dask scheduler given by address (fail fast otherwise).

    Returns
    -------
    dict
        scenario -> result dict (loaded from disk for those already done).
    """
    scenarios = list(scenarios)
    if n_workers is not None and (isinstance(n_workers, bool) or int(n_workers) < 1):
        raise InputError(f"n_workers = {n_workers!r} must be an integer >= 1")
    if not 0 < connect_timeout_s < float("inf"):
        raise InputError(f"connect_timeout_s = {connect_timeout_s!r} must be finite and > 0 "
                         "[s]")
    if len(set(map(_key, scenarios))) != len(scenarios):
        raise InputError("the sweep lists the same scenario twice")
    if isinstance(scheduler, str) and scheduler.startswith(("tcp://", "tls://")):
        check_scheduler_reachable(scheduler, connect_timeout_s)   # before any bar or file
    cache = ProductStore(out_dir)
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    results, todo = {}, []
    for sc in scenarios:
        got = cache.get(scenario_label(sc), _key(sc))
        if got is None:
            todo.append(sc)
        else:
            results[sc] = got
    bar = tqdm(total=len(scenarios), initial=len(results), desc=desc, disable=not progress,
               unit="scenario")
    try:
        for sc, res in _submit_all(todo, compute, scheduler, n_workers, connect_timeout_s):
            cache.put(scenario_label(sc), _key(sc), res)
            results[sc] = res
            bar.update(1)
    except KeyboardInterrupt:
        bar.close()
        left = [scenario_label(sc) for sc in scenarios if sc not in results]
        print(f"\n{desc}: interrupted with {len(results)} of {len(scenarios)} done (saved in "
              f"{out_dir}); not done: {', '.join(left[:5])}{' ...' if len(left) > 5 else ''}."
              " Rerun the same command to resume from there.", file=sys.stderr)
        raise
    finally:
        bar.close()
    return {sc: results[sc] for sc in scenarios}
