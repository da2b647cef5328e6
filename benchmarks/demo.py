"""Main-job speed: ``yieldao demo`` cold (empty cache) and warm (same folder again), with
the wall time of each stage and the peak memory (targets of issue 14: cold <= 150 s,
warm <= 10 s on 2 cores; the full-size demo takes longer, see the closing notes).

    python benchmarks/demo.py [--reduced] [--out DIR]

The default case runs the command itself, ``python -m yieldao.cli demo`` in a subprocess
(its wall time includes its imports, and its pool's server starts before them, as for a
user); the stage times come from its ``results.json``. ``--reduced`` runs the CI's reduced
demo in this process (tests/conftest.py: 1600 frames, magnitudes every 2, 300 EECs per
star, a short time-domain check; ``run_demo`` with those inputs, which the command line
cannot express).

It first prints a host-speed probe (single-thread float32 GEMM and a memory-bound numpy
pass, before and after the runs): on the shared 2-core machines the same demo took from
134 s to 177 s as the host's speed varied, and the probe says which kind of host a timing
came from.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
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


class DescendantPeakMemory:
    """Peak resident memory (``VmHWM``) of every descendant of this process, sampled every
    ``interval_s`` from ``/proc`` (Linux; elsewhere :attr:`available` is False).

    The pool's workers are children of the fork server, not of this process
    (:mod:`yieldao._pool`), so ``getrusage(RUSAGE_CHILDREN)`` does not see them; each
    one's high-water mark is read while it lives instead."""

    def __init__(self, interval_s: float = 0.5):
        self.available = Path("/proc/self/status").exists()
        self.peaks: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(interval_s,), daemon=True)

    def __enter__(self):
        if self.available:
            self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        if self.available:
            self._thread.join()

    def _run(self, interval_s):
        while True:
            self.sample()
            if self._stop.wait(interval_s):
                return

    def sample(self):
        parent = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    stat = Path(f"/proc/{entry}/stat").read_text()
                except OSError:
                    continue
                parent[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
        me, tree = os.getpid(), set()
        for pid in parent:
            p, seen = pid, 0
            while p in parent and p != me and seen < 64:
                p, seen = parent[p], seen + 1
            if p == me and pid != me:
                tree.add(pid)
        for pid in tree:
            try:
                for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                    if line.startswith("VmHWM:"):
                        kb = int(line.split()[1])
                        self.peaks[pid] = max(self.peaks.get(pid, 0), kb)
            except OSError:
                continue


def _machine_cpu_s() -> float:
    """CPU time of the whole machine so far (user + nice + system, /proc/stat; NaN off
    Linux): the pool's workers are not this process's children, and on a 2-core machine
    the demo's wall time is about its CPU over 2."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:4]
    except OSError:
        return float("nan")
    return sum(map(int, fields)) / os.sysconf("SC_CLK_TCK")


def _run(out: Path, reduced: bool, cfg, settings):
    """One demo into ``out``: (wall time [s], the demo's own wall time [s] (``run_demo``,
    without the command's imports), stage times {stage: s})."""
    t0 = time.perf_counter()
    if reduced:
        numbers = run_demo(out, cfg, settings, progress=False)
        return time.perf_counter() - t0, numbers.wall_time_s, numbers.stage_times_s
    subprocess.run([sys.executable, "-m", "yieldao.cli", "demo", "--out", str(out),
                    "--no-progress"], check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    numbers = json.loads((out / "results.json").read_text())
    return wall, numbers["wall_time_s"], numbers["stage_times_s"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--out", default=None, help="folder (default: a temporary one, removed)")
    args = ap.parse_args(argv)
    cfg, settings = _inputs(args.reduced)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="yieldao-bench-"))
    print(host_probe())
    try:
        with DescendantPeakMemory() as workers:
            for label in ("cold", "warm"):
                cpu0 = _machine_cpu_s()
                wall, own, times = _run(out, args.reduced, cfg, settings)
                stages = ", ".join(f"{k} {v:.1f} s" for k, v in times.items())
                print(f"{label}: {wall:.1f} s, the demo itself {own:.1f} s ({stages}; "
                      f"machine CPU {_machine_cpu_s() - cpu0:.0f} s)")
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        each = sorted(workers.peaks.values())
        others = (f"the largest of the other processes {each[-1] / 1024:.0f} MB (the sum of "
                  f"their {len(each)} peaks, which need not coincide, {sum(each) / 1024:.0f} "
                  "MB)" if each else "no other process seen")
        print(f"peak resident memory: this process {peak:.0f} MB, {others} (scheduler "
              f"{settings.scheduler!r})")
        print(host_probe())
    finally:
        if not args.out:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
