"""``yieldao yield``: optimised exoEarth yields for a contrast map (paper section 4.3).

Example::

    yieldao yield --contrast contrast_C_predictive.fits \
        --contrast-no-ao contrast_C_open.fits --floor 0.5,0.1 \
        --scenario stable,lgs,no-ao,ngs-weighted,ngs --out yields-C

Writes ``summary.csv`` (scenario, floor fraction, LGS magnitude, absolute and relative
yield, targets, LP bound, gap), ``allocations.csv`` (per observed star and scenario:
V, distance, visits, exposure per visit, total time, completeness, expected EECs,
characterisation time), ``dropped_stars.csv`` (catalogue rows rejected, with reasons),
``relative_yield_vs_lgs_magnitude.png`` (as the paper's Figure 11) and
``targets_distance_v.png``.
"""
from __future__ import annotations

import dataclasses
import sys
import warnings
from pathlib import Path

from ..._io import atomic_path
from .args import (add_progress_argument, add_telescope_argument, choice_list, final_out,
                   fraction_list, positive_int)
from ..telescopes import apply_telescope
from ...contrast.fits_io import from_fits
from ...contrast.yip import contrast_map_from_yip, with_dynamic_term
from ...errors import InputError
from ...coronagraph.throughput import pupil_collecting_area_m2
from ...wavefront.pupil import make_pupil
from ...yields.catalog import load_catalog
from ...yields.plots import EmptyFigureWarning, plot_relative_yield, plot_targets
from ...yields.scenarios import SCENARIOS
from ..executor import thread_map
from ..stages.yields import run_yields_cached

COMMAND = "yield"
#: The outputs appear together or not at all (``yieldao._io.staged_output``).
STAGED_OUTPUT = True
HELP = ("AYO-style EEC yield: completeness with a noise floor proportional to the raw "
        "contrast, convex time allocation over ExoCat-1, stable/LGS/NGS scenarios")


def add_arguments(parser) -> None:
    add_progress_argument(parser)
    parser.add_argument("--contrast", metavar="MAPFILE",
                        help="ContrastMap FITS file (yieldao.contrast.fits_io) with AO "
                             "(required unless --yip with --scenario stable)")
    parser.add_argument("--yip", metavar="DIR",
                        help="coronagraph from a yield input package written by another "
                             "tool, read with yippy and photometered as the contrast maps "
                             "(static contrast, core and sky throughput): the stable "
                             "scenario; with --contrast the maps' dynamic terms x "
                             "--dynamic-scale are added to it (yieldao.contrast.yip; yippy "
                             "keeps its cache in DIR)")
    parser.add_argument("--dynamic-scale", type=float, default=None, metavar="S",
                        help="with --yip and --contrast: factor on the contrast maps' "
                             "dynamic term (default 1: the package's APLC sensitivity; "
                             "ignored, with a warning, otherwise)")
    parser.add_argument("--contrast-no-ao", metavar="MAPFILE",
                        help="open-loop ContrastMap FITS (enables scenario no-ao)")
    parser.add_argument("--floor", default=None, metavar="F1,F2", type=fraction_list,
                        help="5-sigma noise floor as fractions of the raw contrast "
                             "(default: yields.noise_floor_fractions = 0.5,0.1)")
    parser.add_argument("--scenario", default=None,
                        type=choice_list(SCENARIOS, "stable,lgs"),
                        help="comma list of stable, lgs, no-ao, ngs-weighted, ngs (default: "
                             "stable,lgs,ngs-weighted,ngs, plus no-ao with --contrast-no-ao)")
    parser.add_argument("--catalog", metavar="FILE",
                        help="star catalogue (CSV/VOTable/FITS); default packaged ExoCat-1")
    parser.add_argument("--planets", type=positive_int, metavar="N",
                        help="Monte Carlo EECs per star (default yields.n_planets_per_star)")
    parser.add_argument("--allow-map-mismatch", action="store_true",
                        help="accept yields.detection_bandwidth_fraction, collecting_area_m2 "
                             "or telescope_diameter_m that differ from the contrast map's "
                             "(default: error naming both values)")
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="threads for the scenarios' optimisations (default: all cores)")
    parser.add_argument("--cache", metavar="DIR", default=None,
                        help="product store of the yield runs (default OUT/cache): a rerun "
                             "with the same inputs reads its results")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")
    add_telescope_argument(parser)


def _warn_ignored_dynamic_scale(args) -> None:
    """``--dynamic-scale`` scales the maps' dynamic term added to a yield input package:
    legal but ignored without both ``--yip`` and ``--contrast``, so said on stderr."""
    if args.dynamic_scale is not None and (args.yip is None or args.contrast is None):
        print(f"yieldao {COMMAND}: warning: --dynamic-scale {args.dynamic_scale:g} is "
              "ignored: it scales the contrast maps' dynamic term added to a yield input "
              "package, so it needs both --yip DIR and --contrast MAPFILE", file=sys.stderr)


