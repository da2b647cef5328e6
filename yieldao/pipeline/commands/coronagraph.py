"""``yieldao coronagraph``: E0 and per-mode dE_i of the compact LUVOIR-A APLC.

Thin layer over :func:`yieldao.coronagraph.sensitivity.compute_sensitivity`; writes
``sensitivity.fits`` (the product), ``mode_sensitivity.csv`` (Table 1, column 3 style),
``throughput.csv``, ``summary.json`` and PNG figures (Fig. 3 style |dE_i|^2 maps, E0, the
static contrast profile and the throughput curve). ``--pupil-npix N`` evaluates the static
field on an N-px pupil (default ``coronagraph.pupil_npix``; twice the design's sampling is
the convergence check of issue 25).
"""
from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from ..._fitsmeta import file_provenance
from ..._io import atomic_path, atomic_write_bytes
from .args import (Steps, add_progress_argument, add_telescope_argument, final_out,
                   positive_int)
from ...defaults import MAX_PUPIL_NPIX, PM, table1_rows
from ...errors import InputError, check_integer
from ...wavefront.io import read_spatial_modes_fits
from ...wavefront.pca import pca_decompose
from ...wavefront.pupil import make_pupil
from ...wavefront import get_series
from ...coronagraph.apodizer import default_apodizer, default_apodizer_record, load_apodizer, write_apodizer
from ...coronagraph.aplc import fpm_radius_lod
from ...coronagraph.apodizer_design import design_apodizer
from ...coronagraph.design_default import verification_text, verify_design
from ...coronagraph.plots import plot_sensitivity
from ..store import cached_sensitivity
from ..telescopes import apply_telescope

COMMAND = "coronagraph"
#: The outputs appear together or not at all (``yieldao._io.staged_output``).
STAGED_OUTPUT = True
HELP = ("compact APLC model: unaberrated field E0 and per-PCA-mode field change dE_i in the "
        "dark hole (normalised to the unocculted PSF peak), for the long-exposure contrast "
        "I = |E0|^2 + sum var_i |dE_i|^2")


def add_arguments(parser) -> None:
    parser.add_argument("--apodizer", default="default", metavar="PATH|default",
                        help="apodizer FITS (resampled to the pupil grid) or the shipped "
                             "default design")
    parser.add_argument("--design", action="store_true",
                        help="design the apodizer with the LP (coronagraph.design_* config "
                             "keys: band, bound, pupil and apodizer sampling; ~1-2 min with "
                             "the defaults) and verify it at twice the design sampling, "
                             "instead of reading one")
    parser.add_argument("--pupil-npix", type=positive_int, default=None, metavar="N",
                        help="pixels across the pupil of the static-field (E0) model "
                             "(default coronagraph.pupil_npix; the shipped design's "
                             "sampling is 1024, its check at 2N is --pupil-npix 2048)")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--modes", metavar="DIR",
                     help="directory holding modes.fits written by `yieldao modes`")
    src.add_argument("--series", choices=("A", "B", "C"),
                     help="synthetic series through the wavefront API instead of --modes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic series")
    parser.add_argument("--n-modes", type=positive_int, default=20,
                        help="modes kept (default 20)")
    parser.add_argument("--cache", metavar="DIR",
                        help="content-keyed cache directory (default: no cache)")
    add_telescope_argument(parser)
    add_progress_argument(parser)
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="output folder (sensitivity.fits, tables, figures)")


def _inputs(args, config):
    """(modes, coefficients or None, series name); the modes on their own grid."""
    if args.modes:
        modes, mask, coeffs, series = read_spatial_modes_fits(Path(args.modes) / "modes.fits")
        ref = make_pupil(mask.shape[0], config.telescope).transmission > 0
        if not np.array_equal(ref, mask):
            raise InputError(f"modes.fits MASK differs from the {config.telescope.name} pupil of the same "
                             "size; the coronagraph model needs the pupil the modes live on")
        return modes, coeffs, series
    series = get_series(args.series, config, seed=args.seed)   # on config.telescope's pupil
    basis = pca_decompose(series, args.n_modes)
    return basis.modes, basis.coefficients_m, args.series


