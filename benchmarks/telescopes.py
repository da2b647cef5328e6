"""Per-telescope speed targets of issue 30.

1. **One telescope's full chain, cold** (target <= 150 s on 2 cores): the synthetic series
   C on the telescope's own pupil and its PCA, the coronagraph of its shipped APLC (E0,
   dE_i, photometry), the AO optimisation (predictive, best of 100 Hz / 1 kHz, Zernike WFS
   64 px, the default 0.5-mag grid) and the open loop, the two contrast maps, and the
   yields (stable, LGS, no AO, NGS; 1000 EECs per star, floors 1/2 and 1/10) -- the two
   maps on two local processes, as the sweep API runs them.
2. **The stability study for every preset** (target <= 10 min): ``yieldao stability``'s
   ``run_stability`` (B and C, scales 0.1, 0.3, 1, 3) on local processes.

Each run uses a fresh product store (cold). Prints the measured figures.

    python benchmarks/telescopes.py [--telescopes luvoir-b,hwo-eac1-like] [--no-study]
"""
from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from yieldao.defaults import STABILITY_SCALES, STABILITY_SHAPES, TELESCOPE_PRESETS, Config
from yieldao.pipeline.scenario import (PAPER_RATES_HZ, WFS_NPIX, ContrastScenario, SweepTask,
                                       compute_contrast, scenario_sweep_compute)
from yieldao.pipeline.stability import run_stability
from yieldao.pipeline.stages.yields import run_yields_cached
from yieldao.pipeline.sweep import run_sweep
from yieldao.pipeline.telescopes import with_telescope


def chain(telescope: str, root: Path) -> dict:
    cfg = with_telescope(Config(), telescope)
    store = str(root / telescope / "cache")
    mags = tuple(cfg.loop.magnitude_grid())
    tasks = [SweepTask(ContrastScenario("C", c, PAPER_RATES_HZ, WFS_NPIX, mags), cfg, store)
             for c in ("predictive", "open")]
    t0 = time.perf_counter()
    run_sweep(tasks, scenario_sweep_compute, root / telescope / "maps", scheduler="processes",
              n_workers=2, progress=False)
    t1 = time.perf_counter()
    ao, no_ao = (compute_contrast(t.scenario, t.config, store) for t in tasks)
    params = dataclasses.replace(cfg.yields, n_planets_per_star=1000)
    summ, _ = run_yields_cached(ao, no_ao, params, (0.5, 0.1), np.array([-4.0, 0.0]),
                                ("stable", "lgs", "no-ao", "ngs"), store)
    t2 = time.perf_counter()
    stable = summ[(summ.scenario == "stable") & np.isclose(summ.floor_fraction, 0.1)]
    return {"maps_s": t1 - t0, "yields_s": t2 - t1, "total_s": t2 - t0,
            "stable_eecs": float(stable.yield_eecs.iloc[0])}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--telescopes", default=",".join(TELESCOPE_PRESETS))
    ap.add_argument("--no-study", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="yieldao-bench-telescopes-"))
    print("| telescope | series + coronagraph + AO + 2 maps [s] | yields [s] | total [s] "
          "| stable EECs (1/10) |\n|---|---|---|---|---|")
    for tel in args.telescopes.split(","):
        r = chain(tel, root)
        print(f"| {tel} | {r['maps_s']:.0f} | {r['yields_s']:.0f} | {r['total_s']:.0f} | "
              f"{r['stable_eecs']:.1f} |", flush=True)
    if not args.no_study:
        t = time.perf_counter()
        run_stability(list(TELESCOPE_PRESETS), STABILITY_SHAPES, STABILITY_SCALES, Config(),
                      root / "study", store=str(root / "study" / "cache"),
                      scheduler="processes", n_workers=2, progress=False)
        print(f"stability study, every preset, cold: {time.perf_counter() - t:.0f} s "
              "(target 600 s)")


if __name__ == "__main__":
    main()
