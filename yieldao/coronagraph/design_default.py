"""Make the shipped apodizers (``yieldao/data/aplc_apodizer_{10,20}pct.fits``).

Run offline: ``python -m yieldao.coronagraph.design_default --design 20pct [--out DIR]``
(one LP of :mod:`yieldao.coronagraph.apodizer_design`, 1-10 min on 2 shared cores). Both
designs use the 128-pixel LUVOIR-A pupil without struts (symmetric in x and y: one
quadrant of variables), apodizer cells of 2 x 2 pixels, the 26.5 mas mask (3.50
lambda0/D) and the dark hole 3.5-12 lambda0/D constrained at 2 px per lambda0/D:

``10pct``
    The STScI small-mask survey recipe: 10 % band, 5 wavelengths, bound 1e-10, Lyot stop
    12 % / 98.2 % of 13.5 m (the paper's Table 2), objective sum(P A).
``20pct``
    The paper's 20 % band (issue 13), chosen by the design search of
    ``studies/apodizer_design_search.py`` (log ``studies/apodizer_design_search_log.jsonl``,
    summarised in ``yieldao/data/aplc_apodizer_20pct.md``): 7 wavelengths, objective
    sum(P A L) (Lyot-transmitted peak amplitude), Lyot-stop outer diameter and LP bound
    as in :data:`RECIPES`.

The measured figures (forward model on the 3 px per lambda0/D product grid over the
design band, over the paper's 20 % band at 5 and 11 wavelengths) are written next to the
FITS as JSON and Markdown, and the recipe and key figures into the FITS header.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes
from ..defaults import CoronagraphParams
from ..wavefront.pupil import make_luvoir_a_pupil
from .aplc import band_wavelengths_m, dark_hole_mask, make_aplc
from .apodizer import APODIZER_10PCT, APODIZER_20PCT, load_apodizer, write_apodizer
from .apodizer_design import design_apodizer
from .throughput import core_throughput

__all__ = ["RECIPES", "design_params", "luvoir_pupil_transmission", "measure"]

#: Design recipes of the shipped apodizers: CoronagraphParams overrides (the geometry the
#: apodizer must be used with, and the LP design band) plus the LP settings.
RECIPES = {
    "10pct": {"file": APODIZER_10PCT,
              "params": {"lyot_inner_fraction": 0.12, "lyot_outer_fraction": 0.982,
                         "fpm_radius_mas": 26.5, "design_bandwidth_fraction": 0.10,
                         "design_n_wavelengths": 5, "bandwidth_fraction": 0.10,
                         "n_wavelengths": 5},
              "contrast": 1e-10, "block": 2, "objective": "transmission"},
    "20pct": {"file": APODIZER_20PCT,
              "params": {"lyot_inner_fraction": 0.12, "lyot_outer_fraction": 0.80,
                         "fpm_radius_mas": 26.5, "design_bandwidth_fraction": 0.20,
                         "design_n_wavelengths": 7, "bandwidth_fraction": 0.20,
                         "n_wavelengths": 9},
              "contrast": 2.5e-10, "block": 2, "objective": "peak"},
}


def design_params(name: str, base: CoronagraphParams = CoronagraphParams()) -> CoronagraphParams:
    """``base`` with the apodizer, geometry (Lyot stop, mask), band and LP recipe of
    ``name`` ("10pct" or "20pct"): the configuration the design is meant for."""
    r = RECIPES[name]
    return dataclasses.replace(base, apodizer=r["file"], design_contrast=r["contrast"],
                               design_objective=r["objective"], design_block=r["block"],
                               **r["params"])


#: Keys of a design's geometry: a shipped apodizer is only valid with these.
GEOMETRY_KEYS = ("lyot_inner_fraction", "lyot_outer_fraction", "fpm_radius_mas")


def luvoir_pupil_transmission(n_pixels: int = 128) -> np.ndarray:
    """LUVOIR-A pupil without struts from the wavefront stage (identical to hcipy's
    ``make_luvoir_a_aperture(with_spiders=False)`` supersampled 8x on the same grid)."""
    return make_luvoir_a_pupil(n_pixels, with_struts=False).transmission


def measure(pupil: np.ndarray, apodizer: np.ndarray, params: CoronagraphParams,
            bandwidth: float, n_wl: int) -> dict:
    """Mean / max dark-hole |E0|^2, integrated and core throughput of a design."""
    wl = band_wavelengths_m(params.band_center_m, bandwidth, n_wl)
    model = make_aplc(pupil, apodizer, params, wavelengths_m=wl)
    e0 = model.unaberrated_field()
    dh = dark_hole_mask(model.image_lod, params.dark_hole_inner_lod, params.dark_hole_outer_lod)
    inten = np.abs(e0) ** 2
    band = inten.mean(axis=0)
    integrated = float(np.sum((pupil * apodizer * model.lyot) ** 2) / np.sum(pupil ** 2))
    thr, _ = core_throughput(model, [6.0, 10.0], "aperture", params.core_radius_lod)
    return {"bandwidth_fraction": bandwidth, "n_wavelengths": n_wl,
            "mean_dark_hole_contrast": float(band[dh].mean()),
            "max_dark_hole_contrast": float(band[dh].max()),
            "mean_dark_hole_contrast_per_wavelength": [float(v) for v in inten[:, dh].mean(1)],
            "integrated_throughput": integrated,
            "core_throughput_0p7lod_at_6lod": float(thr[0]),
            "core_throughput_0p7lod_at_10lod": float(thr[1])}


def write_design(name: str, apodizer: np.ndarray, lp: dict, out, n_pixels: int = 128) -> dict:
    """Measure a design of recipe ``name`` and write its FITS (recipe and key figures in
    the header) and JSON record into ``out``; returns the record."""
    recipe = RECIPES[name]
    params = design_params(name)
    fname = recipe["file"]
    pupil = luvoir_pupil_transmission(n_pixels)
    inside = apodizer[pupil > 0]
    record = {
        "file": fname,
        "made_by": f"python -m yieldao.coronagraph.design_default --design {name}",
        "pupil": f"LUVOIR-A without struts, {n_pixels} px across 15 m",
        "geometry": {k: recipe["params"][k] for k in GEOMETRY_KEYS},
        "lp": {**lp, "objective": recipe["objective"],
               "design_bandwidth_fraction": params.design_bandwidth_fraction,
               "design_n_wavelengths": params.design_n_wavelengths},
        "grey_fraction": float(np.mean((inside > 0.05) & (inside < 0.95))),
        "design_band": measure(pupil, apodizer, params, params.design_bandwidth_fraction,
                               params.design_n_wavelengths),
        "paper_band": measure(pupil, apodizer, params, 0.20, 5),
        "paper_band_9wl": measure(pupil, apodizer, params, 0.20, 9),
        "paper_band_11wl": measure(pupil, apodizer, params, 0.20, 11),
    }
    out = Path(out)
    p20 = record["paper_band_11wl"]
    write_apodizer(out / fname, apodizer, {
        "MADE_BY": record["made_by"], "SOLVER": str(lp.get("solver")),
        "OBJECTIVE": recipe["objective"], "CONTRAST": recipe["contrast"],
        "BANDWIDTH": params.design_bandwidth_fraction, "N_WL": params.design_n_wavelengths,
        "BLOCK": recipe["block"], "N_PIX": n_pixels,
        "LYOT_IN": params.lyot_inner_fraction, "LYOT_OUT": params.lyot_outer_fraction,
        "LYOT_REF": params.lyot_reference_diameter_m, "FPM_MAS": params.fpm_radius_mas,
        "DH_IN": params.dark_hole_inner_lod, "DH_OUT": params.dark_hole_outer_lod,
        "MEAN20": p20["mean_dark_hole_contrast"],
        "CORE10": p20["core_throughput_0p7lod_at_10lod"]})
    atomic_write_bytes(out / fname.replace(".fits", ".json"),
                       (json.dumps(record, indent=2) + "\n").encode())
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", choices=sorted(RECIPES), default="20pct")
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "data"))
    parser.add_argument("--n-pixels", type=int, default=128)
    parser.add_argument("--from-search", nargs=2, metavar=("FITS", "LOG_JSONL"),
                        help="skip the LP: take the apodizer a design-search trial saved "
                             "(studies/apodizer_design_search.py, same recipe) and its LP "
                             "figures from the last line of the log")
    args = parser.parse_args(argv)
    recipe = RECIPES[args.design]
    if args.from_search:
        apod = load_apodizer(args.from_search[0], args.n_pixels)
        rec = json.loads(Path(args.from_search[1]).read_text().strip().splitlines()[-1])
        lp = {"contrast_target": rec["lp_bound"], "transmission": rec["lp_transmission"],
              "n_variables": rec["n_variables"], "n_constraints": rec["n_constraints"],
              "build_time_s": rec["build_s"], "solve_time_s": rec["solve_s"],
              "solver": rec["trial"].get("solver", "HIGHS"), "status": rec["status"],
              "symmetry": "xy", "block": rec["block"]}
    else:
        pupil = luvoir_pupil_transmission(args.n_pixels)
        design = design_apodizer(pupil, design_params(args.design),
                                 contrast=recipe["contrast"], symmetry="xy",
                                 block=recipe["block"], objective=recipe["objective"])
        apod = design.apodizer
        lp = {k: v for k, v in dataclasses.asdict(design).items() if k != "apodizer"}
    record = write_design(args.design, apod, lp, args.out, args.n_pixels)
    print(json.dumps(record, indent=2))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
