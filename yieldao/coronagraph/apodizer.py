"""Apodizer files: the shipped default design and user-given FITS, resampled to the grid.

An apodizer FITS holds a 2-D transmission array in its primary HDU (or first image
extension) spanning the same diameter as the pupil array (the circumscribed diameter,
as the STScI LUVOIR-A APLC files do). It is resampled to the working N x N grid by exact
area weighting (each output pixel is the mean of the input over its footprint), which
preserves the integrated transmission for any ratio of sizes.
"""
from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np

from .._fitsmeta import config_hdu, stamp_header
from .._io import atomic_path
from .._raster import overlap_matrix
from ..defaults import CoronagraphParams
from ..errors import InputError, check_finite, check_integer

__all__ = ["APODIZER_10PCT", "APODIZER_20PCT_LIT", "APODIZER_20PCT_LYOT80",
           "DEFAULT_APODIZER", "SHIPPED_APODIZERS",
           "default_apodizer", "default_apodizer_record", "load_apodizer", "resample_area",
           "write_apodizer"]

#: Package-data names of the shipped designs (made and verified at twice their design
#: sampling by ``yieldao.coronagraph.design_default``; records in ``yieldao/data/*.md``)
#: and the band each was designed for.
#: (The paper's own geometry over 20 %, recipe "20pct-paper", fails: its LP transmits no
#: light at the bound that makes the dark hole, so it is not shipped.)
APODIZER_20PCT_LIT = "aplc_apodizer_20pct_lit.fits"
APODIZER_20PCT_LYOT80 = "aplc_apodizer_20pct_lyot80.fits"
APODIZER_10PCT = "aplc_apodizer_10pct.fits"
#: The other telescopes' (issue 30; recipes "<preset>-20pct", the paper's geometry in
#: lambda/D on each preset's own pupil)
APODIZER_LUVOIR_B_20PCT = "aplc_apodizer_luvoir_b_20pct.fits"
APODIZER_HWO_EAC1_LIKE_20PCT = "aplc_apodizer_hwo_eac1_like_20pct.fits"
APODIZER_HWO_37_HEX_20PCT = "aplc_apodizer_hwo_37_hex_20pct.fits"
SHIPPED_APODIZERS = {APODIZER_20PCT_LIT: 0.20, APODIZER_20PCT_LYOT80: 0.20,
                     APODIZER_10PCT: 0.10, APODIZER_LUVOIR_B_20PCT: 0.20,
                     APODIZER_HWO_EAC1_LIKE_20PCT: 0.20, APODIZER_HWO_37_HEX_20PCT: 0.20}
#: The design of the package's default band (``CoronagraphParams.apodizer``).
DEFAULT_APODIZER = APODIZER_20PCT_LIT


def resample_area(image: np.ndarray, n_out: int, name: str = "apodizer") -> np.ndarray:
    """Area-weighted resampling of square (..., n, n) maps onto (..., n_out, n_out): each
    output pixel is the mean of the input over its footprint (piecewise-constant maps on
    a grid that divides the output are replicated exactly). ``name`` labels errors."""
    image = check_finite(name, image).astype(float)
    if image.ndim < 2 or image.shape[-1] != image.shape[-2]:
        raise InputError(f"{name} must be square maps (..., n, n), got shape {image.shape}")
    n_out = check_integer("n_pixels", n_out, 2, 1 << 14)
    if image.shape[-1] == n_out:
        return image.copy()
    r = overlap_matrix(n_out, image.shape[-1])
    return r @ image @ r.T


def load_apodizer(path, n_pixels: int | None = None) -> np.ndarray:
    """Read an apodizer FITS and resample it to ``n_pixels`` (None: keep its own grid);
    values must lie in [0, 1]."""
    from astropy.io import fits
    path = Path(path)
    if not path.is_file():
        raise InputError(f"apodizer file {str(path)!r} does not exist")
    try:
        with fits.open(path) as hdul:
            data = next((h.data for h in hdul if getattr(h, "data", None) is not None
                         and np.ndim(h.data) == 2), None)
            data = None if data is None else np.array(data, float)
    except Exception as exc:
        raise InputError(f"cannot read apodizer FITS {str(path)!r}: {exc}") from None
    if data is None:
        raise InputError(f"apodizer FITS {str(path)!r} holds no 2-D image")
    out = resample_area(data, data.shape[0] if n_pixels is None else n_pixels)
    if out.min() < -1e-9 or out.max() > 1 + 1e-9:
        raise InputError(f"apodizer {str(path)!r} has values outside [0, 1] "
                         f"(min {out.min():g}, max {out.max():g})")
    return np.clip(out, 0.0, 1.0)


def write_apodizer(path, apodizer: np.ndarray, header: dict | None = None, *,
                   config=None, provenance: dict | None = None) -> Path:
    """Write an apodizer FITS atomically.

    Float32 primary HDU (amplitude transmission, BUNIT = '' dimensionless), ``HIERARCH``
    header cards from ``header``, DATE / ORIGIN / YAOVERS and the ``provenance`` cards
    (:func:`yieldao._fitsmeta.stamp_header`), and with ``config`` (a
    :class:`~yieldao.defaults.Config` or TOML text) a ``CONFIG`` extension holding it;
    :func:`load_apodizer` reads the primary image and ignores the rest.
    """
    from astropy.io import fits

    hdu = fits.PrimaryHDU(np.asarray(apodizer, np.float32))
    hdu.header["BUNIT"] = ("", "amplitude transmission")
    for k, v in (header or {}).items():
        hdu.header["HIERARCH " + k] = v
    stamp_header(hdu.header, provenance)
    hdul = fits.HDUList([hdu] + ([config_hdu(config)] if config is not None else []))
    path = Path(path)
    with atomic_path(path) as tmp:
        hdul.writeto(tmp, overwrite=True)
    return path


def _data_path(name: str):
    return resources.files("yieldao").joinpath("data", name)


def _apodizer_name(params) -> str:
    return (CoronagraphParams() if params is None else params).apodizer


def default_apodizer(n_pixels: int | None = None, params=None) -> np.ndarray:
    """The apodizer of ``params.apodizer`` (default ``CoronagraphParams()``) resampled to
    ``n_pixels`` by area (None: its own grid): a shipped design's package-data name (64 x
    64 cells, designed on a 1024-px pupil) or the path of a FITS file."""
    name = _apodizer_name(params)
    if name not in SHIPPED_APODIZERS:
        return load_apodizer(name, n_pixels)
    if params is not None:
        # a shipped design is only valid with the Lyot stop and mask it was designed for
        for key, value in default_apodizer_record(params).get("geometry", {}).items():
            if not np.isclose(getattr(params, key), value):
                raise InputError(f"apodizer {name!r} was designed for {key} = {value}, "
                                 f"the configuration has {getattr(params, key)}; set "
                                 f"coronagraph.{key} = {value} or give another apodizer")
    with resources.as_file(_data_path(name)) as p:
        return load_apodizer(p, n_pixels)


def default_apodizer_record(params=None) -> dict:
    """Design record (measured throughput and contrast) of a shipped apodizer; {} for a
    user file."""
    name = _apodizer_name(params)
    if name not in SHIPPED_APODIZERS:
        return {}
    ref = _data_path(name.replace(".fits", ".json"))
    return json.loads(ref.read_text())
