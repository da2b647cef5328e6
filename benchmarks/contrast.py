"""Contrast-stage benchmark: the full default sweep of issue 5.

Series A, B, C x {integrator, predictive} x WFS sampling {8, 16, 32, 64, 128} px, each at
the best of 100 Hz and 1 kHz per magnitude, 31 magnitudes (-4..11 by 0.5): 30 scenarios
(60 AO optimisations). Prints the wall time (cold cache, then warm) and the time per
scenario. ``--scheduler processes`` runs it in local processes.

    python benchmarks/contrast.py [--out DIR] [--scheduler processes] [--workers 2]
"""
from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from yieldao.pipeline.scenario import ContrastScenario, SweepTask, scenario_sweep_compute
from yieldao.pipeline.sweep import run_sweep
from yieldao.defaults import Config


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--series", default="A,B,C")
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="yieldao-bench-"))
    cfg = Config()
    mags = tuple(cfg.loop.magnitude_grid())
    scenarios = [ContrastScenario(s, c, (100.0, 1000.0), n, mags)
                 for s in args.series.split(",") for c in ("integrator", "predictive")
                 for n in cfg.wfs.pixels_sweep]
    tasks = [SweepTask(sc, cfg, str(out / "cache")) for sc in scenarios]
    t = time.perf_counter()
    run_sweep(tasks, scenario_sweep_compute, out / "scenarios", scheduler=args.scheduler,
              n_workers=args.workers)
    cold = time.perf_counter() - t
    t = time.perf_counter()
    run_sweep(tasks, scenario_sweep_compute, out / "scenarios", progress=False)
    warm = time.perf_counter() - t
    print(f"{len(tasks)} scenarios x {len(mags)} magnitudes x 2 rates: cold {cold:.0f} s "
          f"({cold / len(tasks):.1f} s per scenario, series PCA and sensitivities included), "
          f"warm rerun {warm:.2f} s")
    if args.out is None:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
