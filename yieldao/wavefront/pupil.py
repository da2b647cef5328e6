"""Segmented pupils on an N x N grid with a per-pixel segment index: LUVOIR-A (the
paper's) and any hexagonal-segment telescope of :data:`yieldao.defaults.TELESCOPE_PRESETS`
(:func:`make_pupil`), or a user's own pupil file (:func:`read_pupil_fits`).

Geometry ([L19] in :mod:`yieldao.defaults`; paper section 2.1): 120 hexagonal segments of
1.2225 m flat to flat with 6 mm gaps on a hexagonal lattice of pitch 1.2285 m; six rings
around a removed central segment give 126 positions, minus the six corners of the outer
ring = 120; 15 m circumscribed, 13.5 m inscribed. The segments are "flat-top": their flats
face their neighbours, which sit at 90 deg and +-30 deg, so segments form vertical columns
(hcipy's ``make_luvoir_a_aperture`` uses the same layout; this module is an independent
implementation, cross-checked against it in the tests when hcipy is installed).

Optional struts (LUVOIR-A secondary supports): one vertical strut above the centre and two
below at +-12.7 deg from vertical, 0.15 m wide (LUVOIR-A aperture file, M. Bolcar 2018).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from astropy.io import fits

from .._fitsmeta import fits_text, header_bool, header_float
from .._io import atomic_path, file_sha256
from ..defaults import MAX_PUPIL_NPIX, TelescopeParams
from .._raster import convex_polygon_coverage, open_area, overlap_matrix
from ..errors import InputError, check_in_range, check_integer, check_positive
from .products import Pupil

__all__ = ["segment_centers", "luvoir_a_segment_centers", "make_pupil", "make_luvoir_a_pupil",
           "segment_rigid_body_basis", "segment_vertices", "strut_polygons",
           "inscribed_diameter_m", "measured_inscribed_diameter_m",
           "measured_circumscribed_diameter_m", "write_pupil_fits", "read_pupil_fits",
           "telescope_from_pupil_file", "pupil_file_sampling", "resample_pupil",
           "PupilSamplingWarning", "PUPIL_WIDTH_RANGE_M", "INSCRIBED_TOLERANCE"]


def segment_centers(params: TelescopeParams = TelescopeParams()) -> np.ndarray:
    """(n_segments, 2) segment centres [m] of a hexagonal-segment primary, ordered by ring
    then by angle (the centre position first when ``params.central_segment``).

    Lattice vectors p(cos30, sin30) and p(0, 1) with pitch p = flat-to-flat + gap; the
    hexagonal distance of lattice point (q, r) is (|q| + |r| + |q + r|) / 2. Rings 1 to
    ``segment_rings`` are kept, ring 0 when ``central_segment`` and the outer ring's six
    corners when ``corner_segments``; their number must be ``params.n_segments``.
    A user's pupil (``params.pupil_file``) gives the centroids of its segments.
    """
    if params.pupil_file:
        return _native_file_pupil(params.pupil_file, params.pupil_sha256).segment_centers_m
    pitch = params.segment_flat_to_flat_m + params.segment_gap_m
    rings = params.segment_rings
    q, r = np.meshgrid(np.arange(-rings, rings + 1), np.arange(-rings, rings + 1))
    q, r = q.ravel(), r.ravel()
    ring = (np.abs(q) + np.abs(r) + np.abs(q + r)) // 2
    x = pitch * np.cos(np.pi / 6) * q
    y = pitch * (np.sin(np.pi / 6) * q + r)
    dist = np.hypot(x, y)
    corner = (ring == rings) & np.isclose(dist, rings * pitch)
    keep = ((ring >= 1) | params.central_segment) & (ring <= rings) & (
        ~corner | params.corner_segments)
    x, y, ring = x[keep], y[keep], ring[keep]
    if x.size != params.n_segments:
        raise InputError(f"telescope.n_segments = {params.n_segments} but {params.segment_rings} "
                         f"rings (central segment {params.central_segment}, corners "
                         f"{params.corner_segments}) give {x.size} segments")
    order = np.lexsort((np.round(np.mod(np.arctan2(y, x), 2 * np.pi), 9), ring))
    return np.column_stack([x[order], y[order]])


def luvoir_a_segment_centers(params: TelescopeParams = TelescopeParams()) -> np.ndarray:
    """(120, 2) LUVOIR-A segment centres [m] (:func:`segment_centers` of the default)."""
    return segment_centers(params)


def segment_vertices(center, flat_to_flat: float) -> np.ndarray:
    """(6, 2) vertices of a flat-top hexagon (flats facing +-90 deg and +-30 deg, vertices
    at 0, 60, ..., 300 deg), counter-clockwise, of the given flat-to-flat width."""
    ang = np.deg2rad(np.arange(6) * 60.0)
    r = flat_to_flat / np.sqrt(3.0)
    return np.asarray(center, float) + r * np.column_stack([np.cos(ang), np.sin(ang)])


def strut_polygons(width_m: float, start_m: float = 0.30657, lower_angle_deg: float = 12.7,
                   length_m: float = 10.0) -> list[np.ndarray]:
    """The three LUVOIR-A secondary supports as counter-clockwise rectangles [m]: one
    vertical strut above the centre, two legs from (+-start, 0) splayed downwards at
    +-``lower_angle_deg`` from vertical (an inverted Y). They do not overlap each other."""
    h = width_m / 2.0
    rects = [np.array([[-h, 0.0], [h, 0.0], [h, length_m], [-h, length_m]])]
    for sign in (+1, -1):
        ang = np.deg2rad(270.0 + sign * lower_angle_deg)
        u = np.array([np.cos(ang), np.sin(ang)])            # along the leg
        n = np.array([-u[1], u[0]])                         # across it
        o = np.array([sign * start_m, 0.0])
        corners = [o - h * n, o - h * n + length_m * u, o + h * n + length_m * u, o + h * n]
        poly = np.array(corners)
        area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        rects.append(poly if area2 > 0 else poly[::-1])
    return rects


def make_luvoir_a_pupil(n_pixels: int = 128, *, with_struts: bool = False,
                        gap_padding: float = 1.0, strut_width_m: float = 0.15,
                        params: TelescopeParams = TelescopeParams()) -> Pupil:
    """LUVOIR-A segmented pupil (:func:`make_pupil` of the default telescope)."""
    return make_pupil(n_pixels, params, with_struts=with_struts, gap_padding=gap_padding,
                      strut_width_m=strut_width_m)


def make_pupil(n_pixels: int = 128, params: TelescopeParams = TelescopeParams(), *,
               with_struts: bool = False, gap_padding: float = 1.0,
               strut_width_m: float = 0.15) -> Pupil:
    """Segmented pupil of a telescope on an ``n_pixels`` grid spanning its circumscribed
    diameter (``params``: LUVOIR-A by default, or a :data:`~yieldao.defaults.TELESCOPE_PRESETS`
    entry).

    Every pixel holds its exact open-area fraction (:mod:`yieldao._raster`: each hexagon,
    minus the struts, clipped against the pixel square), so the pupil is the pixel average
    of the true aperture at any N and a model converges as N grows (issue 25). At 128 px
    the 6 mm gaps are 0.05 px wide: a pixel a gap crosses transmits ~0.95, not the 0 or
    7/8 an 8 x 8 supersampling gives it.

    Parameters
    ----------
    n_pixels : int
        Pixels across the array (default 128 as the LM time series, paper section 2.1).
    with_struts : bool
        Include the three LUVOIR-A secondary-mirror supports (the paper's OPD maps have
        none; an off-axis telescope has none in the beam, and refuses them).
    gap_padding : float
        Factor on the segment gap width at a fixed segment pitch (1 = the true 6 mm gaps;
        the STScI APLC surveys pad the gaps of coarse pupils, e.g. ``seg_gap_pad = 4`` at
        N = 100, to make designs robust to them). A design parameter of the coronagraph,
        not a property of the telescope.
    strut_width_m : float
    params : TelescopeParams

    Returns
    -------
    Pupil
        Transmission in [0, 1] (open-area fraction) and ``segment_index`` (the segment
        covering most of each pixel's open area; -1 where no light falls).
    """
    n = check_integer("n_pixels", n_pixels, 8, MAX_PUPIL_NPIX)
    check_positive("strut_width_m", strut_width_m)
    if params.pupil_file:
        # a user's pupil is what its file holds: resampled by area, nothing added
        if with_struts or gap_padding != 1.0:
            raise InputError(f"{params.name}: a pupil file is used as given (struts and "
                             "gap padding belong in the file; coronagraph."
                             f"design_gap_padding must be 1, got {gap_padding})")
        return _file_pupil(n, params.pupil_file, params.pupil_sha256)
    if with_struts and params.off_axis:
        raise InputError(f"{params.name} is off-axis: it has no secondary supports in the beam")
    gap = params.segment_gap_m * float(gap_padding)
    pitch = params.segment_flat_to_flat_m + params.segment_gap_m
    check_in_range("gap_padding", gap_padding, 0.0, pitch / params.segment_gap_m,
                   high_inclusive=False)
    return _segmented_pupil(n, bool(with_struts), float(gap), float(strut_width_m), params)


@lru_cache(maxsize=16)
def _segmented_pupil(n: int, with_struts: bool, gap_m: float, strut_width_m: float,
                    params: TelescopeParams) -> Pupil:
    """The pupil of :func:`make_luvoir_a_pupil`, built once per process and argument set
    (the pipeline asks for it in every stage). Its arrays are read-only, so the shared
    object cannot be changed by a caller."""
    centers = segment_centers(params)
    diameter = params.circumscribed_diameter_m
    pitch_px = diameter / n
    coords = (np.arange(n) - (n - 1) / 2.0) * pitch_px
    flat = params.segment_flat_to_flat_m + params.segment_gap_m - gap_m
    struts = strut_polygons(strut_width_m) if with_struts else ()
    transmission = np.zeros((n, n))
    best = np.zeros((n, n))
    index = np.full((n, n), -1, np.int16)
    for k, c in enumerate(centers):
        rows, cols, frac = convex_polygon_coverage(segment_vertices(c, flat), coords,
                                                   pitch_px, exclude=struts)
        # segments do not overlap, so the open fractions add
        np.add.at(transmission, (rows, cols), frac)
        more = frac > best[rows, cols]
        best[rows[more], cols[more]] = frac[more]
        index[rows[more], cols[more]] = k
    transmission = np.clip(transmission, 0.0, 1.0)
    circum = flat / np.sqrt(3.0)
    for arr in (transmission, index, centers):
        arr.setflags(write=False)
    return Pupil(transmission=transmission, segment_index=index, segment_centers_m=centers,
                 pixel_scale_m=pitch_px, segment_circumradius_m=circum,
                 name=params.name + (" with struts" if with_struts else ""))


def segment_rigid_body_basis(pupil: Pupil):
    """Per-pixel ingredients of segment piston / tip / tilt maps.

    Returns
    -------
    index : (n_mask,) int
        Segment of each illuminated pixel (in ``pupil.mask`` order).
    dx, dy : (n_mask,) float
        Pixel position relative to its segment centre, in units of the segment
        circumradius (so a unit tip coefficient is a ramp of +-1 across the segment).

    A map with segment coefficients ``c`` of shape (..., n_segments, 3) (piston, tip,
    tilt) is ``c[..., index, 0] + c[..., index, 1] * dx + c[..., index, 2] * dy``.
    """
    x, y = pupil.coordinates_m()
    mask = pupil.mask
    index = pupil.segment_index[mask].astype(int)
    cx, cy = pupil.segment_centers_m[index].T
    r = pupil.segment_circumradius_m
    return index, (x[mask] - cx) / r, (y[mask] - cy) / r


def inscribed_diameter_m(params: TelescopeParams = TelescopeParams(),
                         n_directions: int = 3600) -> float:
    """Diameter of the largest centred circle inside the segments (gaps bridged) [m].

    For each of ``n_directions`` rays from the centre, the distance where the ray first
    leaves the union of the segment hexagons of width ``flat_to_flat + gap`` (marched in
    steps of 1/16 of a segment, then bisection
    to 1e-9 m); the minimum over rays, doubled. An on-axis primary without its central
    segment is measured at its outer edge: each ray starts at the first segment it meets.
    A user's pupil (``params.pupil_file``) is measured on its raster
    (:func:`measured_inscribed_diameter_m`).
    """
    if params.pupil_file:
        return measured_inscribed_diameter_m(
            _native_file_pupil(params.pupil_file, params.pupil_sha256))
    centers = segment_centers(params)
    half = (params.segment_flat_to_flat_m + params.segment_gap_m) / 2.0 * (1 + 1e-9)

    def inside(points):                          # (..., 2) -> (...) inside any hexagon
        d = np.abs(points[..., None, :] - centers)
        return np.any((d[..., 1] <= half) & (d[..., 0] * np.cos(np.pi / 6)
                                             + d[..., 1] * 0.5 <= half), axis=-1)
    theta = np.linspace(0.0, 2 * np.pi, n_directions, endpoint=False)
    u = np.column_stack([np.cos(theta), np.sin(theta)])
    step = half / 8                              # finer than any segment
    radii = np.arange(0.0, params.circumscribed_diameter_m / 2 + 2 * step, step)
    lo = np.empty(n_directions)
    hi = np.empty(n_directions)
    for block in np.array_split(np.arange(n_directions), max(1, n_directions // 64)):
        ins = inside(radii[None, :, None] * u[block, None, :])      # (rays, radii)
        first = np.argmax(ins, axis=1)                             # first radius inside
        after = np.arange(radii.size)[None] >= first[:, None]
        exit_ = np.argmax(after & ~ins, axis=1)                    # first outside after
        lo[block], hi[block] = radii[exit_ - 1], radii[exit_]
    for _ in range(50):
        mid = (lo + hi) / 2
        ok = inside(mid[:, None] * u)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return float(2 * lo.min())


#: Allowed range of a pupil file's ``DIAMETER`` (the array's width) [m]: from a small
#: laboratory or sounding-rocket pupil to well beyond any space telescope planned.
PUPIL_WIDTH_RANGE_M = (0.5, 100.0)
#: Largest relative difference between a file's stated ``INSCRIBD`` and the inscribed
#: diameter measured on its raster: a stated value rounded as a report rounds it (LUVOIR-B:
#: 6.7 m stated, 6.72 m measured) passes; a ``DIAMETER`` read as the pupil's diameter on a
#: padded array (every length off by the padding, ~5-10 %) does not.
INSCRIBED_TOLERANCE = 0.02


def write_pupil_fits(pupil: Pupil, path, *, inscribed_diameter_m: float | None = None,
                     off_axis: bool | None = None,
                     circumscribed_diameter_m: float | None = None) -> "Path":
    """Write a pupil in the pupil file format of :func:`read_pupil_fits`.

    Primary HDU = the transmission (N x N float64), extension ``SEGMENTS`` = the segment
    index map (int16, -1 outside); header ``DIAMETER`` [m] = the array's width
    (``pupil.diameter_m``), ``SEGRAD`` [m] = the segment circumradius, ``PUPNAME``, and
    when given ``INSCRIBD`` [m], ``CIRCUMD`` [m] (the circumscribed diameter, for a pupil
    drawn on a padded array) and ``OFFAXIS`` (a FITS logical).
    :func:`telescope_from_pupil_file` makes a telescope of the file.
    """
    prim = fits.PrimaryHDU(np.asarray(pupil.transmission, np.float64))
    prim.header["DIAMETER"] = (float(pupil.diameter_m), "[m] width of the pupil array")
    prim.header["SEGRAD"] = (float(pupil.segment_circumradius_m), "[m] segment circumradius")
    prim.header["PUPNAME"] = fits_text(pupil.name)
    if inscribed_diameter_m is not None:
        prim.header["INSCRIBD"] = (float(inscribed_diameter_m), "[m] inscribed diameter")
    if circumscribed_diameter_m is not None:
        prim.header["CIRCUMD"] = (float(circumscribed_diameter_m),
                                  "[m] circumscribed diameter (D of lambda/D)")
    if off_axis is not None:
        prim.header["OFFAXIS"] = (bool(off_axis), "unobscured, no supports in the beam")
    seg = fits.ImageHDU(np.asarray(pupil.segment_index, np.int16), name="SEGMENTS")
    with atomic_path(path) as tmp:
        fits.HDUList([prim, seg]).writeto(tmp)
    return path


def read_pupil_fits(path, diameter_m: float | None = None) -> Pupil:
    """A user's pupil file, on the file's own grid.

    The file format (``--telescope FILE``; :func:`write_pupil_fits` writes it):

    * primary HDU: the amplitude transmission, a square N x N image of values in [0, 1]
      (grey where a pixel is partly open), centred on the array's centre (between the two
      middle pixels of an even N, as hcipy's ``make_pupil_grid`` and FALCO's
      ``'interpixel'`` centring place it);
    * extension ``SEGMENTS``: an N x N integer map of the segment of each pixel, -1 where
      no light falls, the segments labelled 0..n-1, each with some light;
    * ``DIAMETER`` [m] (required, :data:`PUPIL_WIDTH_RANGE_M`): the **array's width**, N
      times the pixel pitch. The pupil may be drawn on a padded array (hcipy and FALCO
      pupils usually are): its circumscribed diameter is then smaller than ``DIAMETER``
      and is measured on the raster (:func:`telescope_from_pupil_file`);
    * ``SEGRAD`` [m] (optional, in (0, ``DIAMETER``]): the segment circumradius (centre
      to vertex; default: that of a hexagon of the mean segment area);
    * ``INSCRIBD``, ``CIRCUMD`` [m] and ``OFFAXIS`` (optional): read by
      :func:`telescope_from_pupil_file`.

    ``diameter_m`` replaces the header's ``DIAMETER``. Segment centres are the
    transmission-weighted centroids. A file that breaks any rule above is an
    :class:`~yieldao.errors.InputError` naming the file and the card or extension.

    Returns
    -------
    Pupil
        The file's raster; ``diameter_m`` is the array's width.
    """
    return _read_pupil_file(path, diameter_m)[0]


def _read_pupil_file(path, diameter_m: float | None = None) -> tuple[Pupil, dict]:
    """(pupil on the file's grid, its validated optional header cards)."""
    path = str(path)
    caught = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with fits.open(path, memmap=False) as hdul:
                header = hdul[0].header.copy()
                t = np.asarray(hdul[0].data, float)
                index = np.asarray(hdul["SEGMENTS"].data) if "SEGMENTS" in hdul else None
    except Exception as exc:  # astropy raises OSError, TypeError (truncated), ValueError...
        told = "".join(f"; {w.message}" for w in caught)
        raise InputError(f"{path}: not a readable pupil FITS file ({type(exc).__name__}: "
                         f"{exc}{told})") from None
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=3)
    if index is None:
        raise InputError(f"{path}: no SEGMENTS extension (the segment index map)")
    if t.ndim != 2 or t.shape[0] != t.shape[1]:
        raise InputError(f"{path}: the transmission (primary HDU) must be a square image, "
                         f"got shape {t.shape}")
    if not np.all(np.isfinite(t)) or t.min() < 0 or t.max() > 1:
        raise InputError(f"{path}: the transmission (primary HDU) must be finite and in "
                         "[0, 1]")
    if index.shape != t.shape or index.dtype.kind not in "iu":
        raise InputError(f"{path}: SEGMENTS must be an integer map of shape {t.shape}, got "
                         f"{index.dtype} of shape {index.shape}")
    low, high = PUPIL_WIDTH_RANGE_M
    if diameter_m is not None:
        check_in_range("diameter_m", diameter_m, low, high)
        width = float(diameter_m)
    else:
        width = header_float(header, "DIAMETER", path, low, high, "m")
        if width is None:
            raise InputError(f"{path}: no header DIAMETER: the width of the pupil array [m] "
                             f"(in [{low:g}, {high:g}] m), or give diameter_m")
    labels = np.unique(index[index >= 0])
    if labels.size == 0 or not np.array_equal(labels, np.arange(labels.size)):
        raise InputError(f"{path}: SEGMENTS must label the segments 0..n-1 (-1 outside)")
    if np.any((t > 0) & (index < 0)):
        raise InputError(f"{path}: light falls outside every segment (SEGMENTS = -1 where "
                         "the transmission is > 0)")
    n = t.shape[0]
    pitch = width / n
    c = (np.arange(n) - (n - 1) / 2.0) * pitch
    x, y = np.meshgrid(c, c)
    w = np.where(index >= 0, t, 0.0).ravel()
    lab = np.where(index >= 0, index, 0).ravel()
    area = np.bincount(lab, weights=w, minlength=labels.size)
    dark = np.flatnonzero(area <= 0)
    if dark.size:
        shown = ", ".join(map(str, dark[:10])) + (", ..." if dark.size > 10 else "")
        raise InputError(f"{path}: SEGMENTS labels {dark.size} segment(s) with no open "
                         f"pixel (transmission 0 on every pixel of segment {shown}); "
                         "remove them from the map or give them their light")
    cx = np.bincount(lab, weights=w * x.ravel(), minlength=labels.size) / area
    cy = np.bincount(lab, weights=w * y.ravel(), minlength=labels.size) / area
    r = header_float(header, "SEGRAD", path, 0.0, width, "m", low_inclusive=False)
    if r is None:
        r = np.sqrt(2 * area.mean() * pitch ** 2 / (3 * np.sqrt(3)))
    cards = {"INSCRIBD": header_float(header, "INSCRIBD", path, 0.0, high, "m",
                                      low_inclusive=False),
             "CIRCUMD": header_float(header, "CIRCUMD", path, low, high, "m"),
             "OFFAXIS": header_bool(header, "OFFAXIS", path, True)}
    pupil = Pupil(transmission=t, segment_index=index.astype(np.int16),
                  segment_centers_m=np.column_stack([cx, cy]), pixel_scale_m=pitch,
                  segment_circumradius_m=float(r),
                  name=str(header.get("PUPNAME", Path(path).stem)))
    return pupil, cards