def _maps(args, config, scenarios):
    """(AO map, no-AO map or None) of the command line: the contrast maps, or a yield
    input package's coronagraph (``--yip``) alone or with the maps' dynamic terms."""
    if args.contrast is None and args.yip is None:
        raise InputError("give --contrast MAPFILE (a contrast map) or --yip DIR (a yield "
                         "input package)")
    if args.contrast_no_ao and args.contrast is None:
        raise InputError("--contrast-no-ao needs --contrast (the AO map)")
    cmap = from_fits(args.contrast) if args.contrast else None
    no_ao = from_fits(args.contrast_no_ao) if args.contrast_no_ao else None
    if args.yip is None:
        return cmap, no_ao
    pupil = make_pupil(512, config.telescope)
    static = contrast_map_from_yip(
        args.yip, collecting_area_m2=pupil_collecting_area_m2(pupil.transmission, pupil.diameter_m),
        separations_lod=None if cmap is None else cmap.separation_lod,
        aperture_radius_lod=config.coronagraph.core_radius_lod)
    scale = 1.0 if args.dynamic_scale is None else args.dynamic_scale
    print(f"yield input package {args.yip}: D = {static.diameter_m:g} m, "
          f"{static.separation_lod[0]:g}-{static.separation_lod[-1]:g} lambda/D, core "
          f"throughput <= {static.core_throughput.max():.3f}"
          + (f"; dynamic terms of {args.contrast} x {scale:g}" if cmap else ""))
    if cmap is None:
        other = [s for s in scenarios if s != "stable"]
        if other:
            raise InputError(f"--yip without --contrast gives the stable scenario only; "
                             f"{', '.join(other)} need(s) the AO maps (--contrast, "
                             "--contrast-no-ao) whose dynamic terms are added to it")
        return static, None
    return (with_dynamic_term(static, cmap, scale),
            None if no_ao is None else with_dynamic_term(static, no_ao, scale))


def run(args, config) -> int:
    config = apply_telescope(args, config, design=True)

    p = config.yields
    if args.planets is not None:
        p = dataclasses.replace(p, n_planets_per_star=args.planets)
    if getattr(args, "allow_map_mismatch", False):
        p = dataclasses.replace(p, allow_map_mismatch=True)
    floors = p.noise_floor_fractions if args.floor is None else tuple(args.floor)
    default = (["stable", "lgs", "ngs-weighted", "ngs"] + (["no-ao"] if args.contrast_no_ao
                                                          else []))
    if args.yip and not args.contrast:
        default = ["stable"]                     # a YIP alone is the static coronagraph
    scenarios = tuple(args.scenario or default)
    _warn_ignored_dynamic_scale(args)
    cmap, no_ao = _maps(args, config, scenarios)
    catalog = load_catalog(args.catalog)
    print(catalog.summary())
    # progress lines go to stderr: stdout holds only the summary table
    tick = None if args.no_progress else (lambda msg: print(msg, file=sys.stderr))
    cache = args.cache or str(final_out(args) / "cache")
    with thread_map(args.workers) as mapper:
        summary, allocs, dropped = run_yields_cached(
            cmap, no_ao, p, floors, cmap.magnitudes, scenarios, cache, catalog=catalog,
            mapper=mapper, progress=tick, with_dropped=True)
    out = Path(args.out)
    for name, frame in (("summary.csv", summary), ("allocations.csv", allocs),
                        ("dropped_stars.csv", dropped)):
        with atomic_path(out / name) as tmp:
            frame.to_csv(tmp, index=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        figures = [plot_relative_yield(summary, out / "relative_yield_vs_lgs_magnitude.png"),
                   plot_targets(allocs, out / "targets_distance_v.png")]
    figures = [f for f in figures if f is not None]
    for w in caught:                       # empty figures: a note; anything else re-issued
        if issubclass(w.category, EmptyFigureWarning):
            print(f"note: {w.message}")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    cols = ["scenario", "floor_fraction", "yield_eecs", "mc_error_eecs", "relative_yield",
            "n_targets", "bound_gap_eecs"]
    print(f"survey model: {p.survey_model} completeness; exozodi at the "
          f"{p.exozodi_distance} distance, floor referenced to the {p.noise_floor_reference}, "
          f"counting {p.count_rule} EECs (yields.survey_model, exozodi_distance, "
          "noise_floor_reference, count_rule)")
    print(summary[summary["scenario"] != "lgs"][cols].to_string(index=False))
    print(f"{p.n_planets_per_star} EECs drawn per star (--planets); mc_error_eecs: the "
          "Monte-Carlo standard error of the yield")
    print(f"wrote {final_out(args)}/summary.csv, allocations.csv, dropped_stars.csv and "
          f"{len(figures)} figure{'s' * (len(figures) != 1)} "
          f"({len(catalog) - len(dropped) + len(catalog.dropped)} stars, {len(dropped)} "
          "dropped)")
    return 0
