"""Coronagraphs from yield input packages written by other tools (issue 30): ``yield --yip``.

A yield input package (YIP: the FITS folder AYO, EXOSIMS and pyEDITH read; the layout
:mod:`yieldao.contrast.export` writes) is read with the community's reader, yippy
(``yippy.Coronagraph``; an optional dependency, ``pip install yieldao[yip]``), and becomes
a :class:`~yieldao.contrast.products.ContrastMap` the yield stage takes like its own:

* **separations**: the radii of the package's off-axis PSF offsets (its own nodes, no
  extrapolation), from ``min_separation_lod`` on, where the core throughput is > 0;
* **core throughput** and **core area**: yippy's photometry in a circular aperture of
  ``aperture_radius_lod`` (0.7 lambda/D, the package's and yippy's default) centred on
  the PSF peak;
* **stellar leakage**: yippy's core mean stellar intensity (per pixel, as a fraction of
  the energy entering the telescope) for a point star (``stellar_diameter_lod`` = 0: as
  the package's own maps; the finite-star cube is the package's choice to read or not),
  expressed as a raw contrast ``C = I_pix / (pixscale^2 peak_per_lod2)`` so that the
  yield stage's leakage ``C x peak_per_lod2 x core_area`` is the package's stellar
  energy in the core. ``peak_per_lod2`` is the peak pixel of the package's farthest
  off-axis PSF per (lambda/D)^2 (the coronagraphic PSF far from the mask); the yields do
  not depend on this choice with the default floor reference (the leakage);
* **sky throughput**: yippy's occulter transmission curve (the radial mean of
  ``sky_trans.fits``).

The package gives the *static* coronagraph: the stable scenario. The dynamic scenarios
add a contrast map's dynamic term, ``C(V, r) = C_yip(r) + s (C_map(V, r) - C_map,0(r))``
on the map's separations (:func:`with_dynamic_term`; yippy's curves are evaluated there,
so the two grids are one): the package's AO residual leakage, scaled by ``s``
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

from .._io import content_key, file_sha256
from ..errors import InputError
from .products import ContrastMap

__all__ = ["contrast_map_from_yip", "with_dynamic_term", "load_yippy"]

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
        Separations to evaluate yippy's curves at (its interpolation between the offsets),
        e.g. a contrast map's, inside the package's offsets; default: the offsets' radii.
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
    yippy = load_yippy()
    from lod_unit import lod
    coro = yippy.Coronagraph(path, aperture_radius_lod=float(aperture_radius_lod))
    h = coro.header
    if h.diameter is None or h.lambda0 is None:
        raise InputError(f"--yip {str(path)!r}: stellar_intens.fits states no D [m] or "
                         "LAMBDA [um]; the package's lambda/D is unknown")
    offsets = np.asarray(fits.getdata(path / "offax_psf_offset_list.fits"), float)
    radii = np.unique(np.round(np.hypot(*offsets.reshape(-1, 2).T), 9))
    sep = radii[radii >= min_separation_lod]
    if separations_lod is not None:
        want = np.asarray(separations_lod, float)
        if want.size and (want[0] < radii[0] or want[-1] > radii[-1]):
            raise InputError(f"--yip {str(path)!r}: its off-axis PSFs span "
                             f"{radii[0]:g}-{radii[-1]:g} lambda/D, the separations asked "
                             f"{want[0]:g}-{want[-1]:g}")
        sep = want
    if sep.size < 2:
        raise InputError(f"--yip {str(path)!r}: fewer than two off-axis PSF offsets beyond "
                         f"{min_separation_lod:g} lambda/D")
    pix = float(coro.pixel_scale_arcsec.value)          # lambda/D per pixel
    thr = np.asarray(coro.throughput(sep * lod), float)
    area = np.asarray(coro.core_area(sep * lod), float)
    star = np.asarray(coro.core_mean_intensity(sep * lod, stellar_diameter_lod * lod), float)
    sky = np.clip(np.asarray(coro.occulter_transmission(sep * lod), float), 0.0, 1.0)
    psf = np.asarray(fits.getdata(path / "offax_psf.fits"), float)
    far = int(np.argmax(np.hypot(*offsets.reshape(-1, 2).T)))
    peak = float(psf.reshape(psf.shape[0], -1)[far].max()) / pix ** 2
    # behind the mask, and for PSFs past the image's edge, no planet is seen: the map
    # holds the separations with a core throughput
    seen = np.flatnonzero(thr > 1e-6 * max(thr.max(), 0.0)) if thr.max() > 0 else []
    span = slice(seen[0], seen[-1] + 1) if len(seen) else slice(0, 0)
    sep, thr, area, star, sky = (a[span] for a in (sep, thr, area, star, sky))
    if sep.size < 2:
        raise InputError(f"--yip {str(path)!r}: no off-axis throughput at two separations")
    for name, arr in (("core throughput", thr), ("core area", area),
                      ("stellar intensity", star), ("sky transmission", sky)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"--yip {str(path)!r}: yippy gives a non-finite {name}")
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