def run(args, config) -> int:
    config = apply_telescope(args, config, design=args.design)
    params = config.coronagraph
    if args.pupil_npix is not None:
        params = dataclasses.replace(params, pupil_npix=int(args.pupil_npix))
    check_integer("--pupil-npix", params.pupil_npix, 8, MAX_PUPIL_NPIX)
    out = Path(args.out)
    # one tick per step: inputs, apodizer, E0 + dE_i + throughput (the long one: one
    # propagation per mode and wavelength), FITS product, tables, figures
    with Steps(6, "yieldao coronagraph", enabled=not args.no_progress) as bar:
        bar.step(f"modes from {args.modes}" if args.modes else f"series {args.series}: PCA")
        modes, coeffs, series = _inputs(args, config)
        modes = modes[:args.n_modes]
        coeffs = None if coeffs is None else coeffs[:args.n_modes]
        pupil = make_pupil(params.sensitivity_pupil_npix, config.telescope)
        static = make_pupil(params.pupil_npix, config.telescope)
        meta = {"series": series}
        design_npix = params.design_pupil_npix
        bar.step("apodizer LP design" if args.design else "apodizer")
        if args.design:
            design_pupil = make_pupil(design_npix, config.telescope,
                                      gap_padding=params.design_gap_padding)
            design = design_apodizer(design_pupil.transmission, params,
                                     diameter_m=design_pupil.diameter_m)
            apod = design.apodizer
            check = verify_design(apod, params, design_npix, telescope=config.telescope)
            write_apodizer(out / "apodizer.fits", apod, config=config,
                           provenance=_provenance(args, len(modes)))
            record = {**design.record(), "verification": check}
            atomic_write_bytes(out / "apodizer_design.json",
                               (json.dumps(record, indent=1) + "\n").encode())
            bar.bar.write(f"LP design: {design.n_variables} variables x {design.n_constraints} "
                          f"constraints, solved in {design.solve_time_s:.1f} s "
                          f"({design.status}), transmission {design.transmission:.3f}",
                          file=sys.stdout)
            meta.update(apodizer="LP design", design_transmission=design.transmission,
                        design_solve_time_s=design.solve_time_s)
        elif args.apodizer == "default":
            apod = default_apodizer(None, params)
            rec = default_apodizer_record(params)
            design_npix = int(rec.get("lp", {}).get("pupil_npix", design_npix))
            meta.update(apodizer=params.apodizer, design_record=json.dumps(
                rec.get("design_band", {})))
        else:
            apod = load_apodizer(args.apodizer)
            meta.update(apodizer=str(args.apodizer))
        bar.step(f"E0 on {params.pupil_npix} px, dE_i of {len(modes)} modes x "
                 f"{params.n_wavelengths} wavelengths on {pupil.n_pixels} px, throughput")
        sens = cached_sensitivity(pupil, modes, apod, params, static_pupil=static,
                                  store=args.cache, label=f"APLC {series}".strip(),
                                  metadata=meta)
        bar.step("sensitivity.fits")
        sens.to_fits(out / "sensitivity.fits", config=config,
                     provenance=_provenance(args, len(modes)))
        bar.step("tables")
        _write_tables(sens, coeffs, series, out, params, meta.get("apodizer"), design_npix)
        bar.step("figures")
        plot_sensitivity(sens, out)
    print(f"{config.telescope.name}: static dark-hole contrast {sens.static_contrast():.3g} "
          f"(E0 on {params.pupil_npix} px; design sampling {design_npix} px); core "
          f"throughput at 10 lambda0/D {_core10(sens):.3f}; wrote {final_out(args)}")
    check = (record if args.design else default_apodizer_record(params)
             if args.apodizer == "default" else {}).get("verification")
    if check:
        print(f"design verification: {verification_text(check)}")
    return 0


