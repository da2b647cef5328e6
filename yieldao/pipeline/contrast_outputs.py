"""Files of the contrast stage: map FITS, radial-profile ECSV and the Fig. 10/12/13 PNGs."""
from __future__ import annotations

from pathlib import Path

from astropy.table import Table

from .._io import atomic_path
from ..contrast.fits_io import to_fits
from ..contrast.plots import plot_contrast_vs_magnitude, plot_npix_sweep, plot_residual_sigma
from .scenario import scenario_provenance

__all__ = ["write_profiles_csv", "write_contrast_outputs"]


def write_profiles_csv(maps, path):
    """ECSV of the radial profiles: one row per (scenario, magnitude, separation)."""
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
    with atomic_path(path) as tmp:
        t.write(tmp, format="ascii.ecsv", overwrite=True)



def write_contrast_outputs(maps: dict, out, fig12=(), fig13=(), config=None) -> None:
    """Write every map (``contrast_<label>.fits``), ``profiles.ecsv`` and the figures.

    ``maps``: {ContrastScenario: ContrastMap}; ``fig12``/``fig13``: the scenarios of those
    figures (the others with series A/B/C make Fig. 10); ``config``: recorded in each FITS
    file (CONFIG extension) with the scenario and, for a series file, its SHA-256.
    """
    out = Path(out)
    for sc, cmap in maps.items():
        to_fits(cmap, out / f"contrast_{sc.label()}.fits", config=config,
                provenance=scenario_provenance(sc))
    write_profiles_csv([(sc.label(), m) for sc, m in maps.items()], out / "profiles.ecsv")
    fig12, fig13 = list(fig12), list(fig13)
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