def measured_inscribed_diameter_m(pupil: Pupil, bridge_px: int = 2) -> float:
    """Diameter of the largest centred circle inside a rasterised pupil [m].

    The open pixels (transmission > 0) are closed morphologically with a 3 x 3 element
    ``bridge_px`` times, which bridges segment gaps up to ~2 ``bridge_px`` pixels wide
    (and fills notches of the outline as narrow, a bias of at most ``bridge_px`` pixels);
    the outside is the closed complement's part that touches the array's border (a
    central obscuration is not outside). The diameter is twice the smallest distance from
    the centre to an outside pixel's square: a lower bound within one pixel of the edge.
    """
    from scipy import ndimage
    bridge_px = check_integer("bridge_px", bridge_px, 0, 64)
    open_ = pupil.transmission > 0
    closed = ndimage.binary_closing(open_, np.ones((3, 3), bool), iterations=bridge_px,
                                    border_value=0) if bridge_px else open_
    closed |= open_
    labels, _ = ndimage.label(~closed)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    outside = np.isin(labels, border[border > 0])
    if not outside.any():
        raise InputError(f"{pupil.name}: the pupil fills its array; its inscribed diameter "
                         "cannot be measured (give INSCRIBD in the header)")
    x, y = pupil.coordinates_m()
    half = pupil.pixel_scale_m / 2
    d = np.hypot(np.maximum(np.abs(x[outside]) - half, 0.0),
                 np.maximum(np.abs(y[outside]) - half, 0.0))
    return float(2 * d.min())


