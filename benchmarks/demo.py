"""Main-job speed: ``yieldao demo`` cold (empty cache) and warm (same folder again), with
the wall time of each stage and the peak memory (targets of issue 14: cold <= 150 s,
warm <= 10 s on 2 cores; the full-size demo takes longer, see the closing notes).

    python benchmarks/demo.py [--reduced] [--out DIR]

``--reduced`` runs the CI's reduced demo (tests/conftest.py: 1600 frames, magnitudes every
2, 300 EECs per star, a short time-domain check) instead of the default one.

It first prints a host-speed probe (single-thread float32 GEMM and a memory-bound numpy
pass, before and after the runs): on the shared 2-core machines the same demo took from
134 s to 177 s as the host's speed varied, and the probe says which kind of host a timing
came from.
"""
from __future__ import annotations

import argparse
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from yieldao.defaults import Config
from yieldao.pipeline import DemoSettings, run_demo


def _inputs(reduced: bool):
    if not reduced:
        return Config(), DemoSettings()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from conftest import reduced_demo_inputs  # the CI's own reduced sizes
    return reduced_demo_inputs()


def host_probe() -> str:
    """Single-thread GEMM rate [GFLOP/s] and memory-bound numpy rate [GB/s] right now."""
    import numpy as np
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    x = rng.standard_normal((2000, 2000)).astype(np.float32)
    a = rng.standard_normal(10_000_000)
    with threadpool_limits(1):
        np.dot(x, x)
        t0 = time.perf_counter()
        np.dot(x, x)
        gemm = 2 * 2000 ** 3 / (time.perf_counter() - t0) / 1e9
    t0 = time.perf_counter()
    for _ in range(5):
        a * 1.5 + a                       # ~4 passes of 80 MB: counted as 4
    stream = 5 * 4 * a.nbytes / (time.perf_counter() - t0) / 1e9
    return f"host probe: GEMM {gemm:.0f} GFLOP/s, numpy stream {stream:.1f} GB/s (1 thread)"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--out", default=None, help="folder (default: a temporary one, removed)")
    args = ap.parse_args(argv)
    cfg, settings = _inputs(args.reduced)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="yieldao-bench-"))
    print(host_probe())
    try:
        for label in ("cold", "warm"):
            t0 = time.perf_counter()
            numbers = run_demo(out, cfg, settings, progress=False)
            wall = time.perf_counter() - t0
            stages = ", ".join(f"{k} {v:.1f} s" for k, v in numbers.stage_times_s.items())
            print(f"{label}: {wall:.1f} s ({stages}; report "
                  f"{wall - sum(numbers.stage_times_s.values()):.1f} s)")
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        print(f"peak resident memory {peak:.0f} MB (largest sweep worker {child:.0f} MB; "
              f"scheduler {settings.scheduler!r})")
        print(host_probe())
    finally:
        if not args.out:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
