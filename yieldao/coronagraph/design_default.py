"""Make, verify and describe the shipped apodizers (``yieldao/data/aplc_apodizer_*.fits``).

Run offline: ``python -m yieldao.coronagraph.design_default --design NAME [--out DIR]``
(one LP of :mod:`yieldao.coronagraph.apodizer_design`, 1-3 min on 2 cores). Every recipe
designs an apodizer of ``cells`` x ``cells`` cells whose constraints are computed on the
area-exact LUVOIR-A pupil (no struts) at ``design_pupil_npix`` = 1024 px, then

1. **verifies** it on the pupil at twice that sampling (2048 px), with the science image
   sampled as the products are (3 px per lambda0/D) and twice as finely: the design is
   written only if the static dark-hole mean over the paper's 20 % band (9 wavelengths)
   is at most ``target_mean`` in all three and moves by at most ``MAX_2N_RATIO`` (issue
   25: the old 128-px designs gave 8.5e-11 on their grid and 1.1e-7 at 256 px);
2. measures it (band sampling, core throughput at 6 and 10 lambda0/D, inner working
   angle) and writes the FITS (cells, recipe and key figures in the header), a JSON
   record and a Markdown summary next to it.

Recipes (20 % band = the paper's Table 2; mask radius in mas at 550 nm on 15 m, where
lambda0/D = 7.56 mas; Lyot-stop fractions of the 13.5 m inscribed diameter):

``20pct-paper``
    The paper's geometry (Table 2, section 2.3): mask 26.5 mas = 3.50 lambda0/D, Lyot
    stop 12 % / 98.2 %.
``20pct-lit``
    The literature's 18-20 % geometry (STScI's finalized LUVOIR-A APLC for an 18 %
    band, aplc_optimization ``finalized_designs/LUVOIR``): mask 3.82 lambda0/D, Lyot
    stop 19.5 % / 96.5 %.
``20pct-lyot80``
    The paper's mask with the Lyot stop closed to 12 % / 80 % (the package's previous
    default geometry, kept for comparison).
``10pct``
    The paper's geometry over a 10 % band (STScI's recipe for it: 5 wavelengths,
    1e-10 per pixel), constrained at 2.5 px per lambda0/D: at 2 px its dark-hole mean
    rose from 5.3e-11 to 8.1e-11 with the image sampled twice as finely (the
    verification's limit is 1.5x).

Which one is the package default, and why, is :data:`DEFAULT_RECIPE`'s comment.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes
from ..defaults import TELESCOPE_PRESETS, CoronagraphParams, TelescopeParams
from ..errors import InputError
from ..wavefront.pupil import make_pupil, pupil_file_sampling
from .aplc import band_wavelengths_m, dark_hole_mask, fpm_radius_lod, make_aplc
from .apodizer import resample_area, write_apodizer
from .apodizer_design import design_apodizer
from .throughput import core_throughput

__all__ = ["RECIPES", "DEFAULT_RECIPE", "telescope_geometry", "OFF_AXIS_LYOT_STOP",
           "HWO_LYOT_STOP", "MAX_2N_RATIO", "GEOMETRY_KEYS", "design_params",
           "luvoir_pupil_transmission", "measure", "evaluate_design", "verify_design",
           "verification_text", "inner_working_angle_lod"]

#: A design ships only if its static dark-hole mean at twice the design sampling is
#: within this factor of the value at the design sampling (issue 25).
MAX_2N_RATIO = 1.5

#: Design recipes: CoronagraphParams overrides (the geometry the apodizer must be used
#: with, and the LP design band), the LP's per-pixel bound, the largest static mean the
#: verification accepts, and the LP settings.
RECIPES = {
    "20pct-paper": {"file": "aplc_apodizer_20pct_paper.fits",
                    "params": {"lyot_inner_fraction": 0.12, "lyot_outer_fraction": 0.982,
                               "fpm_radius_mas": 26.5},
                    "contrast": 2.5e-10, "target_mean": 1e-10},
    "20pct-lit": {"file": "aplc_apodizer_20pct_lit.fits",
                  "params": {"lyot_inner_fraction": 0.195, "lyot_outer_fraction": 0.965,
                             "fpm_radius_mas": 28.92},
                  "contrast": 1.8e-10, "target_mean": 1e-10},
    "20pct-lyot80": {"file": "aplc_apodizer_20pct_lyot80.fits",
                     "params": {"lyot_inner_fraction": 0.12, "lyot_outer_fraction": 0.80,
                                "fpm_radius_mas": 26.5},
                     "contrast": 2.5e-10, "target_mean": 1e-10},
    "10pct": {"file": "aplc_apodizer_10pct.fits",
              "params": {"lyot_inner_fraction": 0.12, "lyot_outer_fraction": 0.982,
                         "fpm_radius_mas": 26.5, "design_bandwidth_fraction": 0.10,
                         "design_n_wavelengths": 5, "bandwidth_fraction": 0.10,
                         "n_wavelengths": 5, "design_image_sampling_px_per_lod": 2.5},
              "contrast": 1e-10, "target_mean": 1e-10},
}
#: Lyot stop (inner, outer fraction of the inscribed diameter) of an off-axis telescope's
#: APLC: an unobscured disc of 0.95 (LUVOIR-B: core throughput 0.233 at 10 lambda0/D).
OFF_AXIS_LYOT_STOP = (0.0, 0.95)
#: The HWO presets' Lyot stop, from the geometry search of
#: ``studies/hwo_geometry_search.py`` (``studies/results/hwo_geometry_search.md``): with
#: the outer-ring corner segments kept, the outline's flats touch the inscribed circle and
#: a 0.95 disc leaves a median 0.05 D of lit pupil outside it, so the LP darkens the
#: apodizer's edge (transmission 0.40, core throughput 0.10); 10 % / 87.5 % gives 0.19 at
#: the same dark hole, mask and bound (verified at 2N).
HWO_LYOT_STOP = (0.10, 0.875)


def telescope_geometry(tel: TelescopeParams, lyot_stop: tuple | None = None) -> dict:
    """The APLC geometry of a telescope (issue 30; CoronagraphParams overrides): the
    default design's mask in lambda/D (its radius in mas scaled by the diameters; dark
    hole 3.5-12 lambda/D over 20 %) and a Lyot stop referred to the telescope's inscribed
    diameter -- ``lyot_stop`` (inner, outer fractions), by default
    :data:`OFF_AXIS_LYOT_STOP` for an off-axis telescope and the default design's 19.5 %
    / 96.5 % annulus for an on-axis one (LUVOIR-A: the default geometry itself). The
    recipe of every preset's design and of a user pupil's (``yieldao coronagraph
    --telescope FILE --design``)."""
    lit = RECIPES["20pct-lit"]["params"]
    if lyot_stop is None:
        lyot_stop = OFF_AXIS_LYOT_STOP if tel.off_axis else (lit["lyot_inner_fraction"],
                                                             lit["lyot_outer_fraction"])
    inner, outer = (float(v) for v in lyot_stop)
    return {"lyot_inner_fraction": inner, "lyot_outer_fraction": outer,
            "lyot_reference_diameter_m": tel.inscribed_diameter_m,
            "fpm_radius_mas": lit["fpm_radius_mas"] * TelescopeParams().circumscribed_diameter_m
            / tel.circumscribed_diameter_m}


def _off_axis_recipe(preset: str, lyot_stop: tuple | None = None) -> dict:
    """The APLC recipe of an off-axis preset: :func:`telescope_geometry`, 20 % band."""
    return {"file": f"aplc_apodizer_{preset.replace('-', '_')}_20pct.fits", "telescope": preset,
            "params": telescope_geometry(TELESCOPE_PRESETS[preset], lyot_stop),
            "contrast": 1.8e-10, "target_mean": 1e-10}


RECIPES.update({"luvoir-b-20pct": _off_axis_recipe("luvoir-b")})
RECIPES.update({f"{p}-20pct": _off_axis_recipe(p, HWO_LYOT_STOP)
                for p in ("hwo-eac1-like", "hwo-37-hex")})

#: The recipe of the package's default apodizer (``CoronagraphParams.apodizer``).
DEFAULT_RECIPE = "20pct-lit"
#: Old names (the 2026-12 convergence check script) -> recipes.
_ALIASES = {"20pct": DEFAULT_RECIPE}

#: Keys of a design's geometry: a shipped apodizer is only valid with these.
GEOMETRY_KEYS = ("lyot_inner_fraction", "lyot_outer_fraction", "fpm_radius_mas",
                 "lyot_reference_diameter_m")
#: Common LP settings of the recipes (overridable per recipe).
_LP_DEFAULTS = {"design_bandwidth_fraction": 0.20, "design_n_wavelengths": 7,
                "bandwidth_fraction": 0.20, "n_wavelengths": 9, "design_objective": "peak",
                "design_pupil_npix": 1024, "design_apodizer_npix": 64}


def _recipe(name: str) -> dict:
    name = _ALIASES.get(name, name)
    if name not in RECIPES:
        raise InputError(f"unknown design recipe {name!r}; known: {sorted(RECIPES)}")
    return RECIPES[name]


def recipe_telescope(name: str) -> TelescopeParams:
    """The telescope a recipe designs for (:data:`~yieldao.defaults.TELESCOPE_PRESETS`;
    LUVOIR-A unless the recipe names another)."""
    return TELESCOPE_PRESETS[_recipe(name).get("telescope", "luvoir-a")]


def design_params(name: str, base: CoronagraphParams = CoronagraphParams()) -> CoronagraphParams:
    """``base`` with the apodizer, geometry (Lyot stop, mask), band and LP recipe of
    ``name``: the configuration the design is meant for."""
    r = _recipe(name)
    over = {**_LP_DEFAULTS, **r["params"]}
    return dataclasses.replace(base, apodizer=r["file"], design_contrast=r["contrast"], **over)


def luvoir_pupil_transmission(n_pixels: int = 128, gap_padding: float = 1.0,
                              telescope: TelescopeParams = TelescopeParams()) -> np.ndarray:
    """Area-exact pupil without struts from the wavefront stage (LUVOIR-A by default)."""
    return make_pupil(n_pixels, telescope, with_struts=False,
                      gap_padding=gap_padding).transmission


def inner_working_angle_lod(separation_lod: np.ndarray, throughput: np.ndarray) -> float:
    """Smallest separation where the core throughput reaches half its maximum, by linear
    interpolation between the sampled separations (the usual IWA of yield studies)."""
    sep = np.asarray(separation_lod, float)
    thr = np.asarray(throughput, float)
    half = 0.5 * thr.max()
    i = int(np.argmax(thr >= half))
    if i == 0:
        return float(sep[0])
    t = (half - thr[i - 1]) / (thr[i] - thr[i - 1])
    return float(sep[i - 1] + t * (sep[i] - sep[i - 1]))


def measure(pupil: np.ndarray, apodizer: np.ndarray, params: CoronagraphParams,
            bandwidth: float, n_wl: int, throughput_lod=(6.0, 10.0),
            diameter_m: float = TelescopeParams().circumscribed_diameter_m) -> dict:
    """Mean / max dark-hole |E0|^2, integrated and core throughput of a design on the
    pupil grid of ``pupil`` (``apodizer`` on the same grid; ``diameter_m`` the array's
    width, LUVOIR-A's 15 m by default)."""
    wl = band_wavelengths_m(params.band_center_m, bandwidth, n_wl)
    model = make_aplc(pupil, apodizer, params, wavelengths_m=wl, diameter_m=diameter_m)
    e0 = model.unaberrated_field()
    dh = dark_hole_mask(model.image_lod, params.dark_hole_inner_lod, params.dark_hole_outer_lod)
    inten = np.abs(e0) ** 2
    band = inten.mean(axis=0)
    integrated = float(np.sum((pupil * apodizer * model.lyot) ** 2) / np.sum(pupil ** 2))
    out = {"pupil_npix": int(pupil.shape[0]), "bandwidth_fraction": bandwidth,
           "n_wavelengths": n_wl,
           "mean_dark_hole_contrast": float(band[dh].mean()),
           "max_dark_hole_contrast": float(band[dh].max()),
           "mean_dark_hole_contrast_per_wavelength": [float(v) for v in inten[:, dh].mean(1)],
           "integrated_throughput": integrated}
    if throughput_lod:
        thr, _ = core_throughput(model, list(throughput_lod), "aperture", params.core_radius_lod)
        out.update({f"core_throughput_0p7lod_at_{s:g}lod": float(t)
                    for s, t in zip(throughput_lod, thr)})
    return out


def evaluate_design(apodizer: np.ndarray, params: CoronagraphParams, n_pixels: int,
                    bandwidth: float | None = None, n_wl: int | None = None,
                    throughput_lod=(6.0, 10.0),
                    telescope: TelescopeParams = TelescopeParams()) -> dict:
    """:func:`measure` of an apodizer (any resolution, resampled by area) on the
    area-exact pupil of ``telescope`` (LUVOIR-A by default) of ``n_pixels``, over
    ``params``' band by default."""
    pupil = luvoir_pupil_transmission(n_pixels, telescope=telescope)
    apod = resample_area(apodizer, n_pixels)
    return measure(pupil, apod, params,
                   params.bandwidth_fraction if bandwidth is None else bandwidth,
                   params.n_wavelengths if n_wl is None else n_wl, throughput_lod,
                   diameter_m=telescope.circumscribed_diameter_m)


def verify_design(apodizer: np.ndarray, params: CoronagraphParams, n_pixels: int,
                  target_mean: float = 1e-10, max_ratio: float = MAX_2N_RATIO,
                  image_factor: float = 2.0,
                  telescope: TelescopeParams = TelescopeParams()) -> dict:
    """Static dark-hole mean of a design at ``n_pixels``, at twice that, and at twice that
    with the science image sampled ``image_factor`` x more finely, over ``params``' band.

    ``passed`` when all three are at most ``target_mean`` and the largest is within
    ``max_ratio`` of the smallest: the design's dark hole is then a property of the
    coronagraph, not of the pupil grid (issue 25) nor of the pixel-centre mean's own
    sampling (a design at a 2.2e-10 bound gave 8.8e-11 at 3 px per lambda0/D, 9.7e-11 at
    6 and 1.0e-10 at 12: bright narrow features at the dark-hole edges between the
    samples).

    A user's pupil file (``telescope.pupil_file``) with fewer than 2 ``n_pixels`` across
    its circumscribed diameter has no finer pupil to check the design on: a model at 2N
    would only replicate the file's pixels. The check is then not performed
    (``performed`` false, ``passed`` None, ``reason`` saying why); the dark hole at
    ``n_pixels`` is still measured.
    """
    kw = dict(telescope=telescope)
    at_n = evaluate_design(apodizer, params, n_pixels, throughput_lod=(10.0,), **kw)
    own = pupil_file_sampling(telescope)
    if own is not None and 2 * n_pixels > own:
        return {"pupil_npix": n_pixels, "static_mean_n": at_n["mean_dark_hole_contrast"],
                "static_mean_2n": None, "static_mean_2n_fine_image": None,
                "image_sampling_px_per_lod": params.image_sampling_px_per_lod,
                "ratio_2n": None, "target_mean": target_mean, "max_ratio": max_ratio,
                "core_throughput_10lod": at_n["core_throughput_0p7lod_at_10lod"],
                "performed": False, "passed": None,
                "reason": f"the pupil file has {own} px across its "
                          f"{telescope.circumscribed_diameter_m:.4g} m, so a {2 * n_pixels}-px "
                          "pupil only replicates its pixels; write the pupil at >= "
                          f"{2 * n_pixels} px across to check the design at 2N"}
    at_2n = evaluate_design(apodizer, params, 2 * n_pixels, throughput_lod=(), **kw)
    fine = dataclasses.replace(params, image_sampling_px_per_lod=image_factor
                               * params.image_sampling_px_per_lod)
    at_2n_fine = evaluate_design(apodizer, fine, 2 * n_pixels, throughput_lod=(), **kw)
    means = [m["mean_dark_hole_contrast"] for m in (at_n, at_2n, at_2n_fine)]
    ratio = max(means) / min(means) if min(means) > 0 else np.inf
    return {"pupil_npix": n_pixels, "static_mean_n": means[0], "static_mean_2n": means[1],
            "static_mean_2n_fine_image": means[2],
            "image_sampling_px_per_lod": params.image_sampling_px_per_lod,
            "fine_image_sampling_px_per_lod": fine.image_sampling_px_per_lod,
            "ratio_2n": float(ratio), "target_mean": target_mean, "max_ratio": max_ratio,
            "core_throughput_10lod": at_n["core_throughput_0p7lod_at_10lod"],
            "performed": True,
            "passed": bool(max(means) <= target_mean and ratio <= max_ratio)}


def verification_text(check: dict) -> str:
    """One line of a :func:`verify_design` record: the dark-hole means at N and 2N and
    passed / FAILED, or "not performed" and why."""
    head = f"static dark-hole mean {check['static_mean_n']:.3g} at {check['pupil_npix']} px"
    if not check.get("performed", True):
        return f"{head}; check at {2 * check['pupil_npix']} px not performed: {check['reason']}"
    return (f"{head}, {check['static_mean_2n']:.3g} at {2 * check['pupil_npix']} px "
            f"({'passed' if check['passed'] else 'FAILED'}; target {check['target_mean']:.2g})")


def _throughput_curve(apodizer: np.ndarray, params: CoronagraphParams,
                      telescope: TelescopeParams = TelescopeParams()) -> dict:
    """Core-throughput curve on the sensitivity grid and the inner working angle."""
    n = params.sensitivity_pupil_npix
    pupil = luvoir_pupil_transmission(n, telescope=telescope)
    model = make_aplc(pupil, resample_area(apodizer, n), params,
                      diameter_m=telescope.circumscribed_diameter_m)
    sep = np.arange(0.0, 16.01, 0.25)
    thr, _ = core_throughput(model, sep, "aperture", params.core_radius_lod)
    return {"pupil_npix": n, "separation_lod": sep.tolist(), "core_throughput": thr.tolist(),
            "iwa_lod": inner_working_angle_lod(sep, thr), "max_core_throughput": float(thr.max())}


def design_record(name: str, apodizer: np.ndarray, lp: dict, verification: dict) -> dict:
    """Everything measured of a design of recipe ``name`` (JSON-ready)."""
    recipe = _recipe(name)
    params = design_params(name)
    tel = recipe_telescope(name)
    n = params.design_pupil_npix
    inside = apodizer[luvoir_pupil_transmission(apodizer.shape[0], telescope=tel) > 0]
    record = {
        "file": recipe["file"], "recipe": name,
        "made_by": f"python -m yieldao.coronagraph.design_default --design {name}",
        "telescope": tel.name,
        "pupil": f"{tel.name} without struts, area-exact, {n} px across "
                 f"{tel.circumscribed_diameter_m:g} m (constraints); "
                 f"apodizer {apodizer.shape[0]} x {apodizer.shape[0]} cells",
        "geometry": {k: getattr(params, k) for k in GEOMETRY_KEYS},
        "fpm_radius_lod": fpm_radius_lod(params, tel.circumscribed_diameter_m),
        "lyot_reference_m": params.lyot_reference_diameter_m,
        "lp": {**lp, "objective": params.design_objective,
               "design_bandwidth_fraction": params.design_bandwidth_fraction,
               "design_n_wavelengths": params.design_n_wavelengths},
        "grey_fraction": float(np.mean((inside > 0.05) & (inside < 0.95))),
        "verification": verification,
        "design_band": evaluate_design(apodizer, params, n, params.design_bandwidth_fraction,
                                       params.design_n_wavelengths, telescope=tel),
        "band_5wl": evaluate_design(apodizer, params, n, params.bandwidth_fraction, 5, (),
                                    telescope=tel),
        "band_9wl": evaluate_design(apodizer, params, n, params.bandwidth_fraction, 9, (),
                                    telescope=tel),
        "band_11wl": evaluate_design(apodizer, params, n, params.bandwidth_fraction, 11, (),
                                     telescope=tel),
        "throughput_curve": _throughput_curve(apodizer, params, tel),
    }
    return record


def _markdown(record: dict) -> str:
    g, v, lp = record["geometry"], record["verification"], record["lp"]
    rows = [("design band", record["design_band"]), ("5 wavelengths", record["band_5wl"]),
            ("9 wavelengths (package default)", record["band_9wl"]),
            ("11 wavelengths", record["band_11wl"])]
    lines = [f"# APLC apodizer `{record['file']}` (recipe `{record['recipe']}`)", "",
             f"Made by `{record['made_by']}` (LP of `yieldao.coronagraph.apodizer_design`, "
             f"cvxpy + {lp['solver']}): {lp['n_variables']} variables "
             f"({lp['apodizer_cells']} x {lp['apodizer_cells']} cells, {lp['symmetry']} "
             f"symmetry), {lp['n_constraints']} constraints "
             f"({lp['design_n_wavelengths']} wavelengths over "
             f"{lp['design_bandwidth_fraction']:.0%}, dark hole 3.5-12 lambda0/D at 2 px per "
             f"lambda0/D), per-pixel bound {lp['contrast_target']:.2g}, objective "
             f"{lp['objective']}; constraints on the {lp['pupil_npix']}-px area-exact "
             f"{record.get('telescope', 'LUVOIR-A')} pupil; G {lp['build_time_s']:.0f} s, LP {lp['solve_time_s']:.0f} s "
             f"on 2 cores; status {lp['status']}.", "",
             f"Geometry: mask {g['fpm_radius_mas']:g} mas ({record['fpm_radius_lod']:.2f} "
             f"lambda0/D), Lyot stop {g['lyot_inner_fraction']:.1%} / "
             f"{g['lyot_outer_fraction']:.1%} of {record.get('lyot_reference_m', 13.5):g} m "
             f"(paper Table 2, LUVOIR-A: 26.5 mas, 12 % / "
             f"98.2 %). Grey fraction (0.05 < A < 0.95) of the cells: "
             f"{record['grey_fraction']:.2f}.", "",
             f"**Verification at 2N** (static dark-hole mean over the band, 9 wavelengths): "
             f"{v['static_mean_n']:.3g} at {v['pupil_npix']} px, {v['static_mean_2n']:.3g} "
             f"at {2 * v['pupil_npix']} px, {v['static_mean_2n_fine_image']:.3g} at "
             f"{2 * v['pupil_npix']} px with the image sampled at "
             f"{v['fine_image_sampling_px_per_lod']:g} px per lambda0/D instead of "
             f"{v['image_sampling_px_per_lod']:g} (spread {v['ratio_2n']:.2f}, limit "
             f"{v['max_ratio']}; target <= {v['target_mean']:.0e}): "
             f"{'passed' if v['passed'] else 'FAILED'}.", "",
             f"Inner working angle (core throughput at half its maximum "
             f"{record['throughput_curve']['max_core_throughput']:.3f}): "
             f"{record['throughput_curve']['iwa_lod']:.2f} lambda0/D.", "",
             f"| band sampling ({record['band_9wl']['pupil_npix']} px) | mean DH | max DH "
             "| integrated thr. | core thr. 6 l/D | core thr. 10 l/D |", "|---|---|---|---|---|---|"]
    for label, m in rows:
        c6 = m.get("core_throughput_0p7lod_at_6lod")
        c10 = m.get("core_throughput_0p7lod_at_10lod")
        lines.append(f"| {label} | {m['mean_dark_hole_contrast']:.3g} | "
                     f"{m['max_dark_hole_contrast']:.3g} | {m['integrated_throughput']:.3f} | "
                     f"{'' if c6 is None else f'{c6:.3f}'} | "
                     f"{'' if c10 is None else f'{c10:.3f}'} |")
    return "\n".join(lines) + "\n"


def write_design(name: str, apodizer: np.ndarray, record: dict, out) -> Path:
    """Write a verified design's FITS (cells; recipe and key figures in the header), JSON
    record and Markdown summary into ``out``."""
    if not record["verification"]["passed"]:
        raise InputError(f"design {name!r} failed its verification at 2N "
                         f"({record['verification']}); not written")
    params = design_params(name)
    out = Path(out)
    fname = record["file"]
    b = record["band_9wl"]
    write_apodizer(out / fname, apodizer, {
        "MADE_BY": record["made_by"], "RECIPE": name, "SOLVER": str(record["lp"]["solver"]),
        "OBJECTIVE": params.design_objective, "CONTRAST": params.design_contrast,
        "BANDWIDTH": params.design_bandwidth_fraction, "N_WL": params.design_n_wavelengths,
        "CELLS": apodizer.shape[0], "N_PIX": params.design_pupil_npix,
        "LYOT_IN": params.lyot_inner_fraction, "LYOT_OUT": params.lyot_outer_fraction,
        "LYOT_REF": params.lyot_reference_diameter_m, "FPM_MAS": params.fpm_radius_mas,
        "DH_IN": params.dark_hole_inner_lod, "DH_OUT": params.dark_hole_outer_lod,
        "MEAN": b["mean_dark_hole_contrast"],
        "MEAN_2N": record["verification"]["static_mean_2n"],
        "CORE10": record["verification"]["core_throughput_10lod"]})
    atomic_write_bytes(out / fname.replace(".fits", ".json"),
                       (json.dumps(record, indent=1) + "\n").encode())
    atomic_write_bytes(out / fname.replace(".fits", ".md"), _markdown(record).encode())
    return out / fname


def make_design(name: str):
    """Run the LP of recipe ``name`` and verify it: (apodizer cells, record)."""
    params = design_params(name)
    t = time.perf_counter()
    tel = recipe_telescope(name)
    pupil = luvoir_pupil_transmission(params.design_pupil_npix, params.design_gap_padding,
                                      telescope=tel)
    design = design_apodizer(pupil, params, symmetry="xy",
                             diameter_m=tel.circumscribed_diameter_m)
    lp = design.record()
    # measured as shipped: the FITS holds float32 (the dark hole notices the rounding at
    # the 1e-5 level of its mean)
    cells = design.apodizer.astype(np.float32).astype(float)
    if not design.transmission > 0:
        raise InputError(f"design {name!r}: the LP's optimum transmits no light "
                         f"(status {design.status}): the bound "
                         f"{params.design_contrast:g} is out of reach for this geometry")
    verification = verify_design(cells, params, params.design_pupil_npix,
                                 _recipe(name)["target_mean"], telescope=tel)
    lp["total_time_s"] = time.perf_counter() - t
    return cells, design_record(name, cells, lp, verification)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", choices=sorted(RECIPES), default=DEFAULT_RECIPE)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "data"))
    parser.add_argument("--remeasure", action="store_true",
                        help="skip the LP: verify and describe again the design already in "
                             "--out (its FITS cells and the LP figures of its JSON record)")
    args = parser.parse_args(argv)
    if args.remeasure:
        from astropy.io import fits
        params = design_params(args.design)
        path = Path(args.out) / _recipe(args.design)["file"]
        apod = np.clip(np.asarray(fits.getdata(path), float), 0.0, 1.0)
        lp = json.loads(path.with_suffix(".json").read_text())["lp"]
        record = design_record(args.design, apod, lp, verify_design(
            apod, params, params.design_pupil_npix, _recipe(args.design)["target_mean"],
            telescope=recipe_telescope(args.design)))
    else:
        apod, record = make_design(args.design)
    print(json.dumps({k: record[k] for k in ("file", "verification", "lp")}, indent=1))
    if not record["verification"]["passed"]:
        print(f"design {args.design!r} FAILED verification at 2N: not written", file=sys.stderr)
        return 1
    write_design(args.design, apod, record, args.out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
