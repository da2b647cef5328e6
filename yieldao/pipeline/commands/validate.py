"""``yieldao validate``: time-domain simulation and frame-by-frame propagation vs the
analytic AO and contrast model (issue 12; see :mod:`yieldao.pipeline.validate`)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .args import (add_series_file_arguments, add_telescope_argument, add_wfs_argument,
                   choice_list, final_out, magnitude_list, positive_int)
from ..telescopes import apply_telescope
from ...errors import InputError
from ..sensors import WFS_KINDS
from ..validate import ValidationSettings, run_validation

COMMAND = "validate"
#: The outputs appear together or not at all (``yieldao._io.staged_output``).
STAGED_OUTPUT = True
HELP = ("check the analytic model: frame-by-frame closed-loop simulation of the optimised "
        "controllers and APLC propagation of the residual OPD frames vs the transfer-function "
        "residuals and the modal contrast formula (paper sections 2.3, 3, 4)")

#: Controllers the time-domain simulation runs (``bound`` is a variance, not a controller).
SIMULATED_CONTROLLERS = ("integrator", "predictive", "lqg")


def add_arguments(p):
    p.add_argument("--series", default="B",
                   help="A, B, C or an OPD cube file (FITS/NPY) (default B)")
    p.add_argument("--controller", default="integrator,predictive,lqg",
                   type=choice_list(SIMULATED_CONTROLLERS, "integrator,predictive"),
                   help="comma list of integrator, predictive, lqg (default all three)")
    p.add_argument("--mags", default="-4,0,5", type=magnitude_list,
                   help="guide-star V magnitudes: a comma list or 'start:stop:step' "
                        "(default -4,0,5)")
    p.add_argument("--rate", type=float, default=1000.0,
                   help="loop rate [Hz] of the simulated loop (default 1000)")
    p.add_argument("--npix", type=positive_int, default=None,
                   help="WFS pixels across the pupil (default config "
                        "wfs.pixels_across_pupil = 64)")
    add_wfs_argument(p, WFS_KINDS)
    p.add_argument("--frames", type=int, default=40_000,
                   help="simulated loop frames per realisation (>= 1000; default 40000)")
    p.add_argument("--realisations", type=positive_int, default=4,
                   help="independent noise/disturbance realisations of the simulation "
                        "(default 4)")
    p.add_argument("--pupil-frames", type=int, default=2000,
                   help="OPD frames propagated through the APLC per controller and magnitude "
                        "(0: no pupil-plane check; default 2000)")
    p.add_argument("--truncation-frames", type=int, default=2000,
                   help="frames of the open-loop truncation check (0: skip; default 2000)")
    p.add_argument("--drive", choices=("synthetic", "cube"), default="synthetic",
                   help="what drives the simulated loop: Gaussian series drawn from the "
                        "modal PSDs (synthetic, default) or the cube's own PCA coefficients "
                        "resampled to the loop rate (cube: shares no PSD estimate with the "
                        "analytic model; --frames is then the cube's length)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the synthetic series and of the simulated noise (default 0)")
    p.add_argument("--out", default="yieldao-out/validate", help="output folder")
    add_series_file_arguments(p)
    add_telescope_argument(p)


def run(args, config) -> int:
    config = apply_telescope(args, config)
    ctrls = list(args.controller)
    n_pix = config.wfs.pixels_across_pupil if args.npix is None else args.npix
    for name, v, lo in (("--frames", args.frames, 1000), ("--realisations", args.realisations, 1),
                        ("--pupil-frames", args.pupil_frames, 0),
                        ("--truncation-frames", args.truncation_frames, 0),
                        ("--npix", n_pix, 1)):
        if v < lo:
            raise InputError(f"{name} = {v} must be >= {lo}")
    if not args.rate > 0:
        raise InputError(f"--rate = {args.rate} must be > 0")
    if args.wfs is not None:       # the one sensor constructor reads config wfs.noise_model
        config = dataclasses.replace(config, wfs=dataclasses.replace(config.wfs,
                                                                     noise_model=args.wfs))
    s = ValidationSettings(rate_hz=args.rate, n_pix=n_pix, n_frames=args.frames,
                           n_realisations=args.realisations, n_pupil_frames=args.pupil_frames,
                           n_truncation_frames=args.truncation_frames, seed=args.seed,
                           drive=args.drive)
    out = Path(args.out)
    r = run_validation(args.series, ctrls, np.asarray(args.mags, float), out, config, s,
                       store=final_out(args) / "cache")
    v = r["validation"]
    print(f"yieldao validate: {len(v)} (controller, magnitude, mode) rows -> {final_out(args)}")
    for (c, m), t in v.groupby(["controller", "magnitude"], sort=False):
        tot = (t.simulated_rms_pm ** 2).sum() ** 0.5 / (t.analytic_rms_pm ** 2).sum() ** 0.5
        print(f"  {c:10s} V={m:5.1f}: simulated/analytic RMS per mode "
              f"{t.ratio.min():.3f}-{t.ratio.max():.3f}, total {tot:.3f}")
    for _, row in r["contrast"].iterrows():
        print(f"  {row.controller:10s} V={row.magnitude:5.1f}: contrast propagated "
              f"{row.simulated_contrast:.3e} / modal {row.modal_contrast:.3e} = {row.ratio:.3f}")
    if r["truncation"]:
        t = r["truncation"]
        print(f"  truncation ({t['n_modes']} PCs, {t['n_frames']} frames): full "
              f"{t['full_mean']:.3e}, mean difference {t['diff_mean']:.2e} "
              f"({100 * t['relative_diff']:.2f} %), std {t['diff_std']:.2e}")
    return 0