def _circumscribed_bounds_m(pupil: Pupil) -> tuple[float, float]:
    """(lower, upper) bounds on the diameter of the smallest centred circle holding the
    light of a rasterised pupil [m]: twice the largest distance from the centre to the
    nearest / the farthest point of an open pixel's square (the light of a pixel lies
    somewhere in its square). They are at most one pixel diagonal apart."""
    x, y = pupil.coordinates_m()
    open_ = pupil.transmission > 0
    half = pupil.pixel_scale_m / 2
    ax, ay = np.abs(x[open_]), np.abs(y[open_])
    near = np.hypot(np.maximum(ax - half, 0.0), np.maximum(ay - half, 0.0)).max()
    far = np.hypot(ax + half, ay + half).max()
    return float(2 * near), float(2 * far)


def measured_circumscribed_diameter_m(pupil: Pupil) -> float:
    """Diameter of the smallest centred circle holding the light of a rasterised pupil [m]:
    the middle of the bounds the open pixels set (twice the largest distance from the
    centre to the nearest and to the farthest point of an open pixel), so within one pixel
    diagonal (1.41 px) of the outline's (the presets at 64-1024 px: 0.06-1.2 px too wide).
    Unlike ``pupil.diameter_m`` (the array's width) it does not see the padding around
    the pupil."""
    return float(np.mean(_circumscribed_bounds_m(pupil)))


