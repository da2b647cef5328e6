"""Build the :class:`ContrastSensitivity` product from a pupil and PCA modes (cached).

Paper section 2.3 (``subsec:Modal_Contrast``): E0 is the unaberrated field of the compact
APLC and dE_i the field change per metre RMS of PCA mode i (linearised, appendix
``long_exp_contrast``). In the long-exposure intensity |E0|^2 + sum_i var_i |dE_i|^2 the
two enter separately (the cross terms average out, <a_i> = 0), so each is computed on the
grid where *it* is converged (issue 25): E0, a cancellation to ~1e-5 in amplitude, on a
fine pupil (``static_pupil``, 1024 px by default); dE_i and the off-axis photometry, which
are not cancellations, on the sensitivity pupil (the modes' 128 px by default). Modes and the apodizer are
resampled onto each grid by area weighting (piecewise-constant maps stay exact).

The cache is keyed by the content of every input (pupils, modes, apodizer, parameters,
separations) and the package version; a corrupt or mismatched cache file is recomputed.
E0 and the off-axis photometry, which do not depend on the modes, have their own entries,
so the series of one run share them.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import NpzCache, content_key
from ..defaults import CoronagraphParams
from ..errors import InputError, check_finite
from .aplc import APLC, dark_hole_mask, make_aplc
from .apodizer import resample_area
from .products import ContrastSensitivity
from .throughput import offaxis_photometry, pupil_collecting_area_m2, unocculted_peak_per_lod2

__all__ = ["compute_sensitivity", "throughput_separations_lod"]

CACHE_NAME = "coronagraph-sensitivity"
PHOTOMETRY_CACHE_NAME = "coronagraph-photometry"
STATIC_CACHE_NAME = "coronagraph-static-field"


def throughput_separations_lod(params: CoronagraphParams = CoronagraphParams()) -> np.ndarray:
    """Separations of the throughput curve: 0 to ``throughput_max_separation_lod``."""
    step = params.throughput_step_lod
    return np.arange(0.0, params.throughput_max_separation_lod + step / 2, step)


def _modes_array(modes) -> np.ndarray:
    arr = getattr(modes, "modes", modes)
    arr = check_finite("modes", arr)
    if arr.ndim != 3:
        raise InputError(f"modes must be (n_modes, N, N), got shape {arr.shape}")
    return arr.astype(float)


_FIELD_KEYS = frozenset({"wavelengths_m", "image_lod", "de_per_m", "dark_hole"})
_PHOTOMETRY_KEYS = frozenset({"separation_lod", "core_throughput", "core_area_lod2",
                              "sky_throughput"})


def _build_fields(model: APLC, modes: np.ndarray, params: CoronagraphParams) -> dict:
    """dE_i and the dark hole: the arrays that depend on the modes."""
    dh = dark_hole_mask(model.image_lod, params.dark_hole_inner_lod, params.dark_hole_outer_lod)
    return {"wavelengths_m": model.wavelengths_m, "image_lod": model.image_lod,
            "de_per_m": model.field_sensitivities(modes), "dark_hole": dh}


def _static_field(transmission: np.ndarray, apodizer, params: CoronagraphParams,
                  diameter_m: float, cache: NpzCache | None) -> np.ndarray:
    """E0 on the static pupil (cached by everything it depends on, not the modes)."""
    apod = None if apodizer is None else resample_area(apodizer, transmission.shape[0])
    key = content_key(transmission, apod, params, diameter_m)
    got = None if cache is None else cache.get(STATIC_CACHE_NAME, key)
    if got is not None and set(got) == {"e0"}:
        return got["e0"]
    e0 = make_aplc(transmission, apod, params, diameter_m=diameter_m).unaberrated_field()
    if cache is not None:
        cache.put(STATIC_CACHE_NAME, key, {"e0": e0})
    return e0


def _photometry(model: APLC, params: CoronagraphParams, sep: np.ndarray, diameter_m: float,
                cache: NpzCache | None) -> dict:
    """The off-axis photometry (throughput curves), which does not depend on the modes.

    It costs more than 40 modes' dE_i, and every series of a run shares the same pupil,
    apodizer and band, so it has its own cache entry (keyed by everything it depends on)
    and is computed once per run instead of once per series.
    """
    key = content_key(model.pupil_transmission, model.apodizer, params, sep, diameter_m)
    got = None if cache is None else cache.get(PHOTOMETRY_CACHE_NAME, key)
    if got is not None and set(got) == _PHOTOMETRY_KEYS:
        return got
    thr, area, sky = offaxis_photometry(model, sep, params.core_definition,
                                        params.core_radius_lod)
    arrays = {"separation_lod": sep, "core_throughput": thr, "core_area_lod2": area,
              "sky_throughput": sky}
    if cache is not None:
        cache.put(PHOTOMETRY_CACHE_NAME, key, arrays)
    return arrays


def compute_sensitivity(pupil, modes, apodizer: np.ndarray | None,
                        params: CoronagraphParams = CoronagraphParams(), *,
                        static_pupil=None, separations_lod: np.ndarray | None = None,
                        cache_dir: str | Path | None = None, label: str = "",
                        metadata: dict | None = None) -> ContrastSensitivity:
    """E0, dE_i and the throughput curve of the compact APLC for the given modes.

    Parameters
    ----------
    pupil : Pupil or (N, N) array
        Entrance pupil of the dE_i and photometry model (``Pupil.transmission`` is used;
        its array spans D), e.g. ``make_luvoir_a_pupil(params.sensitivity_pupil_npix)``.
    modes : ModalBasis or (n_modes, n, n) array
        Orthonormal OPD modes (mean of Z_i^2 over the pupil = 1; coefficients in m RMS),
        on any grid spanning D: resampled by area onto the pupil's.
    apodizer : (k, k) array or None
        Apodizer transmission spanning D at any resolution (resampled by area onto each
        pupil grid; the shipped designs are 64 x 64 cells), None = clear.
    params : CoronagraphParams
    static_pupil : Pupil or (N', N') array, optional
        Entrance pupil of the E0 model (default ``pupil``), e.g.
        ``make_luvoir_a_pupil(params.pupil_npix)``.
    separations_lod : array, optional
        Throughput-curve separations (default :func:`throughput_separations_lod`).
    cache_dir : path, optional
        Directory of the content-keyed NPZ cache (no caching when None).
    label, metadata : provenance stored in the product.
    """
    transmission = np.asarray(getattr(pupil, "transmission", pupil), float)
    n = transmission.shape[-1]
    static = transmission if static_pupil is None else \
        np.asarray(getattr(static_pupil, "transmission", static_pupil), float)
    diameter_m = float(getattr(pupil, "diameter_m", 15.0))
    z = _modes_array(modes)
    if z.shape[1] != z.shape[2]:
        raise InputError(f"modes must be square maps, got {z.shape[1:]}")
    z = resample_area(z, n, "modes") * (transmission > 0)
    apod = None if apodizer is None else resample_area(apodizer, n)
    sep = throughput_separations_lod(params) if separations_lod is None \
        else np.atleast_1d(np.asarray(separations_lod, float))
    model = make_aplc(transmission, apod, params, diameter_m=diameter_m)
    cache = None if cache_dir is None else NpzCache(cache_dir)
    arrays = None
    if cache is not None:
        key = content_key(transmission, z, model.apodizer, params, sep, diameter_m)
        arrays = cache.get(CACHE_NAME, key)
        if arrays is not None and set(arrays) != _FIELD_KEYS | _PHOTOMETRY_KEYS:
            arrays = None
    if arrays is None:
        arrays = _build_fields(model, z, params)
        arrays.update(_photometry(model, params, sep, diameter_m, cache))
        if cache is not None:
            cache.put(CACHE_NAME, key, arrays)
    e0 = _static_field(static, apodizer, params, diameter_m, cache)
    pupil_label = str(getattr(pupil, "label", "") or getattr(pupil, "name", "") or "pupil")
    return ContrastSensitivity(band_center_m=params.band_center_m, diameter_m=diameter_m,
                               label=label, metadata=dict(metadata or {}),
                               peak_per_lod2=unocculted_peak_per_lod2(model),
                               bandwidth_fraction=float(params.bandwidth_fraction),
                               collecting_area_m2=pupil_collecting_area_m2(transmission,
                                                                           diameter_m),
                               pupil_id=f"{pupil_label}:{content_key(transmission, version='')[:16]}",
                               pupil_npix=int(n), static_pupil_npix=int(static.shape[-1]),
                               e0=e0, **arrays)
