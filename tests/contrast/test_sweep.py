"""Sweep runner: identical numbers serial / processes / Dask; interrupted sweeps resume."""
from dataclasses import dataclass

import numpy as np
import pytest

from yieldao import InputError
from yieldao.pipeline.sweep import process_pool, run_sweep


@dataclass(frozen=True)
class ToyScenario:
    series: str
    rate_hz: float
    seed: int


def toy_compute(sc: ToyScenario) -> dict:
    rng = np.random.default_rng([sc.seed, int(sc.rate_hz)])
    return {"x": rng.standard_normal(5) * len(sc.series), "rate": np.array(sc.rate_hz)}


class Interrupt(RuntimeError):
    pass


CALLS = []
CRASH = {"armed": True}


def counting_compute(sc):
    CALLS.append(sc)
    if sc.seed == 3 and CRASH["armed"]:
        CRASH["armed"] = False
        raise Interrupt("simulated crash")
    return toy_compute(sc)


SCENARIOS = [ToyScenario(s, r, k) for s in ("A", "BB") for r in (100.0, 1000.0)
             for k in range(3)]


def test_serial_and_process_pool_give_identical_numbers(tmp_path):
    """Serial, an own pool, and a caller's open pool (the demo shares one between its
    stages; the sweep must leave it open for the caller's other jobs)."""
    serial = run_sweep(SCENARIOS, toy_compute, tmp_path / "s", progress=False)
    procs = run_sweep(SCENARIOS, toy_compute, tmp_path / "p", scheduler="processes",
                      n_workers=2, progress=False)
    with process_pool(2) as pool:
        other = pool.submit(toy_compute, ToyScenario("Z", 5.0, 9))
        shared = run_sweep(SCENARIOS, toy_compute, tmp_path / "x", scheduler=pool,
                           progress=False)
        after = pool.submit(toy_compute, ToyScenario("Z", 5.0, 9))   # still open
        assert other.result()["x"].tobytes() == after.result()["x"].tobytes()
    for sc in SCENARIOS:
        assert serial[sc]["x"].tobytes() == procs[sc]["x"].tobytes()
        assert serial[sc]["x"].tobytes() == shared[sc]["x"].tobytes()


def test_dask_local_cluster_gives_the_serial_numbers(tmp_path):
    distributed = pytest.importorskip("distributed")
    serial = run_sweep(SCENARIOS, toy_compute, tmp_path / "s", progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        via_dask = run_sweep(SCENARIOS, toy_compute, tmp_path / "d", scheduler=client,
                             progress=False)
        by_address = run_sweep(SCENARIOS[:2], toy_compute, tmp_path / "a",
                               scheduler=cluster.scheduler_address, progress=False)
    for sc in SCENARIOS:
        assert serial[sc]["x"].tobytes() == via_dask[sc]["x"].tobytes()
    assert by_address[SCENARIOS[0]]["x"].tobytes() == serial[SCENARIOS[0]]["x"].tobytes()


def test_interrupted_sweep_resumes_without_recomputing(tmp_path):
    CALLS.clear()
    CRASH["armed"] = True
    ordered = list(SCENARIOS)                    # the crashing scenario comes last
    with pytest.raises(Interrupt):
        run_sweep(ordered + [ToyScenario("C", 1.0, 3)], counting_compute, tmp_path,
                  progress=False)
    done_first = len(CALLS) - 1
    assert len(list(tmp_path.glob("*.npz"))) == done_first
    CALLS.clear()
    out = run_sweep(ordered + [ToyScenario("C", 1.0, 3)], counting_compute, tmp_path,
                    progress=False)
    assert len(CALLS) == 1                       # only the scenario that crashed
    assert len(out) == len(SCENARIOS) + 1


def test_duplicate_scenarios_and_bad_scheduler(tmp_path):
    with pytest.raises(InputError, match="twice"):
        run_sweep(SCENARIOS[:1] * 2, toy_compute, tmp_path, progress=False)
    with pytest.raises(InputError, match="scheduler"):
        run_sweep(SCENARIOS[:1], toy_compute, tmp_path, scheduler="cluster!", progress=False)