def _file_circumscribed_diameter_m(pupil: Pupil, stated: float | None, path: str) -> float:
    """The circumscribed diameter (the D of lambda/D) of a pupil file's raster: ``CIRCUMD``
    when the file states it (refused when it disagrees with the raster by more than a
    pixel); otherwise the array's width when the light reaches within a pixel of the
    array's edge (an unpadded array: ``DIAMETER`` exactly, as the presets' arrays span
    their circumscribed diameters); otherwise measured on the raster
    (:func:`measured_circumscribed_diameter_m`)."""
    lo, hi = _circumscribed_bounds_m(pupil)
    tol = pupil.pixel_scale_m
    if stated is not None:
        if not lo - tol <= stated <= hi + tol:
            raise InputError(
                f"{path}: header CIRCUMD = {stated:g} m disagrees by more than a pixel with "
                f"the pupil drawn in the file: the smallest centred circle holding its light "
                f"is {lo:.4f}-{hi:.4f} m across (pixels of {tol:.4g} m; DIAMETER = "
                f"{pupil.diameter_m:g} m is the array's width)")
        return float(stated)
    if lo - tol <= pupil.diameter_m <= hi + tol:
        return float(pupil.diameter_m)
    return 0.5 * (lo + hi)


def resample_pupil(pupil: Pupil, n_pixels: int, diameter_m: float | None = None) -> Pupil:
    """``pupil`` on ``n_pixels`` across ``diameter_m`` (default: the same width; both grids
    centred): the transmission resampled by area (each output pixel the mean of the input
    over its footprint; light outside a narrower output grid is dropped), each output
    pixel's segment the one covering most of its open area (as :func:`make_pupil`
    labels)."""
    n = check_integer("n_pixels", n_pixels, 8, MAX_PUPIL_NPIX)
    width = pupil.diameter_m if diameter_m is None else float(check_positive("diameter_m",
                                                                             diameter_m))
    if n == pupil.n_pixels and width == pupil.diameter_m:
        return pupil
    R = overlap_matrix(n, pupil.n_pixels, pupil.diameter_m / width)
    t_in, idx_in = np.asarray(pupil.transmission, float), pupil.segment_index
    best = np.zeros((n, n))
    index = np.full((n, n), -1, np.int16)
    for k in range(pupil.n_segments):
        rows, cols = np.nonzero(idx_in == k)
        r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
        tk = np.where(idx_in[r0:r1, c0:c1] == k, t_in[r0:r1, c0:c1], 0.0)
        rr, rc = R[:, r0:r1], R[:, c0:c1]
        orow, ocol = np.flatnonzero(rr.any(axis=1)), np.flatnonzero(rc.any(axis=1))
        cov = rr[orow] @ tk @ rc[ocol].T
        sub = np.ix_(orow, ocol)
        more = cov > best[sub]
        best[sub] = np.where(more, cov, best[sub])
        index[sub] = np.where(more, k, index[sub])
    transmission = np.clip(R @ t_in @ R.T, 0.0, 1.0)
    index[transmission <= 0] = -1
    for arr in (transmission, index):
        arr.setflags(write=False)
    return Pupil(transmission=transmission, segment_index=index,
                 segment_centers_m=pupil.segment_centers_m, pixel_scale_m=width / n,
                 segment_circumradius_m=pupil.segment_circumradius_m, name=pupil.name)