def _core10(sens) -> float:
    """Core throughput at 10 lambda0/D (interpolated on the product's curve)."""
    return float(np.interp(10.0, sens.separation_lod, sens.core_throughput))


def _provenance(args, n_modes: int) -> dict:
    """FITS provenance cards of the inputs: the modes file (MODNAME/MODSHA) or the
    synthetic series and seed, a user apodizer file (APONAME/APOSHA), the modes kept."""
    if args.modes:
        prov = file_provenance(Path(args.modes) / "modes.fits", "MOD")
    else:
        prov = {"SRCNAME": str(args.series), "SRCSEED": int(args.seed)}
    if not args.design and args.apodizer != "default":
        prov.update(file_provenance(args.apodizer, "APO"))
    prov["NMODES"] = int(n_modes)
    return prov


def _write_tables(sens, coeffs, series, out: Path, params=None, apodizer=None,
                  design_npix=None) -> None:
    import pandas as pd
    table = sens.mode_table(10e-12)
    df = pd.DataFrame({"mode": table["mode"],
                       "mean_dE2_10pm": table["mean_de2"],
                       "rms_dE2_10pm": table["rms_de2"],
                       "mean_dE2_10pm_band": table["mean_de2_band"]})
    summary = {"static_dark_hole_mean": sens.static_contrast(),
               "static_dark_hole_contrast": sens.static_contrast(),
               "pupil_npix": int(sens.static_pupil_npix),
               "sensitivity_pupil_npix": int(sens.pupil_npix),
               "design_pupil_npix": design_npix,
               "core_throughput_10lod": _core10(sens),
               "wavelengths_m": sens.wavelengths_m.tolist()}
    if params is not None:
        summary.update(band_center_m=params.band_center_m,
                       bandwidth_fraction=params.bandwidth_fraction,
                       n_wavelengths=params.n_wavelengths, apodizer=apodizer,
                       lyot_stop={"inner_fraction": params.lyot_inner_fraction,
                                  "outer_fraction": params.lyot_outer_fraction,
                                  "reference_diameter_m": params.lyot_reference_diameter_m},
                       lyot_stop_fractions=[params.lyot_inner_fraction,
                                            params.lyot_outer_fraction],
                       fpm_radius_mas=params.fpm_radius_mas,
                       fpm_radius_lod=fpm_radius_lod(params, sens.diameter_m))
    if coeffs is not None:
        var = np.mean(coeffs ** 2, axis=1)
        df["opd_rms_pm"] = np.sqrt(var) / PM
        # dark-hole mean of var_i |dE_i|^2 (band average): mode i's share of the
        # open-loop long-exposure contrast (eq. MeanContrast_calculation)
        df["contrast_contribution"] = var * sens.dark_hole_mean(sens.de2_band())
        summary["open_loop_dark_hole_contrast"] = float(sens.mean_contrast(var))
    if series in ("A", "B", "C"):
        paper = {r[0]: r[3] * 1e-10 for r in table1_rows(series)}
        df["paper_table1_dE2_10pm"] = [paper.get(int(m), np.nan) for m in df["mode"]]
    with atomic_path(out / "mode_sensitivity.csv") as tmp:
        df.to_csv(tmp, index=False, float_format="%.6g")
    thr = pd.DataFrame({"separation_lod": sens.separation_lod,
                        "core_throughput": sens.core_throughput,
                        "core_area_lod2": sens.core_area_lod2})
    with atomic_path(out / "throughput.csv") as tmp:
        thr.to_csv(tmp, index=False, float_format="%.6g")
    sep, prof = sens.azimuthal_profile(sens.static_intensity())
    summary["static_profile"] = {"separation_lod": sep.tolist(), "contrast": prof.tolist()}
    atomic_write_bytes(out / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
