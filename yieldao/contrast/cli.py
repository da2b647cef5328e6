"""``yieldao contrast``: post-AO raw contrast vs separation and guide-star magnitude."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ..errors import InputError
from .pipeline import (CONTROLLERS, ContrastScenario, SweepTask, default_magnitudes,
                       map_from_arrays, scenario_sweep_compute)
from .sweep import run_sweep

COMMAND = "contrast"
HELP = ("contrast stage: long-exposure raw contrast I = |E0|^2 + sum var_i |dE_i|^2 with the "
        "AO residual variances, vs separation and guide-star magnitude (paper section 4.2)")


def _csv(text, cast=str):
    return [cast(v) for v in str(text).split(",") if v.strip()]


def add_arguments(p):
    p.add_argument("--series", default="A,B,C", help="comma list of A, B, C, random or files")
    p.add_argument("--controller", default="integrator,predictive",
                   help=f"comma list of {', '.join(CONTROLLERS)} (open = no AO)")
    p.add_argument("--npix", default="64", help="comma list of WFS pixels across the pupil")
    p.add_argument("--rates", default=None,
                   help="comma list of loop rates [Hz]; best per magnitude (default 100,1000)")
    p.add_argument("--mags", default=None, help="magnitudes 'start:stop:step' (default -4:11:0.5)")
    p.add_argument("--wfs", choices=("zernike", "ideal"), default="zernike")
    p.add_argument("--sensitivity", choices=("model", "table1"), default="model",
                   help="model: the package's APLC; table1: the paper's per-mode |dE|^2")
    p.add_argument("--figure12", action="store_true",
                   help="also run the paper's Fig. 12 sweep (C, predictive, 8-128 px, "
                        "100 Hz and 1 kHz separately)")
    p.add_argument("--figure13", action="store_true",
                   help="also run the Fig. 13 case (random segments, predictive, 1 kHz, 64 px)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scheduler", default=None,
                   help="'processes' (local pool) or a Dask scheduler address tcp://host:port")
    p.add_argument("--workers", type=int, default=None, help="local processes")
    p.add_argument("--cache", default=None, help="cache folder (default OUT/cache)")
    p.add_argument("--out", default="yieldao-out/contrast", help="output folder")


def scenarios_from_args(args, config):
    from ..ao.model import parse_magnitudes
    mags = tuple(parse_magnitudes(args.mags)) if args.mags else default_magnitudes(config)
    rates = tuple(_csv(args.rates, float)) if args.rates else tuple(config.loop.rates_hz)
    base = [ContrastScenario(series=s, controller=c, rates_hz=rates, n_pix=n, magnitudes=mags,
                             wfs=args.wfs, sensitivity=args.sensitivity, seed=args.seed)
            for s, c, n in itertools.product(_csv(args.series), _csv(args.controller),
                                             _csv(args.npix, int))]
    fig12 = []
    if args.figure12:
        fig12 = [ContrastScenario("C", "predictive", (r,), n, mags, wfs=args.wfs,
                                  sensitivity=args.sensitivity, seed=args.seed)
                 for n in config.wfs.pixels_sweep for r in (100.0, 1000.0)]
    fig13 = []
    if args.figure13:
        fig13 = [ContrastScenario("random", "predictive", (1000.0,), 64, mags, wfs=args.wfs,
                                  seed=args.seed)]
    seen, out = set(), []
    for sc in base + fig12 + fig13:
        if sc not in seen:
            seen.add(sc)
            out.append(sc)
    if not out:
        raise InputError("no scenario: give --series, --controller and --npix")
    return out, fig12, fig13


def write_profiles_csv(maps, path):
    """ECSV of the radial profiles: one row per (scenario, magnitude, separation)."""
    from astropy.table import Table
    rows = {"scenario": [], "magnitude": [], "separation_lod": [], "raw_contrast": [],
            "static_contrast": [], "dynamic_contrast": []}
    for label, cmap in maps:
        for i, m in enumerate(cmap.magnitudes):
            n = cmap.separation_lod.size
            rows["scenario"] += [label] * n
            rows["magnitude"] += [m] * n
            rows["separation_lod"] += list(cmap.separation_lod)
            rows["raw_contrast"] += list(cmap.raw_contrast[i])
            rows["static_contrast"] += list(cmap.static_contrast)
            rows["dynamic_contrast"] += list(cmap.dynamic_contrast[i])
    t = Table(rows)
    t["magnitude"].unit = "mag"
    t["separation_lod"].description = "separation in lambda/D at the band centre"
    for c in ("raw_contrast", "static_contrast", "dynamic_contrast"):
        t[c].description = "normalised intensity (unocculted PSF peak = 1), azimuthal mean"
    from .._io import atomic_path
    with atomic_path(path) as tmp:
        t.write(tmp, format="ascii.ecsv", overwrite=True)


def run(args, config) -> int:
    from .fits_io import to_fits
    from .plots import plot_contrast_vs_magnitude, plot_npix_sweep, plot_residual_sigma
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cache = args.cache or str(out / "cache")
    scenarios, fig12, fig13 = scenarios_from_args(args, config)
    tasks = [SweepTask(sc, config, cache) for sc in scenarios]
    done = run_sweep(tasks, scenario_sweep_compute, out / "scenarios", scheduler=args.scheduler,
                     n_workers=args.workers, desc="contrast scenarios")
    maps = {t.scenario: map_from_arrays(r) for t, r in done.items()}
    for sc, cmap in maps.items():
        to_fits(cmap, out / f"contrast_{sc.label()}.fits")
    write_profiles_csv([(sc.label(), m) for sc, m in maps.items()], out / "profiles.ecsv")
    fig10 = [(sc.series, sc.controller, m) for sc, m in maps.items()
             if sc.series in ("A", "B", "C") and sc not in fig12 and sc not in fig13]
    if fig10:
        plot_contrast_vs_magnitude(fig10, out / "fig10_contrast_vs_magnitude.png")
    if fig12:
        plot_npix_sweep([(sc.n_pix, sc.rates_hz[0], maps[sc]) for sc in fig12],
                        out / "fig12_npix_rate_sweep.png")
    if fig13:
        plot_residual_sigma([(sc.label(), maps[sc]) for sc in fig13],
                            out / "fig13_random_segments.png")
    print(f"{len(maps)} scenario(s); dark-hole mean contrast at V = 0, 5, 10:")
    for sc, cmap in maps.items():
        vals = [cmap.dark_hole_mean[np.argmin(np.abs(cmap.magnitudes - v))] for v in (0, 5, 10)]
        print(f"  {sc.label():38s} " + "  ".join(f"{v:.3e}" for v in vals)
              + f"   (static {cmap.static_dark_hole_mean:.3e})")
    print(f"wrote {out}/contrast_*.fits, profiles.ecsv and figures")
    return 0