@dataclass(frozen=True)
class _PupilFile:
    """A pupil file read once: its raster (the file's grid) and the telescope geometry
    derived from it (:func:`telescope_from_pupil_file` documents each)."""

    pupil: Pupil
    circumscribed_diameter_m: float
    inscribed_diameter_m: float
    off_axis: bool
    #: The file's pixels across the circumscribed diameter (its own sampling of a model).
    n_pixels_across: int


@lru_cache(maxsize=4)
def _pupil_file(path: str, sha256: str) -> _PupilFile:
    """The pupil file at its own sampling, checked to be the content ``sha256`` names."""
    if not Path(path).is_file():
        raise InputError(f"pupil file {path!r} does not exist")
    if sha256 and file_sha256(path) != sha256:
        raise InputError(f"pupil file {path!r} changed since its telescope was read "
                         "(telescope.pupil_sha256 differs); read it again")
    pupil, cards = _read_pupil_file(path)
    for arr in (pupil.transmission, pupil.segment_index, pupil.segment_centers_m):
        arr.setflags(write=False)
    circum = _file_circumscribed_diameter_m(pupil, cards["CIRCUMD"], path)
    inscribed = _file_inscribed_diameter_m(pupil, cards["INSCRIBD"], circum, path)
    across = int(round(pupil.n_pixels * circum / pupil.diameter_m))
    return _PupilFile(pupil, float(circum), float(inscribed), cards["OFFAXIS"], across)


