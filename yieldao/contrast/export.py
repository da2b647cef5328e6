"""Export to the yield-input-package (YIP) convention shared by AYO-style yield codes.

A YIP is a folder of FITS files, the layout read by yippy (``yippy.Coronagraph(path)``;
Spohn et al.) and by EXOSIMS' ``process_opticalsys_package``:

``stellar_intens.fits``
    (n_diam, M, M) on-axis stellar intensity for each stellar angular diameter of
    ``stellar_intens_diam_list.fits``: the long-exposure post-AO intensity of the paper's
    eq. 20 (``MeanContrast_calculation``) (appendix ``long_exp_contrast``),
    ``|E0|^2 + sum_i <a_i^2> |dE_i|^2``, where the static term is computed for a
    *finite star* (below) and the dynamic (AO-residual) term for a point star.
``stellar_intens_diam_list.fits``
    (n_diam,) stellar angular diameters [lambda0/D], starting at 0, strictly increasing
    (yippy interpolates the cube over it with a cubic spline in log intensity, so at least
    two diameters are required).
``offax_psf.fits``
    (n_offsets, M, M) PSFs of an off-axis point source through the coronagraph.
``offax_psf_offset_list.fits``
    (n_offsets, 2) source offsets (x, y) [lambda0/D] along +x (the compact model is
    azimuthally symmetric to the precision of the pupil, which yippy's "1d" type assumes).
``sky_trans.fits``
    (M, M) transmission of a uniform sky background (zodi, exozodi): at each pixel, the
    extended-source throughput of the contrast map the package uses -- the caller's
    ``sky_throughput`` curve, in practice ``ContrastSensitivity.sky_throughput`` from
    :func:`yieldao.coronagraph.throughput.offaxis_photometry`: the energy of a point
    source there reaching the detector (the Lyot-plane energy, by Parseval) over the
    energy entering the telescope, band mean -- interpolated linearly in the radius
    [lambda0/D] of the pixel from the star (pixel M/2) and held at the curve's last value
    beyond its end. (Summing the off-axis PSFs over the exported grid, about +-13
    lambda0/D, would miss the energy of each PSF outside it: 0.84x the sky at 8-10
    lambda0/D on the default grid, less near the grid's edge.) Behind the mask the
    curve keeps that definition, the energy of a point source at the pixel: 0.086 at the
    star for the default design, light the Lyot stop passes that lands outside the
    grid (the PSF sum over the grid gives 4e-4 there).

Grid. yippy places the star of every off-axis PSF at pixel index M/2 (0-based) of an
M-pixel axis; the package's science grid has no pixel at 0 (the star between the two
central pixels). The export therefore propagates every field again on a YIP grid of the
same pitch and size whose pixel M/2 is the star, ``u = (arange(M) - M/2) du``, so that
nothing is interpolated (the intensity is not Nyquist-sampled at 3 px per lambda0/D).

Finite star (paper silent; the AYO/yippy convention). A star of angular diameter
theta is a uniform disk of mutually incoherent point sources, so its intensity is the
disk average of the intensities of tip/tilt-shifted sources,
``I_theta(u) = (1 / area) int_disk I(u; s) d^2 s``, evaluated with a product quadrature
exact for polynomials in the offset (Gauss-Legendre in ``r^2``, uniform in azimuth). The
dynamic term is taken at the point-star value: the AO residual modes vary over a
segment-size scale, and tip/tilt shifts of <= 1.5 lambda/D change it at second order
only, whereas the static leakage near the mask edge is what stellar size drives.

Units. Every image is a *fraction of the energy entering the telescope per pixel*
(band average; dimensionless per pixel), so stellar leakage and planet PSFs share one
unit: intensity normalised to the unocculted peak times ``|peak|^2 (du lambda0/lambda)^2
/ sum |P|^2`` at each wavelength (the pixel solid angle in lambda/D units at that
wavelength, as in :func:`yieldao.coronagraph.throughput.core_throughput`). Headers carry
only the keys yippy's ``HeaderData`` recognises (``PIXSCALE`` [lambda0/D per pixel],
``LAMBDA``, ``MINLAM``, ``MAXLAM`` [um], ``D``, ``D_INSC`` [m], ``XCENTER``/``YCENTER``,
``N_LAM``, ``N_STAR``, ``DESIGN``) with units in FITS-standard bracket form in their
comments, so yippy loads the package without a warning; the image unit, the raw
contrast's normalisation (``unocculted_peak_per_lod2``, the package's
``ContrastMap.peak_per_lod2``: a reader also finds it in the off-axis PSFs, as
:func:`yieldao.contrast.yip.unocculted_peak_per_lod2` does for any package) and the
package's provenance are in ``yieldao_provenance.json`` beside the FITS files (a
``BUNIT`` or normalisation card, or a second HDU, would make yippy warn about unhandled
keys).

Metadata. yippy checks only the primary header of ``stellar_intens.fits`` against its
key list, so that file keeps the keys above and nothing else. The four other files carry,
in addition, DATE, ORIGIN, YAOVERS and the provenance cards
(:func:`yieldao._fitsmeta.stamp_header`) and, when a configuration is given, a
``CONFIG`` extension with its TOML text (:func:`yieldao._fitsmeta.read_fits_config`);
yippy reads their primary data only. ``yieldao_provenance.json`` records the date and
the configuration too.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from .. import __version__
from .._fitsmeta import config_hdu, config_text, fits_date, stamp_header
from .._fourier import centered_coords, fourier_matrix
from .._io import atomic_path, atomic_write_bytes
from .._raster import open_area
from ..defaults import LUVOIR_A_DIAMETER_M, LUVOIR_A_INSCRIBED_M
from ..errors import InputError, check_finite, check_in_range

__all__ = ["DEFAULT_OFFSETS_LOD", "DEFAULT_STELLAR_DIAMETERS_LOD", "PROVENANCE_FILE",
           "disk_quadrature", "offaxis_psfs",
           "stellar_intensity_cube", "write_yield_input_package", "yip_model"]

#: Stellar angular diameters of the exported cube [lambda0/D] (at 550 nm on 15 m,
#: lambda/D = 7.6 mas: 0.05-1.5 lambda/D covers 0.4-11 mas, i.e. every star of the
#: exoEarth target lists including alpha Cen A at ~8.5 mas).
#: Provenance and units of a package (JSON beside the FITS files).
PROVENANCE_FILE = "yieldao_provenance.json"

DEFAULT_STELLAR_DIAMETERS_LOD = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5)

#: Off-axis PSF offsets [lambda0/D]: 0-3 by 0.5 (behind the mask), 3-6 by 0.1, 6-13 by
#: 0.5. A reader interpolates the core throughput linearly between them (yippy,
#: ``interp_order = 1``), with an error <= h^2 max|T''| / (8 T); the default APLC's
#: relative curvature |T''| / T is 11.3 (lambda0/D)^-2 at 3.5-4, 1.6 at 4-5, 0.28 at 5-6
#: and 0.08 at 6-7, so h = 0.1 below 6 (<= 1.4 %, 0.2 % beyond 4) and 0.5 beyond (<= 0.3 %).
#: With 0.5 throughout, yippy's curve was up to 7 % off its own at 3.7 lambda0/D (issue 36).
DEFAULT_OFFSETS_LOD = tuple(np.round(np.concatenate(
    [np.arange(0.0, 3.0, 0.5), np.arange(3.0, 6.0, 0.1), np.arange(6.0, 13.01, 0.5)]), 6))


def yip_model(model):
    """The same APLC with the science grid re-centred for the YIP convention (star at
    pixel M/2), same pitch and size; every other plane is unchanged."""
    u = model.image_lod
    du = float(u[1] - u[0])
    m = u.size
    grid = (np.arange(m) - m // 2) * du
    n = model.n_pixels
    x = centered_coords(n, 1.0 / n)
    ratio = model.band_center_m / model.wavelengths_m
    a_img = np.stack([fourier_matrix(grid * r, x, 1.0 / n) for r in ratio])
    return dataclasses.replace(model, image_lod=grid, a_img=a_img)


def _energy_scale(model) -> np.ndarray:
    """(n_wl,) factor turning normalised intensity into energy fraction per pixel."""
    du = model.image_lod[1] - model.image_lod[0]
    ratio = model.band_center_m / model.wavelengths_m
    energy_in = open_area(model.pupil_transmission)
    return np.abs(model.peak_amplitude) ** 2 * (du * ratio) ** 2 / energy_in


def disk_quadrature(diameter_lod: float, n_radial: int = 3, n_azimuth: int = 8):
    """Points (n, 2) [lambda0/D] and weights (n,) averaging a function over a uniform disk.

    Gauss-Legendre in ``t = (r / R)^2`` (the area measure is uniform in t) times the
    trapezoid rule in azimuth: exact for polynomials of degree ``2 n_radial - 1`` in
    ``r^2`` and for azimuthal harmonics below ``n_azimuth``. A zero diameter is one point.
    """
    if diameter_lod < 0 or not np.isfinite(diameter_lod):
        raise InputError(f"stellar diameter must be >= 0 lambda/D, got {diameter_lod}")
    if diameter_lod == 0:
        return np.zeros((1, 2)), np.ones(1)
    t, wt = np.polynomial.legendre.leggauss(n_radial)
    t, wt = (t + 1) / 2, wt / 2
    phi = 2 * np.pi * (np.arange(n_azimuth) + 0.5) / n_azimuth
    r = 0.5 * diameter_lod * np.sqrt(t)
    pts = np.stack([(r[:, None] * np.cos(phi)).ravel(), (r[:, None] * np.sin(phi)).ravel()], 1)
    w = (wt[:, None] * np.full(n_azimuth, 1.0 / n_azimuth)).ravel()
    return pts, w


def _source_images(model, offsets_xy, chunk: int = 8) -> np.ndarray:
    """Energy-per-pixel images (n_src, n_wl, M, M) of point sources at (x, y) [lambda0/D]."""
    n = model.n_pixels
    x = centered_coords(n, 1.0 / n)
    ratio = model.band_center_m / model.wavelengths_m
    scale = _energy_scale(model)
    out = np.empty((len(offsets_xy), model.n_wavelengths) + (model.image_lod.size,) * 2)
    for start in range(0, len(offsets_xy), chunk):
        s = np.asarray(offsets_xy[start:start + chunk], float)
        # tilt exp(2 pi i (sx x + sy y) lambda0/lambda), x along columns, y along rows
        tx = np.exp(2j * np.pi * s[:, 0, None, None] * ratio[None, :, None] * x[None, None, :])
        ty = np.exp(2j * np.pi * s[:, 1, None, None] * ratio[None, :, None] * x[None, None, :])
        field = model.entrance[None, None] * ty[..., :, None] * tx[..., None, :]
        img = np.abs(model.propagate_apodized(field)) ** 2
        out[start:start + chunk] = img * scale[None, :, None, None]
    return out


def offaxis_psfs(model, offsets_lod) -> np.ndarray:
    """Band-averaged off-axis PSFs (n_offsets, M, M) in energy fraction per pixel, for
    sources at ``offsets_lod`` along +x."""
    s = np.atleast_1d(check_finite("offsets_lod", offsets_lod)).astype(float)
    if s.ndim != 1 or np.any(s < 0):
        raise InputError("offsets_lod must be a 1-D array of separations >= 0")
    return _source_images(model, np.column_stack([s, np.zeros_like(s)])).mean(axis=1)


def stellar_intensity_cube(model, diameters_lod, n_radial: int = 3,
                           n_azimuth: int = 8) -> np.ndarray:
    """Static (unaberrated) stellar intensity (n_diam, M, M) of uniform-disk stars.

    Energy fraction per pixel, band average; each diameter is the disk average of
    tip/tilt-shifted point sources (:func:`disk_quadrature`).
    """
    d = np.atleast_1d(check_finite("stellar_diameters_lod", diameters_lod)).astype(float)
    if d.ndim != 1 or d.size < 2 or d[0] != 0 or np.any(np.diff(d) <= 0):
        raise InputError("stellar_diameters_lod must start at 0 and increase strictly, "
                         f"with >= 2 values (yippy interpolates over it), got {d.tolist()}")
    out = np.empty((d.size,) + (model.image_lod.size,) * 2)
    for i, diam in enumerate(d):
        pts, w = disk_quadrature(diam, n_radial, n_azimuth)
        img = _source_images(model, pts).mean(axis=1)            # (n_pts, M, M)
        out[i] = np.tensordot(w, img, axes=1)
    return out


def _sky_curve(sky_throughput):
    """(separation_lod, throughput) of the extended-source throughput curve, checked."""
    hint = ("give sky_throughput=(separation_lod, throughput), the extended-source "
            "throughput curve of the contrast map (ContrastSensitivity.separation_lod and "
            ".sky_throughput, i.e. yieldao.coronagraph.throughput.offaxis_photometry(model, "
            "separation_lod)[2])")
    if sky_throughput is None:
        raise InputError(f"sky_throughput is required: {hint}")
    try:
        sep, thr = (np.asarray(a) for a in sky_throughput)
    except (TypeError, ValueError):
        raise InputError(f"sky_throughput must be a pair of arrays: {hint}") from None
    if sep.dtype == object or thr.dtype == object:
        raise InputError(f"sky_throughput must be a pair of numeric arrays: {hint}")
    sep = check_finite("sky_throughput separation_lod", sep).astype(float)
    thr = check_finite("sky_throughput throughput", thr).astype(float)
    if sep.ndim != 1 or sep.size < 2 or thr.shape != sep.shape:
        raise InputError("sky_throughput must be two 1-D arrays of the same length >= 2, got "
                         f"shapes {sep.shape} and {thr.shape}")
    if sep[0] != 0 or np.any(np.diff(sep) <= 0):
        raise InputError("sky_throughput separation_lod [lambda0/D] must start at 0 (the star "
                         "pixel) and increase strictly, got "
                         f"{sep[0]:g} ... {sep[-1]:g} (min step {np.diff(sep).min():g})")
    check_in_range("sky_throughput throughput", thr, 0.0, 1.0)
    return sep, thr


def _primary_header(fits, model, diameter_m, inscribed_m, n_star):
    h = fits.Header()
    u = model.image_lod
    h["DESIGN"] = ("yieldao compact LUVOIR-A APLC", "coronagraph")
    h["D"] = (float(diameter_m), "[m] telescope diameter defining lambda/D")
    h["D_INSC"] = (float(inscribed_m), "[m] inscribed diameter")
    h["PIXSCALE"] = (float(u[1] - u[0]), "lambda/D per pixel, lambda = LAMBDA")
    h["LAMBDA"] = (model.band_center_m * 1e6, "[um] central wavelength")
    h["MINLAM"] = (float(model.wavelengths_m.min()) * 1e6, "[um] shortest wavelength")
    h["MAXLAM"] = (float(model.wavelengths_m.max()) * 1e6, "[um] longest wavelength")
    h["N_LAM"] = (int(model.wavelengths_m.size), "wavelengths averaged")
    h["N_STAR"] = (int(n_star), "stellar diameters in stellar_intens")
    c = float(np.interp(0.0, u, np.arange(u.size)))
    h["XCENTER"] = (c, "star position, 0-based pixel (x)")
    h["YCENTER"] = (c, "star position, 0-based pixel (y)")
    return h


def write_yield_input_package(out_dir, model, dynamic_intensity=None, *,
                              sky_throughput=None,
                              modes=None, variances_m2=None, static_model=None,
                              diameter_m: float = LUVOIR_A_DIAMETER_M,
                              inscribed_m: float = LUVOIR_A_INSCRIBED_M,
                              offsets_lod=None,
                              stellar_diameters_lod=DEFAULT_STELLAR_DIAMETERS_LOD,
                              provenance: dict | None = None, config=None) -> Path:
    """Write a YIP folder for one long-exposure (post-AO) stellar intensity.

    Parameters
    ----------
    out_dir : path
    model : yieldao.coronagraph.aplc.APLC
        The coronagraph of the contrast map (band, apodizer, grid pitch and size): the
        off-axis PSFs and the dynamic term.
    sky_throughput : (separation_lod, throughput) pair of (n_sep,) arrays
        Required. The extended-source throughput curve of the contrast map
        (``ContrastSensitivity.separation_lod``, ``.sky_throughput``; from
        :func:`yieldao.coronagraph.throughput.offaxis_photometry`): separations
        [lambda0/D] starting at 0 and strictly increasing, throughputs in [0, 1]
        (fraction of the energy entering the telescope). ``sky_trans.fits`` is this curve
        interpolated linearly in the radius of each YIP pixel from the star, held at its
        last value beyond its last separation (the YIP grid's corners reach ~1.41 times
        its half-width). The contrast stage cannot compute it (it does not import the
        coronagraph stage), and the PSF sum over the grid would miss the energy outside
        it, so there is no default: None raises :class:`~yieldao.errors.InputError`.
    static_model : yieldao.coronagraph.aplc.APLC, optional
        The same coronagraph on the finer pupil grid of its static field (issue 25: the
        dark hole is converged at ``coronagraph.pupil_npix``, not on the modes' grid): the
        stellar intensity cube. Default ``model``. Same band and science grid.
    dynamic_intensity : (M, M) float, optional
        Band-averaged normalised dynamic term ``sum_i <a_i^2> |dE_i|^2`` on the YIP grid
        (:func:`yip_model` ``.image_lod``); None with ``modes`` computes it.
    modes, variances_m2 : (n, N, N), (n,) arrays, optional
        OPD modes and their temporal variances [m^2]: the dynamic term is propagated on
        the YIP grid (dE of :meth:`APLC.field_sensitivities`). Neither given: the static
        coronagraph alone.
    offsets_lod : array, optional
        Off-axis PSF offsets [lambda0/D] (default :data:`DEFAULT_OFFSETS_LOD`: 0.1 apart
        from 3 to 6, where the core throughput bends, 0.5 elsewhere up to 13).
    stellar_diameters_lod : array
        Stellar angular diameters of the cube [lambda0/D], from 0, increasing.
    provenance : dict, optional
        Scalars written to ``yieldao_provenance.json`` and, as header cards, to every file
        but ``stellar_intens.fits`` (whose header yippy checks key by key).
    config : yieldao.defaults.Config or str, optional
        Configuration of the run: TOML text in the JSON record and in a ``CONFIG``
        extension of the same files.
    """
    from astropy.io import fits

    sky_sep_lod, sky_thr = _sky_curve(sky_throughput)
    ymodel = yip_model(model)
    prov = {str(k): v for k, v in (provenance or {}).items()
            if isinstance(v, (int, float, str, bool))}
    toml = None if config is None else config_text(config)
    m = ymodel.image_lod.size
    if dynamic_intensity is not None and modes is not None:
        raise InputError("give dynamic_intensity or modes + variances_m2, not both")
    if modes is not None:
        var = check_finite("variances_m2", variances_m2).astype(float)
        modes = np.asarray(modes, float)
        if var.shape != (modes.shape[0],) or np.any(var < 0):
            raise InputError(f"variances_m2 must be ({modes.shape[0]},) values >= 0, "
                             f"got shape {var.shape}")
        de = ymodel.field_sensitivities(modes)                      # (n, n_wl, M, M)
        de2 = np.mean(np.abs(de) ** 2 * _energy_scale(ymodel)[None, :, None, None], axis=1)
        dynamic = np.tensordot(var, de2, axes=1)                    # energy per pixel
    elif dynamic_intensity is not None:
        dynamic = check_finite("dynamic_intensity", dynamic_intensity)
        if dynamic.shape != (m, m):
            raise InputError(f"dynamic_intensity must be ({m}, {m}) on the YIP grid, got "
                             f"{dynamic.shape}")
        dynamic = dynamic * float(np.mean(_energy_scale(ymodel)))
    else:
        dynamic = np.zeros((m, m))
    diams = np.asarray(stellar_diameters_lod, float)
    smodel = ymodel if static_model is None else yip_model(static_model)
    if (smodel.image_lod.shape != ymodel.image_lod.shape
            or not np.allclose(smodel.image_lod, ymodel.image_lod)
            or not np.allclose(smodel.wavelengths_m, ymodel.wavelengths_m)):
        raise InputError("static_model must have the science grid and wavelengths of model")
    static = stellar_intensity_cube(smodel, diams)
    star = static + dynamic[None]
    offsets = np.asarray(DEFAULT_OFFSETS_LOD if offsets_lod is None else offsets_lod, float)
    psfs = offaxis_psfs(ymodel, offsets)
    u = ymodel.image_lod
    # np.interp holds the last value beyond the curve's end (it starts at 0, checked)
    sky = np.interp(np.hypot(u[None, :], u[:, None]), sky_sep_lod, sky_thr)

    hdr = _primary_header(fits, ymodel, diameter_m, inscribed_m, diams.size)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "stellar_intens.fits": star,
        "stellar_intens_diam_list.fits": diams,
        "offax_psf.fits": psfs,
        "offax_psf_offset_list.fits": np.column_stack([offsets, np.zeros_like(offsets)]),
        "sky_trans.fits": sky,
    }
    for name, data in files.items():
        hdus = [fits.PrimaryHDU(np.asarray(data, dtype=np.float64), header=hdr.copy())]
        if name != "stellar_intens.fits":      # yippy: only its own keys in that header
            stamp_header(hdus[0].header, prov)
            if toml is not None:
                hdus.append(config_hdu(toml))
        with atomic_path(out / name) as tmp:
            fits.HDUList(hdus).writeto(tmp, overwrite=True)
    record = {"made_by": f"yieldao {__version__} (yieldao.contrast.export)",
              "date": fits_date(),
              "image_unit": "fraction of the energy entering the telescope per pixel "
                            "(dimensionless), band average",
              "stellar_diameters_unit": "lambda0/D", "offsets_unit": "lambda0/D",
              "sky_trans": "extended-source throughput curve of the contrast map (Lyot-plane "
                           "energy over entering energy, band mean) interpolated in radius; "
                           f"held beyond {sky_sep_lod[-1]:g} lambda0/D",
              "wavelengths_m": [float(w) for w in ymodel.wavelengths_m],
              # the raw contrast's normalisation (ContrastMap.peak_per_lod2): a reader
              # finds it in the off-axis PSFs (yieldao.contrast.yip), written for others
              "unocculted_peak_per_lod2": float(np.mean(_energy_scale(ymodel))
                                                / (u[1] - u[0]) ** 2),
              "dynamic_term": "modes" if modes is not None else
              ("map" if dynamic_intensity is not None else "none"),
              **prov}
    if toml is not None:
        record["config_toml"] = toml
    atomic_write_bytes(out / PROVENANCE_FILE, (json.dumps(record, indent=2) + "\n").encode())
    return out
