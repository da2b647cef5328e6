"""``yieldao contrast``: post-AO raw contrast vs separation and guide-star magnitude."""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ..._io import check_output_dir
from .args import (add_loop_arguments, add_progress_argument, add_scheduler_arguments,
                   add_series_file_arguments,
                   add_telescope_argument, add_wfs_argument, choice_list,
                   final_out, magnitude_list, str_list)
from ..telescopes import apply_telescope
from ...contrast.products import map_from_arrays
from ...errors import InputError
from ..contrast_outputs import write_contrast_outputs
from ..scenario import (CONTROLLERS, ContrastScenario, SweepTask, figure12_scenarios,
                       figure13_scenarios, scenario_sweep_compute, series_file_hash,
                       write_scenario_yip)
from ..sensors import WFS_KINDS
from ..sweep import check_scheduler_reachable, run_sweep

COMMAND = "contrast"
#: The outputs appear together or not at all (``yieldao._io.staged_output``).
STAGED_OUTPUT = True
HELP = ("contrast stage: long-exposure raw contrast I = |E0|^2 + sum var_i |dE_i|^2 with the "
        "AO residual variances, vs separation and guide-star magnitude (paper section 4.2)")


def add_arguments(p):
    p.add_argument("--series", default="A,B,C", type=str_list,
                   help="comma list of A, B, C, random or OPD cube files (FITS/NPY/NPZ on the "
                        "128-px LUVOIR-A pupil)")
    p.add_argument("--controller", default="integrator,predictive",
                   type=choice_list(CONTROLLERS, "integrator,predictive"),
                   help=f"comma list of {', '.join(CONTROLLERS)} (open = no AO; default "
                        "integrator,predictive)")
    add_loop_arguments(p, "rates")
    p.add_argument("--mags", default=None, type=magnitude_list,
                   help="guide-star V magnitudes 'start:stop:step' or a comma list "
                        "(default config loop: -4:11:0.5)")
    add_wfs_argument(p, WFS_KINDS)
    p.add_argument("--sensitivity", choices=("model", "table1"), default="model",
                   help="model: the package's APLC; table1: the paper's per-mode |dE|^2")
    p.add_argument("--figure12", action="store_true",
                   help="also run the paper's Fig. 12 sweep (C, predictive, 8-128 px, "
                        "100 Hz and 1 kHz separately)")
    p.add_argument("--figure13", action="store_true",
                   help="also run the Fig. 13 case (random segments, predictive, 1 kHz, 64 px)")
    p.add_argument("--yip-magnitude", type=float, default=None, metavar="V",
                   help="also export each map at guide-star magnitude V as a yield input "
                        "package (stellar_intens, offax_psf, sky_trans FITS) in OUT/yip_*")
    p.add_argument("--seed", type=int, default=0,
                   help="temporal realisation of the synthetic series (default 0)")
    add_scheduler_arguments(p, None)
    p.add_argument("--cache", default=None, help="cache folder (default OUT/cache)")
    add_progress_argument(p)
    p.add_argument("--out", default="yieldao-out/contrast", help="output folder")
    add_series_file_arguments(p)
    add_telescope_argument(p)


def _preflight(scenarios, config):
    """Cheap checks before any work: series names/files and unique output names."""
    labels = {}
    for sc in scenarios:
        other = labels.setdefault(sc.label(), sc)
        if other != sc:
            raise InputError(f"series {other.series!r} and {sc.series!r} both give the output "
                             f"name {sc.label()!r}; rename one of the files")
    for name in dict.fromkeys(sc.series for sc in scenarios):
        series_file_hash(name)   # unknown name or missing file -> InputError


def scenarios_from_args(args, config):
    mags = tuple(args.mags) if args.mags else tuple(config.loop.magnitude_grid())
    npixs = args.npix or [config.wfs.pixels_across_pupil]
    rates = tuple(args.rates) if args.rates else tuple(config.loop.rates_hz)
    base = [ContrastScenario(series=s, controller=c, rates_hz=rates, n_pix=n, magnitudes=mags,
                             wfs=args.wfs, sensitivity=args.sensitivity, seed=args.seed)
            for s, c, n in itertools.product(args.series, args.controller, npixs)]
    fig12 = []
    if args.figure12:
        fig12 = figure12_scenarios(mags, config.wfs.pixels_sweep, args.seed, wfs=args.wfs,
                                   sensitivity=args.sensitivity)
    fig13 = []
    if args.figure13:
        fig13 = figure13_scenarios(mags, args.seed, with_open_loop=False, wfs=args.wfs)
    seen, out = set(), []
    for sc in base + fig12 + fig13:
        if sc not in seen:
            seen.add(sc)
            out.append(sc)
    if not out:
        raise InputError("no scenario: give --series, --controller and --npix")
    return out, fig12, fig13


def run(args, config) -> int:
    config = apply_telescope(args, config)
    out = Path(args.out)
    scenarios, fig12, fig13 = scenarios_from_args(args, config)
    _preflight(scenarios, config)
    if args.cache:
        check_output_dir(args.cache, "--cache")
    if args.yip_magnitude is not None:
        mags = scenarios[0].magnitudes
        if not np.isclose(mags, args.yip_magnitude).any():
            raise InputError(f"--yip-magnitude {args.yip_magnitude:g} is not on the magnitude "
                             f"grid {list(mags)}")
    if args.scheduler and str(args.scheduler).startswith(("tcp://", "tls://")):
        check_scheduler_reachable(args.scheduler, args.scheduler_timeout)
    out.mkdir(parents=True, exist_ok=True)
    # the caches and the sweep's finished scenarios go to the output folder itself (not
    # the staging folder of the outputs): an interrupted sweep resumes from them
    cache = args.cache or str(final_out(args) / "cache")
    tasks = [SweepTask(sc, config, cache) for sc in scenarios]
    done = run_sweep(tasks, scenario_sweep_compute, final_out(args) / "scenarios",
                     scheduler=args.scheduler,
                     n_workers=args.workers, desc="contrast scenarios",
                     progress=not args.no_progress,
                     connect_timeout_s=args.scheduler_timeout)
    maps = {t.scenario: map_from_arrays(r) for t, r in done.items()}
    write_contrast_outputs(maps, out, fig12=fig12, fig13=fig13, config=config)
    if args.yip_magnitude is not None:
        for sc, cmap in maps.items():
            write_scenario_yip(sc, cmap, args.yip_magnitude,
                               out / f"yip_{sc.label()}_V{args.yip_magnitude:g}", config, cache)
    # the grid magnitudes nearest to V = 0, 5, 10 (only magnitudes that were computed)
    grid = np.asarray(scenarios[0].magnitudes)
    idx = list(dict.fromkeys(int(np.argmin(np.abs(grid - v))) for v in (0, 5, 10)))
    shown = ", ".join(f"{grid[i]:g}" for i in idx)
    print(f"{len(maps)} scenario(s); dark-hole mean contrast at V = {shown}:")
    for sc, cmap in maps.items():
        vals = [cmap.dark_hole_mean[i] for i in idx]
        print(f"  {sc.label():38s} " + "  ".join(f"{v:.3e}" for v in vals)
              + f"   (static {cmap.static_dark_hole_mean:.3e})")
    print(f"wrote {final_out(args)}/contrast_*.fits, profiles.ecsv and figures")
    return 0