def _file_inscribed_diameter_m(pupil: Pupil, stated: float | None, circum_m: float,
                               path: str) -> float:
    """A pupil file's inscribed diameter: ``INSCRIBD`` when stated (refused above the
    circumscribed diameter or more than :data:`INSCRIBED_TOLERANCE` off the raster's),
    otherwise measured on the raster (:func:`measured_inscribed_diameter_m`)."""
    if stated is None:
        return measured_inscribed_diameter_m(pupil)
    if stated > circum_m:
        raise InputError(f"{path}: header INSCRIBD = {stated:g} m exceeds the pupil's "
                         f"circumscribed diameter, {circum_m:.4f} m")
    try:
        measured = measured_inscribed_diameter_m(pupil)
    except InputError:           # the pupil fills its array: nothing to compare with
        return stated
    if abs(stated / measured - 1) > INSCRIBED_TOLERANCE:
        raise InputError(
            f"{path}: header INSCRIBD = {stated:g} m disagrees with the inscribed diameter "
            f"measured on the raster, {measured:.4f} m, by more than "
            f"{INSCRIBED_TOLERANCE:.0%} (DIAMETER = {pupil.diameter_m:g} m must be the "
            "array's width, padding included); correct the card or remove it")
    return stated


def _native_file_pupil(path: str, sha256: str) -> Pupil:
    """The pupil file's raster on the file's own grid (array width ``DIAMETER``)."""
    return _pupil_file(path, sha256).pupil


