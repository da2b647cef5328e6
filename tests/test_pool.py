"""The local process pools (yieldao._pool): start method, workers' set-up, and the
command line's early start of the fork server."""
import multiprocessing
import os
import sys

import pytest

from yieldao import _pool
from yieldao.cli import runs_local_pool


def _worker_state():
    from threadpoolctl import threadpool_info
    return {"pipeline_loaded_before_job": _LOADED_AT_IMPORT,
            "blas_threads": sorted({i["num_threads"] for i in threadpool_info()
                                    if i["user_api"] == "blas"}),
            "openblas_env": os.environ.get("OPENBLAS_NUM_THREADS"),
            "pid": os.getpid()}


# evaluated when a worker imports this module to run _worker_state: was the pipeline
# already imported (preloaded by the fork server) before the job's own imports?
_LOADED_AT_IMPORT = "yieldao.pipeline.demo" in sys.modules


def test_workers_start_with_the_stages_imported_and_one_blas_thread():
    with _pool.process_pool(2) as pool:
        states = [f.result() for f in [pool.submit(_worker_state) for _ in range(4)]]
    assert {s["pid"] for s in states} - {os.getpid()}
    for s in states:
        assert s["blas_threads"] in ([], [1])
        assert s["openblas_env"] == "1"
        if "forkserver" in multiprocessing.get_all_start_methods():
            assert s["pipeline_loaded_before_job"], "the fork server did not preload"


def test_worker_context_is_forkserver_where_available():
    ctx = _pool.worker_context()
    expected = ("forkserver" if "forkserver" in multiprocessing.get_all_start_methods()
                else "spawn")
    assert ctx.get_start_method() == expected


def test_starting_the_server_leaves_the_environment_as_it_was(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    _pool.start_worker_server()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"
    assert "OMP_NUM_THREADS" not in os.environ


@pytest.mark.parametrize("argv, expected", [
    (["demo"], True),
    (["demo", "--out", "x"], True),
    (["--debug", "demo"], True),
    (["demo", "--scheduler", "serial"], False),
    (["demo", "--scheduler=serial"], False),
    (["demo", "--scheduler", "tcp://host:8786"], False),
    (["demo", "--scheduler", "processes"], True),
    (["contrast", "--out", "x"], False),
    (["config"], False),
    ([], False),
])
def test_which_command_lines_start_the_pool_server(argv, expected, monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert runs_local_pool(argv) is expected


def test_auto_scheduler_on_one_core_starts_no_server(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert not runs_local_pool(["demo"])
    assert runs_local_pool(["demo", "--scheduler", "processes"])


def test_a_server_that_cannot_start_leaves_spawn(monkeypatch):
    """The fork server needs a Unix socket in the temporary directory; without one the
    pools fall back to "spawn" instead of failing."""
    from multiprocessing import forkserver

    def no_socket():
        raise PermissionError(13, "read-only temporary directory")
    monkeypatch.setattr(forkserver, "ensure_running", no_socket)
    assert _pool.start_worker_server() is False
    with _pool.process_pool(1) as pool:
        assert pool._mp_context.get_start_method() == "spawn"
        assert pool.submit(os.getpid).result() != os.getpid()
