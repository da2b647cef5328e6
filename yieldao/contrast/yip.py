"""Coronagraphs from yield input packages written by other tools (issue 30): ``yield --yip``.

A yield input package (YIP: the FITS folder AYO, EXOSIMS and pyEDITH read; the layout
:mod:`yieldao.contrast.export` writes) is read with the community's reader, yippy
(``yippy.Coronagraph``; an optional dependency, ``pip install yieldao[yip]``), and becomes
a :class:`~yieldao.contrast.products.ContrastMap` the yield stage takes like its own.
yippy loads and checks the package, interpolates its stellar cube over the stellar
diameter and gives the sky transmission; the photometry and the raw contrast are those of
the package's own maps (issue 36: the package's map written as a YIP reads back to the
same stable yield within 0.8 %), so that another tool's coronagraph and the package's
compare like for like:

* **separations**: the radii of the package's off-axis PSF offsets on the +x axis whose
  core is inside the frame (its own nodes, no extrapolation), from
  ``min_separation_lod`` on, where the core throughput is > 0;
* **core throughput** and **core area**: the energy of each off-axis PSF in a circular
  aperture of ``aperture_radius_lod`` (0.7 lambda/D, the package's and yippy's default)
  centred on the source's own position, the contrast maps' photometry
  (:func:`offaxis_core_throughput`: yippy centres it on the PSF's peak, which near the
  mask collects 1.14x more at 4 lambda/D), linear between the offsets;
* **stellar leakage**: the azimuthal mean of yippy's stellar intensity map (per pixel, as
  a fraction of the energy entering the telescope; yippy interpolates the cube over the
  stellar diameter) in one-pixel annuli about the star, the contrast maps' own profile
  (:func:`stellar_intensity_profile`), for a point star (``stellar_diameter_lod`` = 0:
  as the package's own maps; the finite-star cube is the package's choice to read or not),
  expressed as a raw contrast ``C = I_pix / (pixscale^2 peak_per_lod2)`` so that the
  yield stage's leakage ``C x peak_per_lod2 x core_area`` is the package's stellar
  energy in the core. ``peak_per_lod2`` is the peak of the off-axis PSF of a fully
  transmitted source per (lambda/D)^2, read at the source's own position
  (:func:`unocculted_peak_per_lod2`; AYO's and pyEDITH's ``PSFpeak``), the normalisation
  of the package's own maps; the noise floor ``f x C`` depends on it (issue 36: the
  farthest PSF's maximum pixel, 0.83 of the peak, made C 1.21x too high);
* **sky throughput**: yippy's occulter transmission curve (the radial mean of
  ``sky_trans.fits``).

The package gives the *static* coronagraph: the stable scenario. The dynamic scenarios
add a contrast map's dynamic term, ``C(V, r) = C_yip(r) + s (C_map(V, r) - C_map,0(r))``
on the map's separations (:func:`with_dynamic_term`; the package's curves are evaluated
there, so the two grids are one): the package's AO residual leakage, scaled by ``s``
(``--dynamic-scale``, default 1: the other coronagraph leaks the residual modes as the
package's APLC does -- an assumption, since a YIP holds no field sensitivities; ``s``
is the user's scaling of it, e.g. from the other design's own sensitivity study).
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import tempfile
from pathlib import Path

import numpy as np

from .._fourier import centered_coords
from .._fitsmeta import header_float
from .._io import content_key, file_sha256
from .._raster import annulus_means, disk_coverage
from ..errors import InputError
from .products import ContrastMap

__all__ = ["contrast_map_from_yip", "with_dynamic_term", "load_yippy", "check_yip_headers",
           "stellar_intensity_profile", "unocculted_peak_per_lod2", "offaxis_core_throughput",
           "band_limited_samples", "EDGE_MARGIN_LOD"]

#: Files a YIP must hold (yippy's defaults).
YIP_FILES = ("stellar_intens.fits", "stellar_intens_diam_list.fits", "offax_psf.fits",
             "offax_psf_offset_list.fits", "sky_trans.fits")


@contextlib.contextmanager
def _in_dir(path):
    old = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def load_yippy():
    """Import yippy without its side effects on the caller's folder (its logger opens
    ``./debug.log`` at import: imported from a temporary folder, the file handler
    removed, its messages at WARNING and above)."""
    try:
        with tempfile.TemporaryDirectory() as tmp, _in_dir(tmp):
            import logging
            import yippy
            log = logging.getLogger("yippy")
            for h in list(log.handlers):
                if isinstance(h, logging.FileHandler):
                    log.removeHandler(h)
                    h.close()
            log.setLevel(logging.WARNING)
    except ImportError:
        raise InputError("reading a yield input package needs yippy: pip install "
                         "'yieldao[yip]'") from None
    return yippy


def _check_folder(path: Path) -> None:
    if not path.is_dir():
        raise InputError(f"--yip {str(path)!r}: not a folder")
    missing = [f for f in YIP_FILES if not (path / f).is_file()]
    if missing:
        raise InputError(f"--yip {str(path)!r}: not a yield input package (missing "
                         f"{', '.join(missing)})")


#: Smallest distance [lambda/D] from a source to the frame's edge for its PSF to be read
#: (peak and core photometry, :func:`band_limited_samples`), and for the photometry the
#: aperture's radius + 0.1: measured on the package's export (3 px per lambda/D, 20 %
#: band, frame edge at 12.83 lambda/D), a 12 lambda/D source (0.83 from the edge) reads
#: the map's unocculted peak within 7e-4 and its core throughput within 2e-3 (5e-5 farther
#: in), a 12.5 lambda/D one (0.33) 11 % off: the periodic interpolation wraps the core
#: round the edge.
EDGE_MARGIN_LOD = 0.8
#: Local grid of the core photometry [px per lambda/D] and its least half-width
#: [lambda/D]: those of the contrast maps' photometry
#: (``yieldao.coronagraph.throughput.offaxis_photometry``), so that a package's own
#: export reads back to its map's core throughput.
LOCAL_SAMPLING_PX_PER_LOD = 8.0
LOCAL_HALF_WIDTH_LOD = 1.5


def _offsets_xy(offsets) -> np.ndarray:
    """(n, 2) source offsets (x, y) [lambda/D] of an ``offax_psf_offset_list`` array:
    (n, 2), its transpose (2, n), or (n,) offsets along x (yippy's ``OffAx`` reads the
    same three layouts)."""
    off = np.asarray(offsets, float)
    if off.ndim == 1:
        return np.column_stack([off, np.zeros_like(off)])
    if off.ndim == 2 and off.shape[1] != 2 and off.shape[0] == 2:
        off = off.T
    if off.ndim != 2 or off.shape[1] != 2:
        raise InputError(f"offax_psf_offset_list.fits has shape {off.shape}: expected (n, 2) "
                         "source offsets (x, y) [lambda/D]")
    return off


def band_limited_samples(image: np.ndarray, xs_px, ys_px) -> np.ndarray:
    """Values (len(ys), len(xs)) of a sampled image at the points (x, y) of a grid, between
    its pixels, by trigonometric (band-limited) interpolation: ``(1 / M^2) Re sum_k F[k]
    exp(2 pi i k . x / M)`` with ``F`` the image's DFT and ``x`` in 0-based pixels
    (column, row).

    Exact at the pixel centres, and between them for an image sampled above its Nyquist
    rate that holds its light inside the frame -- an off-axis PSF away from the frame's
    edge (:data:`EDGE_MARGIN_LOD`): the band-averaged intensity is band-limited to
    ``lambda0 / lambda_min`` cycles per lambda0/D (the pupil's autocorrelation), 1.11 for a
    20 % band, under the 1.5 of 3 px per lambda0/D.
    """
    img = np.asarray(image, float)
    my, mx = img.shape
    ey = np.exp(2j * np.pi * np.outer(np.atleast_1d(ys_px), np.fft.fftfreq(my)))
    ex = np.exp(2j * np.pi * np.outer(np.atleast_1d(xs_px), np.fft.fftfreq(mx)))
    return np.real(ey @ np.fft.fft2(img) @ ex.T) / (mx * my)


def _source_pixels(shape, offsets_xy_lod, pixscale_lod: float):
    """(x_px, y_px, distance to the frame's edge [lambda/D]) of each source: the star at
    pixel M/2 of each axis (yippy's ``OffAx``: ``center_x = shape / 2``)."""
    my, mx = shape
    off = np.asarray(offsets_xy_lod, float)
    x_px, y_px = mx / 2 + off[:, 0] / pixscale_lod, my / 2 + off[:, 1] / pixscale_lod
    edge_lod = np.minimum.reduce([x_px + 0.5, mx - 0.5 - x_px, y_px + 0.5,
                                  my - 0.5 - y_px]) * pixscale_lod
    return x_px, y_px, edge_lod


def unocculted_peak_per_lod2(psfs, offsets_xy_lod, pixscale_lod: float, path=None) -> float:
    """Peak of the off-axis PSF of a fully transmitted source per (lambda/D)^2, as a
    fraction of the source's energy (the YIP's image unit): the raw contrast's
    normalisation.

    The convention followed is AYO's, as pyEDITH ports it (``src/pyEDITH/coronagraphs.py``,
    ``ToyModelCoronagraph.load_configuration``: ``Istar = contrast x PSFpeak``, the
    stellar intensity per pixel is the raw contrast times the peak of the off-axis PSF per
    pixel; the YIP reader of pyEDITH 2025, ``src/pyEDITH/components/coronagraphs.py``,
    ``CoronagraphYIP.load_configuration``, takes that peak as each off-axis PSF's
    maximum): the contrast of the package's maps is relative to the same peak, the
    unocculted coronagraphic PSF
    (:attr:`~yieldao.contrast.products.ContrastMap.peak_per_lod2`). yippy's own
    ``raw_contrast`` (``yippy/performance.py``, ``compute_raw_contrast_curve``) and
    EXOSIMS' ``core_contrast`` divide by the *local* core throughput instead, a different
    quantity; their ``core_mean_intensity`` (EXOSIMS' ``process_opticalsys_package``, the
    radial mean of ``stellar_intens``) is what this module divides.

    A PSF's maximum pixel is its peak only when the source sits on a pixel centre: the
    package's 13 lambda/D source lies past the frame's last pixel (12.67 lambda/D), so
    that pixel is 1/3 lambda/D from the peak and reads 0.829 of it (the reader read 0.183
    against the map's 0.221, hence raw contrasts 1.21x too high), and sources between two
    pixels read 0.956. Here each PSF is read *at its source's position* by band-limited
    interpolation (:func:`band_limited_samples`; sources at least
    :data:`EDGE_MARGIN_LOD` inside the frame), and the brightest is the unocculted peak
    (near the mask the PSF is dimmer; far from it, within 2.5e-3 of the package's
    unocculted peak: the mask's Babinet term).
    """
    psf = np.asarray(psfs, float)
    x_px, y_px, edge_lod = _source_pixels(psf.shape[-2:], offsets_xy_lod, pixscale_lod)
    inside = np.flatnonzero(edge_lod >= EDGE_MARGIN_LOD)
    if inside.size == 0:
        where = "" if path is None else f"--yip {str(path)!r}: "
        raise InputError(f"{where}no off-axis PSF source lies {EDGE_MARGIN_LOD:g} lambda/D "
                         "inside the frame: the unocculted PSF peak (the raw contrast's "
                         "normalisation) is unknown")
    values = [band_limited_samples(psf[i], x_px[i], y_px[i])[0, 0] for i in inside]
    return float(max(values)) / pixscale_lod ** 2


def offaxis_core_throughput(psfs, offsets_xy_lod, pixscale_lod: float,
                            aperture_radius_lod: float = 0.7):
    """Core throughput of each off-axis PSF on the +x axis: its energy (the YIP's unit, a
    fraction of the source's) in a disk of ``aperture_radius_lod`` centred on the source's
    own position, as the contrast maps' photometry
    (``yieldao.coronagraph.throughput.offaxis_photometry``, "aperture"): the PSF
    band-limited-interpolated (:func:`band_limited_samples`) onto a local grid of
    :data:`LOCAL_SAMPLING_PX_PER_LOD` px per lambda/D, weighted by each local pixel's
    exact area inside the disk (:func:`yieldao._raster.disk_coverage`).

    Returns (separations [lambda/D] (n,), throughputs (n,)), increasing, for the sources
    of the row of offsets nearest y = 0 with x >= 0 (yippy's performance axis,
    ``yippy/performance.py``, ``_iter_xaxis_positions``) whose core lies inside the frame
    (:data:`EDGE_MARGIN_LOD`, or the aperture radius + 0.1 lambda/D if wider).

    Not yippy's throughput: yippy (``compute_throughput_curve``) centres the aperture on
    the PSF's peak ("to match AYO's behavior") and EXOSIMS' ``process_opticalsys_package``
    on its centroid; near the occulting mask the mask pushes the peak outwards (0.53
    lambda/D for a source at 3.5, 0.34 at 4, for the package's APLC) and those apertures
    collect more: yippy / this = 1.55, 1.14, 1.02, 1.003 at 3.5, 4, 4.5, 5 lambda/D on
    the package's export (issue 36). The yield stage's own coronagraph is photometered on
    the source's position, so a package read here is too, and designs compare like for
    like.
    """
    psf = np.asarray(psfs, float)
    off = np.asarray(offsets_xy_lod, float)
    x_px, y_px, edge_lod = _source_pixels(psf.shape[-2:], off, pixscale_lod)
    y_axis = off[np.argmin(np.abs(off[:, 1])), 1]
    margin = max(EDGE_MARGIN_LOD, aperture_radius_lod + 0.1)
    row = np.flatnonzero((off[:, 1] == y_axis) & (off[:, 0] >= 0) & (edge_lod >= margin))
    half = max(LOCAL_HALF_WIDTH_LOD, aperture_radius_lod)
    m = 2 * int(np.ceil(half * LOCAL_SAMPLING_PX_PER_LOD))
    du = 1.0 / LOCAL_SAMPLING_PX_PER_LOD
    v = centered_coords(m, du)                     # as offaxis_photometry's local grid
    weight = disk_coverage(v, aperture_radius_lod, du) * (du / pixscale_lod) ** 2
    thr = np.array([np.sum(weight * band_limited_samples(
        psf[i], x_px[i] + v / pixscale_lod, y_px[i] + v / pixscale_lod)) for i in row])
    sep = np.hypot(off[row, 0], off[row, 1])
    order = np.argsort(sep)
    return sep[order], thr[order]


#: Header keys of ``stellar_intens.fits`` the reader and yippy divide by or scale with,
#: each > 0: (required, unit). yippy reads only this file's header.
_HEADER_KEYS = {"PIXSCALE": (True, "lambda/D per pixel"), "D": (True, "m"),
                "LAMBDA": (True, "um"), "D_INSC": (False, "m"), "MINLAM": (False, "um"),
                "MAXLAM": (False, "um")}


def check_yip_headers(path) -> None:
    """Refuse, naming the file and the key, a package whose ``stellar_intens.fits``
    header lacks or holds a non-numeric, non-finite or non-positive ``PIXSCALE``, ``D``
    or ``LAMBDA`` (yippy divides by the pixel scale, the package's lambda/D needs the
    other two), a bad optional ``D_INSC`` / ``MINLAM`` / ``MAXLAM``, ``MINLAM >= MAXLAM``,
    a star (``XCENTER``/``YCENTER``) outside the frame, or another image whose own
    ``PIXSCALE`` differs (EXOSIMS reads each file's; yippy, the first's)."""
    from astropy.io import fits
    path = Path(path)
    where = f"--yip {str(path)!r}: stellar_intens.fits"

    def number(hdr, key, label, low=0.0, high=1e12, low_inclusive=False, unit=""):
        return header_float(hdr, key, label, low, high, unit, low_inclusive=low_inclusive)

    try:
        hdr = fits.getheader(path / "stellar_intens.fits", 0)
    except (OSError, ValueError) as exc:
        raise InputError(f"{where} is not a readable FITS file ({exc})") from None
    values = {}
    for key, (required, unit) in _HEADER_KEYS.items():
        if key not in hdr:
            if required:
                raise InputError(f"{where} has no {key} header card (> 0 [{unit}]): the "
                                 "package's lambda/D and pixel scale are unknown")
            continue
        values[key] = number(hdr, key, where, unit=f"[{unit}]")
    if "MINLAM" in values and "MAXLAM" in values and values["MINLAM"] >= values["MAXLAM"]:
        raise InputError(f"{where} MINLAM = {values['MINLAM']:g} must be below MAXLAM = "
                         f"{values['MAXLAM']:g} [um]")
    for key, axis in (("XCENTER", "NAXIS1"), ("YCENTER", "NAXIS2")):
        if key in hdr:
            c = number(hdr, key, where, -1e12, 1e12, low_inclusive=True)
            m = int(hdr.get(axis, 0))
            if not -0.5 <= c <= m - 0.5:
                raise InputError(f"{where} {key} = {c:g} must be a pixel of the "
                                 f"{m}-px frame (-0.5 to {m - 0.5:g}, 0-based)")
    for name in ("offax_psf.fits", "sky_trans.fits"):
        try:
            other = fits.getheader(path / name, 0)
        except (OSError, ValueError) as exc:
            raise InputError(f"--yip {str(path)!r}: {name} is not a readable FITS file "
                             f"({exc})") from None
        if "PIXSCALE" in other:
            own = number(other, "PIXSCALE", f"--yip {str(path)!r}: {name}",
                         unit="[lambda/D per pixel]")
            if not np.isclose(own, values["PIXSCALE"], rtol=1e-9, atol=0):
                raise InputError(f"--yip {str(path)!r}: {name} PIXSCALE = {own:g} differs "
                                 f"from stellar_intens.fits' {values['PIXSCALE']:g} "
                                 "[lambda/D per pixel]")


def stellar_intensity_profile(image: np.ndarray, center_xy_px, pixscale_lod: float,
                              separations_lod) -> np.ndarray:
    """Azimuthal mean of a stellar intensity map at ``separations_lod``: its means in
    one-pixel annuli about the star (:func:`yieldao._raster.annulus_means`, the contrast
    maps' own profile), linear in the separation between the annuli's mean radii.

    yippy's ``core_mean_intensity`` (the radial mean EXOSIMS' ``process_opticalsys_package``
    writes as ``core_mean_intensity.fits``) is the same quantity in ``M / 2`` bins up to
    the frame's corner, 1.41 px (0.47 lambda/D) wide, linear between their centres: on the
    package's own export (tests/test_yip_input.py) it reads 0.86-1.36x the map inside the
    dark hole and 1.4x / 2.2x in its edge annuli, where the profile halves within a
    pixel; one-pixel annuli read 0.90-1.06x and 1.16x / 1.23x. What remains is the YIP
    itself: its grid puts the star on a pixel, the map's between four (the same field
    computed on both grids differs by 0.80-1.14x annulus by annulus), and its images are
    energies per pixel, which weigh each wavelength by its pixel solid angle
    (lambda0/lambda)^2 where the map's contrast weighs them equally (-7 to +13 %); the dark
    hole's area-weighted mean agrees within 2 %.
    """
    img = np.asarray(image, float)
    my, mx = img.shape
    y, x = np.mgrid[:my, :mx]
    # in pixels, so that the pixels on the axes (integer radii) fall in their own annulus
    r_px = np.hypot(x - center_xy_px[0], y - center_xy_px[1])
    sep_px, prof = annulus_means(r_px, img, 1.0)
    return np.interp(np.asarray(separations_lod, float), sep_px * pixscale_lod, prof)


def contrast_map_from_yip(path, *, collecting_area_m2: float,
                          separations_lod=None,
                          aperture_radius_lod: float = 0.7,
                          stellar_diameter_lod: float = 0.0,
                          min_separation_lod: float = 0.5) -> ContrastMap:
    """The static coronagraph of a yield input package as a one-magnitude contrast map
    (module docstring: what is read and how).

    Parameters
    ----------
    path : folder of the package
    collecting_area_m2 : float
        The telescope's collecting area [m^2] (a YIP states the diameters, not the area).
    separations_lod : array, optional
        Separations to evaluate the curves at (linear between the offsets, as yippy's),
        e.g. a contrast map's, inside the package's photometered offsets; default: the
        offsets' radii.
    aperture_radius_lod : float
        Photometric aperture radius [lambda/D].
    stellar_diameter_lod : float
        Stellar angular diameter of the leakage [lambda/D] (0: a point star).
    min_separation_lod : float
        Smallest separation kept [lambda/D].
    """
    from astropy.io import fits
    path = Path(path)
    _check_folder(path)
    if not collecting_area_m2 > 0:
        raise InputError(f"collecting_area_m2 = {collecting_area_m2!r} must be > 0")
    if not 0 < aperture_radius_lod <= 3:
        raise InputError(f"aperture_radius_lod = {aperture_radius_lod!r} must be in (0, 3]")
    check_yip_headers(path)                  # before yippy, which divides by them
    yippy = load_yippy()
    from lod_unit import lod
    coro = yippy.Coronagraph(path, aperture_radius_lod=float(aperture_radius_lod))
    h = coro.header
    offsets = _offsets_xy(fits.getdata(path / "offax_psf_offset_list.fits"))
    psf = np.asarray(fits.getdata(path / "offax_psf.fits"), float)
    if psf.ndim != 3 or psf.shape[0] != offsets.shape[0]:
        raise InputError(f"--yip {str(path)!r}: offax_psf.fits has shape {psf.shape}, "
                         f"expected ({offsets.shape[0]}, M, M): one PSF per offset")
    pix = float(coro.pixel_scale_arcsec.value)          # lambda/D per pixel
    nodes, node_thr = offaxis_core_throughput(psf, offsets, pix, aperture_radius_lod)
    if nodes.size < 2:
        raise InputError(f"--yip {str(path)!r}: fewer than two off-axis PSFs on the +x axis "
                         f"with their core inside the frame")
    sep = nodes[nodes >= min_separation_lod]
    if separations_lod is not None:
        want = np.asarray(separations_lod, float)
        if want.size and (want[0] < nodes[0] or want[-1] > nodes[-1]):
            raise InputError(f"--yip {str(path)!r}: its off-axis PSFs span "
                             f"{nodes[0]:g}-{nodes[-1]:g} lambda/D, the separations asked "
                             f"{want[0]:g}-{want[-1]:g}")
        sep = want
    if sep.size < 2:
        raise InputError(f"--yip {str(path)!r}: fewer than two off-axis PSF offsets beyond "
                         f"{min_separation_lod:g} lambda/D")
    # linear between the offsets, as yippy's curves (interp_order = 1)
    thr = np.interp(sep, nodes, node_thr)
    area = np.full(sep.shape, np.pi * aperture_radius_lod ** 2)
    star = stellar_intensity_profile(
        np.asarray(coro.stellar_intens(stellar_diameter_lod * lod), float),
        (float(coro.stellar_intens.center_x), float(coro.stellar_intens.center_y)), pix, sep)
    sky = np.clip(np.asarray(coro.occulter_transmission(sep * lod), float), 0.0, 1.0)
    peak = unocculted_peak_per_lod2(psf, offsets, pix, path)
    # behind the mask, and for PSFs past the image's edge, no planet is seen: the map
    # holds the separations with a core throughput
    seen = np.flatnonzero(thr > 1e-6 * max(thr.max(), 0.0)) if thr.max() > 0 else []
    span = slice(seen[0], seen[-1] + 1) if len(seen) else slice(0, 0)
    sep, thr, area, star, sky = (a[span] for a in (sep, thr, area, star, sky))
    if sep.size < 2:
        raise InputError(f"--yip {str(path)!r}: no off-axis throughput at two separations")
    for name, arr in (("core throughput", thr), ("stellar intensity", star),
                      ("sky transmission", sky)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"--yip {str(path)!r}: non-finite {name} (the package's FITS "
                             "data hold NaN, inf or, for the stellar intensity, values <= 0)")
    if not peak > 0 or np.any(area <= 0):
        raise InputError(f"--yip {str(path)!r}: empty off-axis PSFs")
    raw = np.maximum(star, 0.0) / (pix ** 2 * peak)
    wl = float(h.lambda0.to_value("m"))
    band = None
    if getattr(h, "minlam", None) is not None and getattr(h, "maxlam", None) is not None:
        band = float((h.maxlam - h.minlam).to_value("m")) / wl
    sha = content_key(*[file_sha256(path / f) for f in YIP_FILES], version="yip")
    return ContrastMap(
        separation_lod=sep, magnitudes=np.zeros(1), raw_contrast=raw[None, :],
        static_contrast=raw, core_throughput=np.clip(thr, 0.0, 1.0), core_area_lod2=area,
        wavelength_m=wl, diameter_m=float(h.diameter.to_value("m")),
        label=f"YIP {path.name}", sky_throughput=sky, peak_per_lod2=peak,
        bandwidth_fraction=band if band and 0 < band < 1 else None,
        collecting_area_m2=float(collecting_area_m2), pupil_id=f"yip:{sha[:16]}",
        metadata={"yip": str(path.resolve()), "yip_sha": sha,
                  "aperture_radius_lod": float(aperture_radius_lod),
                  "stellar_diameter_lod": float(stellar_diameter_lod)})


def with_dynamic_term(static: ContrastMap, cmap: ContrastMap, scale: float = 1.0
                      ) -> ContrastMap:
    """``static`` (a YIP's coronagraph, :func:`contrast_map_from_yip` on the map's
    separations) with the dynamic term of ``cmap`` scaled by ``scale``: ``C(V, r) =
    C_static(r) + scale (C_map(V, r) - C_map,static(r))``; the map's magnitudes and
    per-magnitude AO fields are kept. Both must share lambda/D (diameter, wavelength) and
    the separation grid."""
    if not (np.isfinite(scale) and scale >= 0):
        raise InputError(f"--dynamic-scale {scale!r} must be >= 0")
    for name in ("diameter_m", "wavelength_m"):
        a, b = getattr(static, name), getattr(cmap, name)
        if not np.isclose(a, b, rtol=1e-3):
            raise InputError(f"the yield input package's {name} = {a:g} differs from the "
                             f"contrast map's {b:g}: their lambda/D differ")
    if static.separation_lod.shape != cmap.separation_lod.shape or not np.allclose(
            static.separation_lod, cmap.separation_lod, rtol=1e-12):
        raise InputError("the yield input package's coronagraph must be read on the "
                         "contrast map's separations (contrast_map_from_yip(..., "
                         "separations_lod=map.separation_lod))")
    dyn = cmap.raw_contrast - cmap.static_contrast[None, :]
    return dataclasses.replace(
        static, magnitudes=np.asarray(cmap.magnitudes, float),
        raw_contrast=static.static_contrast[None, :] + float(scale) * dyn,
        label=f"{static.label} + {float(scale):g} x dynamic of {cmap.label}".strip(),
        metadata={**static.metadata, "dynamic_from": cmap.label, "dynamic_scale": float(scale)},
        dark_hole_mean=None, static_dark_hole_mean=None,
        residual_rms_m=cmap.residual_rms_m, loop_rate_hz=cmap.loop_rate_hz,
        open_loop_rms_m=cmap.open_loop_rms_m, modal_variances_m2=cmap.modal_variances_m2)