def pupil_file_sampling(params: TelescopeParams) -> int | None:
    """Pixels across the circumscribed diameter of a telescope's pupil file: the finest
    grid a model of it is more than a replication of the file's pixels on (None for a
    preset: its layout is rendered exactly at any sampling)."""
    if not params.pupil_file:
        return None
    return _pupil_file(params.pupil_file, params.pupil_sha256).n_pixels_across


class PupilSamplingWarning(UserWarning):
    """A pupil file is used on a finer grid than its own: its pixels are replicated, not
    refined, so a model that needs the finer grid (the static dark hole) sees the file's
    pixelated edges."""


@lru_cache(maxsize=16)
def _file_pupil(n: int, path: str, sha256: str) -> Pupil:
    """A pupil file on ``n`` pixels across its circumscribed diameter (the array of every
    model spans D, as the presets' do)."""
    f = _pupil_file(path, sha256)
    if n > f.n_pixels_across:
        warnings.warn(f"pupil file {Path(path).name} has {f.n_pixels_across} px across its "
                      f"{f.circumscribed_diameter_m:.4g} m; a {n}-px model replicates its "
                      f"pixels (write the pupil at >= {n} px across for a converged static "
                      "dark hole)", PupilSamplingWarning, stacklevel=3)
    return resample_pupil(f.pupil, n, f.circumscribed_diameter_m)


