"""Export to the yield-input-package (YIP) convention shared by AYO-style yield codes.

A YIP is a folder of FITS files (the layout read by e.g. yippy, Spohn et al.; used by
AYO/EXOSIMS-class codes to take a coronagraph from an optical model):

``stellar_intens.fits``
    (n_diam, M, M) on-axis stellar intensity -- here the long-exposure post-AO map of
    the paper's eq. ``MeanContrast_calculation`` at one guide-star magnitude, for a point
    star (one stellar diameter, 0 lambda/D).
``stellar_intens_diam_list.fits``
    (n_diam,) stellar angular diameters [lambda/D].
``offax_psf.fits``
    (n_offsets, M, M) PSFs of an off-axis point source through the coronagraph.
``offax_psf_offset_list.fits``
    (n_offsets, 2) source offsets (x, y) [lambda/D], along +x (the compact model is
    azimuthally symmetric to the precision of the pupil).
``sky_trans.fits``
    (M, M) transmission of a uniform sky background: at each pixel, the total throughput
    of a point source placed there (energy reaching the science grid over the energy
    entering the telescope), interpolated in radius from the off-axis PSFs.

Intensities are *fractions of the energy entering the telescope per pixel* (band
average), so stellar leakage and planet PSFs share one unit. Headers carry PIXSCALE
[lambda/D per pixel], LAMBDA, MINLAM, MAXLAM [micron], D, D_INSC [m], XCENTER/YCENTER
(0-based pixel of the star), N_LAM, and this package's provenance keys.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .._fourier import centered_coords
from .._io import atomic_path
from ..errors import InputError, check_finite

__all__ = ["offaxis_psfs", "write_yield_input_package"]


def _energy_scale(model) -> np.ndarray:
    """Per-wavelength factor turning normalised intensity into energy fraction per pixel."""
    du = model.image_lod[1] - model.image_lod[0]
    energy_in = np.sum(np.abs(model.pupil_transmission) ** 2) / model.n_pixels ** 2
    return np.abs(model.peak_amplitude) ** 2 * du ** 2 / energy_in


def offaxis_psfs(model, offsets_lod) -> np.ndarray:
    """Band-averaged off-axis PSFs (n_offsets, M, M) in energy fraction per pixel."""
    s = np.atleast_1d(check_finite("offsets_lod", offsets_lod)).astype(float)
    if s.ndim != 1 or np.any(s < 0):
        raise InputError("offsets_lod must be a 1-D array of separations >= 0")
    n = model.n_pixels
    x = centered_coords(n, 1.0 / n)
    ratio = model.band_center_m / model.wavelengths_m
    scale = _energy_scale(model)
    out = np.empty((s.size, model.image_lod.size, model.image_lod.size))
    for i, sep in enumerate(s):
        tilt = np.exp(2j * np.pi * sep * ratio[:, None] * x[None, :])       # (n_wl, N)
        field = model.entrance[None] * tilt[:, None, :]
        img = np.abs(model.propagate_apodized(field)) ** 2                   # normalised
        out[i] = np.mean(img * scale[:, None, None], axis=0)
    return out


def _header(fits, model, diameter_m, inscribed_m, extra):
    h = fits.Header()
    u = model.image_lod
    h["PIXSCALE"] = (float(u[1] - u[0]), "lambda/D per pixel (lambda = LAMBDA)")
    h["LAMBDA"] = (model.band_center_m * 1e6, "central wavelength [micron]")
    h["MINLAM"] = (float(model.wavelengths_m.min()) * 1e6, "shortest wavelength [micron]")
    h["MAXLAM"] = (float(model.wavelengths_m.max()) * 1e6, "longest wavelength [micron]")
    h["N_LAM"] = (int(model.wavelengths_m.size), "wavelengths averaged")
    h["D"] = (float(diameter_m), "telescope diameter defining lambda/D [m]")
    h["D_INSC"] = (float(inscribed_m), "inscribed diameter [m]")
    c = float(np.interp(0.0, u, np.arange(u.size)))
    h["XCENTER"] = (c, "star position, 0-based pixel (x)")
    h["YCENTER"] = (c, "star position, 0-based pixel (y)")
    h["BUNIT"] = ("fraction of telescope energy per pixel", "band average")
    h["DESIGN"] = ("yieldao compact LUVOIR-A APLC", "")
    for k, v in extra.items():
        h[f"HIERARCH YIELDAO {k}"] = v
    return h


def write_yield_input_package(out_dir, model, intensity_map, *, diameter_m: float = 15.0,
                              inscribed_m: float = 13.5, offsets_lod=None,
                              provenance: dict | None = None) -> Path:
    """Write a YIP folder for one long-exposure stellar intensity map.

    Parameters
    ----------
    out_dir : path
    model : yieldao.coronagraph.aplc.APLC
        The coronagraph the map was computed with (same grid and band).
    intensity_map : (M, M) float
        Band-averaged normalised intensity (``ContrastSensitivity.intensity``) at one
        guide-star magnitude.
    offsets_lod : array, optional
        Off-axis PSF offsets [lambda/D] (default 0 to 13 by 0.5).
    provenance : dict, optional
        Scalars written to every header (scenario, magnitude, package version, ...).
    """
    from astropy.io import fits

    from .. import __version__
    img = check_finite("intensity_map", intensity_map)
    m = model.image_lod.size
    if img.shape != (m, m):
        raise InputError(f"intensity_map must be ({m}, {m}) like the model's grid, got "
                         f"{img.shape}")
    offsets = np.arange(0.0, 13.01, 0.5) if offsets_lod is None else np.asarray(offsets_lod)
    extra = {"VERSION": __version__, **{str(k).upper(): v for k, v in (provenance or {}).items()
                                        if isinstance(v, (int, float, str, bool))}}
    hdr = _header(fits, model, diameter_m, inscribed_m, extra)
    scale = float(np.mean(_energy_scale(model)))
    psfs = offaxis_psfs(model, offsets)
    total = psfs.sum(axis=(1, 2))                                   # throughput vs offset
    u = model.image_lod
    r = np.hypot(u[None, :], u[:, None])
    sky = np.interp(r, offsets, total)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "stellar_intens.fits": (img * scale)[None],
        "stellar_intens_diam_list.fits": np.array([0.0]),
        "offax_psf.fits": psfs,
        "offax_psf_offset_list.fits": np.column_stack([offsets, np.zeros_like(offsets)]),
        "sky_trans.fits": sky,
    }
    for name, data in files.items():
        with atomic_path(out / name) as tmp:
            fits.PrimaryHDU(np.asarray(data, dtype=np.float64), header=hdr).writeto(
                tmp, overwrite=True)
    return out
