"""``yieldao modes``: PCA modes, PSDs and the Table-1 style table of an OPD series."""
from __future__ import annotations

from pathlib import Path

from ..._fitsmeta import file_provenance
from ..._io import atomic_path
from ..telescopes import apply_telescope
from .args import (Steps, add_progress_argument, add_series_file_arguments,
                   add_telescope_argument, check_mode_count, final_out,
                   positive_int)
from ...defaults import PM
from ...wavefront import get_series, modal_psd, modes_table, pca_decompose, write_modes_fits, write_psd_csv
from ...wavefront.plots import plot_modes, plot_psds
from ...wavefront.series import write_opd_fits

COMMAND = "modes"
#: The outputs appear together or not at all (``yieldao._io.staged_output``).
STAGED_OUTPUT = True
HELP = ("wavefront stage: decompose an OPD time series into orthonormal PCA modes and "
        "their one-sided temporal PSDs (paper section 2)")


def add_arguments(p):
    p.add_argument("--series", default="B",
                   help="A, B, C (synthetic LM-like series), random (segment pistons) or a "
                        "FITS/NPY/NPZ cube path (default B)")
    p.add_argument("--n-modes", type=positive_int, default=None,
                   help="modes to keep (default: config series.n_modes = 50)")
    p.add_argument("--seed", type=int, default=0, help="temporal realisation of synthetic series")
    add_series_file_arguments(p)
    add_telescope_argument(p)
    p.add_argument("--highpass-hz", type=float, default=None,
                   help="low-frequency cut-off [Hz] (synthetic default 1, files: none)")
    p.add_argument("--write-series", action="store_true",
                   help="also write the OPD cube as series.fits")
    add_progress_argument(p)
    p.add_argument("--out", default="yieldao-out/modes", help="output folder")


def run(args, config) -> int:
    config = apply_telescope(args, config, design=True)   # the series need the pupil only
    out = Path(args.out)
    with Steps(5, "yieldao modes", enabled=not args.no_progress) as bar:
        lines = _run(args, config, out, bar.step)
    print("\n".join(lines))
    return 0


def _run(args, config, out: Path, step) -> list:
    """The command's work; ``step(text)`` ticks the progress bar (the PCA takes ~1 min).
    Returns the summary lines printed once the bar is closed."""
    step(f"series {args.series}")
    series = get_series(args.series, config, seed=args.seed, highpass_hz=args.highpass_hz)
    check_mode_count(args.n_modes, series.n_frames,
                     f"a PCA of {series.n_frames} frames has at most that many modes")
    n_modes = config.series.pca_modes(args.series) if args.n_modes is None else args.n_modes
    if args.series == "random" and args.n_modes is None:
        n_modes = 120
    step(f"PCA of {series.n_frames} frames ({int(series.mask.sum())} pupil pixels)")
    basis = pca_decompose(series, n_modes=min(n_modes, series.n_frames))
    step(f"PSDs of {basis.n_modes} modes")
    psd = modal_psd(basis)
    table = modes_table(basis, psd)
    step("modes.fits, psd.csv, tables")
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "modes_table.csv") as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    provenance = {"SRCNAME": str(args.series)}
    if args.series not in ("A", "B", "C", "random"):
        provenance.update(file_provenance(args.series, "SRC"))
    else:
        provenance["SRCSEED"] = int(args.seed)
    if args.frame_rate is not None:
        provenance["SRCRATE"] = float(args.frame_rate)   # [Hz] given on the command line
    if args.highpass_hz is not None:
        provenance["HPASSHZ"] = float(args.highpass_hz)  # [Hz] given on the command line
    write_modes_fits(basis, out / "modes.fits", provenance, config=config)
    write_psd_csv(psd, out / "psd.csv")
    step("figures")
    plot_modes(basis, out / "modes.png")
    plot_psds(psd, out / "psd.png")
    if args.write_series:
        write_opd_fits(series, out / "series.fits", config=config, provenance=provenance)
    return [f"series {series.name}: {series.n_frames} frames at {series.sample_rate_hz:g} "
            f"Hz, total RMS {series.rms_m() / PM:.2f} pm",
            table.head(10).to_string(index=False, float_format=lambda v: f"{v:.3g}"),
            f"wrote {final_out(args)}/modes_table.csv, modes.fits, psd.csv, modes.png, psd.png"]