def telescope_from_pupil_file(path) -> TelescopeParams:
    """A telescope made of a user's pupil file (``--telescope FILE``; the format is
    :func:`read_pupil_fits`'s).

    * The circumscribed diameter (the D of lambda/D, the width every model's pupil array
      spans) is ``CIRCUMD`` when the file states it (refused when it disagrees with the
      raster by more than a pixel); otherwise ``DIAMETER`` when the light reaches within a
      pixel of the array's edge (an unpadded array, as :func:`write_pupil_fits` writes a
      :func:`make_pupil` pupil); otherwise, for a pupil drawn on a padded array (hcipy,
      FALCO), the diameter measured on the raster
      (:func:`measured_circumscribed_diameter_m`, within 1.41 px), and every model
      resamples the file onto a grid spanning it. A padded file and an unpadded one of the
      same pupil are the same telescope to that precision.
    * The inscribed diameter (the Lyot stop's reference) is ``INSCRIBD`` (at most the
      circumscribed diameter, within :data:`INSCRIBED_TOLERANCE` of the raster's) or
      measured on the raster (:func:`measured_inscribed_diameter_m`).
    * The photometric diameter is that of a disc of the pupil's open area.
    * ``OFFAXIS`` (a FITS logical, default true: no supports in the beam).

    The file's SHA-256 is kept in the telescope, so every product keyed by it follows the
    file's content.
    """
    path = str(Path(path).resolve())
    if not Path(path).is_file():
        raise InputError(f"--telescope {path!r}: no such pupil file")
    sha = file_sha256(path)
    f = _pupil_file(path, sha)
    pupil = f.pupil
    area = open_area(pupil.transmission) * pupil.diameter_m ** 2
    if f.circumscribed_diameter_m == pupil.diameter_m:
        grid = f"{pupil.n_pixels} px"
    else:
        grid = (f"{pupil.n_pixels} px across its {pupil.diameter_m:g} m array, the pupil "
                f"{f.circumscribed_diameter_m:.4f} m across ({f.n_pixels_across} px)")
    return TelescopeParams(
        name=pupil.name, circumscribed_diameter_m=f.circumscribed_diameter_m,
        inscribed_diameter_m=f.inscribed_diameter_m,
        photometric_diameter_m=float(2 * np.sqrt(area / np.pi)),
        segment_flat_to_flat_m=float(np.sqrt(3.0) * pupil.segment_circumradius_m),
        segment_gap_m=0.0, segment_rings=1, n_segments=int(pupil.n_segments),
        off_axis=f.off_axis, central_segment=True, corner_segments=True,
        source=f"user pupil file {path} ({grid}, sha256 {sha[:12]})",
        pupil_file=path, pupil_sha256=sha)
