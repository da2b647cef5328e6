"""``yieldao ao``: optimised AO residuals per mode vs guide-star magnitude (paper section 4.1)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..._io import atomic_path
from .args import (Steps, add_loop_arguments, add_progress_argument,
                   add_series_file_arguments, add_telescope_argument,
                   add_wfs_argument, check_mode_count, final_out,
                   magnitude_list, positive_int)
from ..telescopes import apply_telescope
from ...coronagraph.apodizer import load_apodizer
from ...defaults import CONTROLLED_MODES, PM
from ...errors import InputError
from ..sensors import WFS_KINDS, wfs_for
from ...wavefront import get_series, modal_psd, pca_decompose, read_modes_fits, read_psd_csv
from ...ao.model import modal_residuals, residual_psd
from ...ao.plots import (plot_psd_before_after, plot_residuals_vs_magnitude, plot_transfer_functions,
                    plot_zonal_sensitivity)
from ...ao.products import best_per_magnitude, write_residuals_csv

COMMAND = "ao"
#: The outputs appear together or not at all (``yieldao._io.staged_output``).
STAGED_OUTPUT = True
HELP = ("AO stage: per-mode integrator or predictive controller optimised against the "
        "modal PSDs and Zernike-WFS photon/read noise -> residual wavefront vs guide-star "
        "magnitude (paper section 4.1)")


def add_arguments(p):
    src = p.add_mutually_exclusive_group()
    src.add_argument("--series", default=None,
                     help="A, B, C, random (synthetic) or an OPD cube path: PCA + PSDs are "
                          "computed by the wavefront stage (default B)")
    src.add_argument("--psd", default=None, metavar="PSD.csv",
                     help="modal PSDs written by `yieldao modes` (psd.csv)")
    p.add_argument("--modes", default=None, metavar="MODES.fits",
                   help="with --psd: modes.fits of `yieldao modes` (needed for --wfs zernike)")
    p.add_argument("--seed", type=int, default=0, help="seed of synthetic series and of the "
                   "predictive optimiser's global sample")
    p.add_argument("--n-modes", type=positive_int, default=None,
                   help="modes to control (default: the paper's 10/8/20/40 for A/B/C/random, "
                        "else all)")
    p.add_argument("--controller", choices=("integrator", "predictive", "lqg", "bound"),
                   default="integrator",
                   help="lqg: Kalman controller fitted to each PSD; bound: minimum variance of "
                        "any linear controller, exact sampled-data model (both beyond the paper)")
    add_loop_arguments(p, "rate")
    add_wfs_argument(p, WFS_KINDS)
    p.add_argument("--apodizer", default=None, metavar="APOD.fits",
                   help="(N, N) apodizer amplitude in the WFS beam (.npy or .fits, same "
                        "sampling as the modes); 'default' (the default) = the shipped APLC "
                        "design resampled to the modes; 'none' = clear pupil")
    p.add_argument("--mags", type=magnitude_list, default=None,
                   help="guide-star V magnitudes 'start:stop:step' or a comma list "
                        "(default config loop: -4:11:0.5)")
    p.add_argument("--plot-mag", type=float, default=3.0,
                   help="magnitude of the before/after PSD figure (paper Fig. 8: V = 3)")
    p.add_argument("--no-reference", action="store_true",
                   help="do not over-plot the integrator and LQG totals in the Fig. 7 plot")
    add_progress_argument(p)
    p.add_argument("--out", default="yieldao-out/ao", help="output folder")
    add_series_file_arguments(p)
    add_telescope_argument(p)


def _load_array(path, n_pixels: int):
    """A user apodizer (``--apodizer FILE``) on the modes' grid: FITS through
    :func:`yieldao.coronagraph.apodizer.load_apodizer` (resampled, checked in [0, 1]);
    ``.npy`` must already be on that grid."""
    path = Path(path)
    if path.suffix.lower() in (".fits", ".fit"):
        return load_apodizer(path, n_pixels)
    if not path.is_file():
        raise InputError(f"apodizer file {str(path)!r} does not exist")
    arr = np.load(path, allow_pickle=False).astype(float)
    if arr.shape != (n_pixels, n_pixels):
        raise InputError(f"apodizer {str(path)!r} has shape {arr.shape}, the modes "
                         f"({n_pixels}, {n_pixels}); give a FITS file to resample it")
    return arr


def _inputs(args, config):
    """(ModalPSD, ModalBasis or None, pupil transmission or None) from the CLI arguments."""
    if args.psd:
        psd = read_psd_csv(args.psd)
        basis = read_modes_fits(args.modes) if args.modes else None
        name = None
        check_mode_count(args.n_modes, psd.n_modes, f"the modes of {args.psd}")
    else:
        name = args.series or "B"
        series = get_series(name, config, seed=args.seed)
        check_mode_count(args.n_modes, series.n_frames,
                         f"a PCA of {series.n_frames} frames has at most that many modes")
        n = args.n_modes or CONTROLLED_MODES.get(name, config.series.n_modes)
        basis = pca_decompose(series, n_modes=min(n, series.n_frames))
        psd = modal_psd(basis)
    n_modes = args.n_modes or CONTROLLED_MODES.get(name, psd.n_modes)
    n_modes = min(n_modes, psd.n_modes)
    psd = psd.truncate(n_modes)
    if basis is not None:
        basis = basis.truncate(n_modes)
    return psd, basis


def _noise_model(args, basis, n_modes, n_pix, config):
    """The sensor through the pipeline's one constructor
    (:func:`yieldao.pipeline.sensors.wfs_for`); ``--apodizer`` picks the beam."""
    # the command is an entry point: it may compose stages through the pipeline
    kind = args.wfs or config.wfs.noise_model
    if args.wfs is None and kind == "zernike" and basis is None:
        kind = "ideal"     # the default model needs the modes; --psd alone -> ideal sensor
    if kind == "zernike" and basis is None:
        raise InputError("--wfs zernike needs the spatial modes: use --series or --modes")
    extra = {}
    if args.apodizer not in (None, "default"):
        extra["apodizer"] = (None if args.apodizer == "none"
                             else _load_array(args.apodizer, basis.mask.shape[-1]))
    return wfs_for(basis, n_pix, config, kind=kind, n_modes=n_modes, **extra)


def _write_residual_psd(path, psd, res, magnitude, loop):
    """One-sided PSDs before/after correction at the magnitude nearest ``magnitude``."""
    import pandas as pd

    i = res.magnitude_index(magnitude)
    f, before, after = residual_psd(psd, res, i, loop)
    cols = {"freq_hz": f}
    for k in range(psd.n_modes):
        cols[f"mode_{k + 1}_open_m2_per_hz"] = before[k]
        cols[f"mode_{k + 1}_closed_m2_per_hz"] = after[k]
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(f"# one-sided PSDs before/after AO; V = {res.magnitudes[i]:g}, "
                     f"{res.rate_hz[i]:g} Hz, {res.controller}, {int(res.n_pix[i])} px\n")
            pd.DataFrame(cols).to_csv(fh, index=False, float_format="%.10e")


def run(args, config) -> int:
    config = apply_telescope(args, config)
    loop = config.loop
    out = Path(args.out)
    mags = np.asarray(args.mags, float) if args.mags else loop.magnitude_grid()
    rates = args.rate or list(loop.rates_hz)
    npixs = args.npix or [config.wfs.pixels_across_pupil]
    refs_wanted = [] if args.no_reference else [r for r in ("integrator", "lqg")
                                                 if r != args.controller]
    grid = [(n, r) for n in npixs for r in rates]
    # one tick per (n_pix, rate) optimisation, references included, plus inputs and outputs
    with Steps(2 + len(grid) * (1 + len(refs_wanted)), "yieldao ao",
               enabled=not args.no_progress) as bar:
        bar.step("modal PSDs" if args.psd else f"series {args.series or 'B'}: PCA and PSDs")
        psd, basis = _inputs(args, config)
        sensors = {}

        def sensor(n_pix):
            if n_pix not in sensors:
                sensors[n_pix] = _noise_model(args, basis, psd.n_modes, n_pix, config)
            return sensors[n_pix]

        results = []
        for n_pix, rate in grid:
            bar.step(f"{args.controller} {n_pix} px {rate:g} Hz")
            results.append(modal_residuals(psd, mags, float(rate), args.controller,
                                           sensor(n_pix), loop, config.telescope, config.wfs,
                                           seed=args.seed))
        res = best_per_magnitude(results)
        refs = {}
        for ref in refs_wanted:
            ref_results = []
            for n_pix, rate in grid:
                bar.step(f"reference {ref} {n_pix} px {rate:g} Hz")
                ref_results.append(modal_residuals(psd, mags, float(rate), ref, sensor(n_pix),
                                                   loop, config.telescope, config.wfs))
            refs[ref] = best_per_magnitude(ref_results)
        bar.step("tables and figures")
        out.mkdir(parents=True, exist_ok=True)
        write_residuals_csv(res, out / "residuals.csv")
        plot_transfer_functions(out / "transfer_functions.png", rate_hz=100.0,
                                delay_frames=loop.pure_delay_frames)
        plot_residuals_vs_magnitude(out / "residuals_vs_magnitude.png", [res], references=refs)
        plot_psd_before_after(out / "psd_before_after.png", psd, res, args.plot_mag, loop=loop)
        _write_residual_psd(out / "residual_psd.csv", psd, res, args.plot_mag, loop)
        plot_zonal_sensitivity(out / "wfs_sensitivity.png", telescope=config.telescope,
                               wfs=config.wfs)
    tot = np.sqrt(res.total_residual_variance_m2()) / PM
    print(f"{psd.name}: {psd.n_modes} modes, open-loop {np.sqrt(res.total_open_loop_variance_m2()) / PM:.2f} pm; "
          f"{args.controller}, rates {rates} Hz, {npixs} px, WFS {args.wfs or config.wfs.noise_model}")
    if (args.wfs or config.wfs.noise_model) == "zernike":
        for n_pix in np.unique(res.n_pix):
            row = res.noise_ratio_to_ideal_by_mag[np.flatnonzero(res.n_pix == n_pix)[0]]
            print(f"noise ratio to ideal sensor per mode ({n_pix} px): "
                  + " ".join(f"{v:.2f}" for v in row))
    ref_tot = {k: np.sqrt(v.total_residual_variance_m2()) / PM for k, v in refs.items()}
    for i, (m, t, r) in enumerate(zip(res.magnitudes, tot, res.rate_hz)):
        extra = "".join(f", {k} {v[i]:.3f}" for k, v in ref_tot.items())
        print(f"  V = {m:5.1f}: residual {t:8.3f} pm RMS at {r:g} Hz{extra}")
    print(f"wrote {final_out(args)}/residuals.csv, residual_psd.csv, transfer_functions.png, "
          "residuals_vs_magnitude.png, psd_before_after.png, wfs_sensitivity.png")
    return 0
