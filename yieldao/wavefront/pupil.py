"""Segmented LUVOIR-A pupil on an N x N grid with a per-pixel segment index.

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

from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from ..defaults import TelescopeParams
from ..errors import check_integer, check_positive
from .products import Pupil

__all__ = ["luvoir_a_segment_centers", "make_luvoir_a_pupil", "segment_rigid_body_basis"]


def luvoir_a_segment_centers(params: TelescopeParams = TelescopeParams()) -> np.ndarray:
    """(120, 2) segment centres [m], ordered by ring then by angle.

    Lattice vectors p(cos30, sin30) and p(0, 1) with pitch p = flat-to-flat + gap; the
    hexagonal distance of lattice point (q, r) is (|q| + |r| + |q + r|) / 2.
    """
    pitch = params.segment_flat_to_flat_m + params.segment_gap_m
    rings = params.segment_rings
    q, r = np.meshgrid(np.arange(-rings, rings + 1), np.arange(-rings, rings + 1))
    q, r = q.ravel(), r.ravel()
    ring = (np.abs(q) + np.abs(r) + np.abs(q + r)) // 2
    x = pitch * np.cos(np.pi / 6) * q
    y = pitch * (np.sin(np.pi / 6) * q + r)
    dist = np.hypot(x, y)
    corner = (ring == rings) & np.isclose(dist, rings * pitch)
    keep = (ring >= 1) & (ring <= rings) & ~corner
    x, y, ring = x[keep], y[keep], ring[keep]
    order = np.lexsort((np.round(np.mod(np.arctan2(y, x), 2 * np.pi), 9), ring))
    return np.column_stack([x[order], y[order]])


def _inside_hexagon(dx, dy, flat_to_flat):
    """Flat-top hexagon (flats facing +-90 deg and +-30 deg) of the given flat-to-flat width."""
    half = flat_to_flat / 2.0
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    return ((np.abs(dy) <= half) & (np.abs(c * dx + s * dy) <= half)
            & (np.abs(c * dx - s * dy) <= half))


def _strut_blocked(x, y, width, start_m=0.30657, lower_angle_deg=12.7):
    """Pixels (sub-samples) blocked by the three LUVOIR-A secondary supports."""
    blocked = (np.abs(x) <= width / 2) & (y >= 0)
    for sign in (+1, -1):
        ang = np.deg2rad(270.0 + sign * lower_angle_deg)  # legs splay outwards (inverted Y)
        ux, uy = np.cos(ang), np.sin(ang)
        px, py = x - sign * start_m, y
        along = px * ux + py * uy
        across = np.abs(-px * uy + py * ux)
        blocked |= (along >= 0) & (across <= width / 2)
    return blocked


def make_luvoir_a_pupil(n_pixels: int = 128, *, with_struts: bool = False,
                        supersample: int = 8, strut_width_m: float = 0.15,
                        params: TelescopeParams = TelescopeParams()) -> Pupil:
    """LUVOIR-A segmented pupil on an ``n_pixels`` grid spanning the circumscribed diameter.

    Parameters
    ----------
    n_pixels : int
        Pixels across the array (default 128 as the LM time series, paper section 2.1).
    with_struts : bool
        Include the three secondary-mirror supports (the paper's OPD maps have none).
    supersample : int
        Sub-samples per pixel side for the anti-aliased transmission (the 6 mm gaps are
        about 1/20 of a 128-pixel sample and only show up as grey levels).
    strut_width_m : float
    params : TelescopeParams

    Returns
    -------
    Pupil
        Transmission in [0, 1] and ``segment_index`` (the segment covering most of each
        pixel's illuminated sub-samples; -1 where no light falls).
    """
    n = check_integer("n_pixels", n_pixels, 8, 4096)
    ss = check_integer("supersample", supersample, 1, 32)
    check_positive("strut_width_m", strut_width_m)
    return _luvoir_a_pupil(n, bool(with_struts), ss, float(strut_width_m), params)


@lru_cache(maxsize=16)
def _luvoir_a_pupil(n: int, with_struts: bool, ss: int, strut_width_m: float,
                    params: TelescopeParams) -> Pupil:
    """The pupil of :func:`make_luvoir_a_pupil`, built once per process and argument set
    (0.5-1 s each at 128 px; the pipeline asks for it in every stage). Its arrays are
    read-only, so the shared object cannot be changed by a caller."""
    centers = luvoir_a_segment_centers(params)
    diameter = params.circumscribed_diameter_m
    pitch_px = diameter / n
    sub = (np.arange(n * ss) - (n * ss - 1) / 2.0) * (pitch_px / ss)
    transmission = np.zeros((n, n))
    n_seg = centers.shape[0]
    counts = np.zeros((n * n, n_seg + 1))
    # The segments tile the plane as the Voronoi cells of their lattice, so a sub-sample
    # can only lie in its nearest segment: one nearest-centre lookup, one hexagon test.
    tree = cKDTree(centers)
    block = max(1, 4096 // ss)     # rows per block: memory O(n * ss^2 * block)
    for r0 in range(0, n, block):
        r1 = min(n, r0 + block)
        xx, yy = np.meshgrid(sub, sub[r0 * ss:r1 * ss])
        _, near = tree.query(np.column_stack([xx.ravel(), yy.ravel()]))
        near = near.reshape(xx.shape)
        inside = _inside_hexagon(xx - centers[near, 0], yy - centers[near, 1],
                                 params.segment_flat_to_flat_m)
        if with_struts:
            inside &= ~_strut_blocked(xx, yy, strut_width_m)
        lit = np.where(inside, near, n_seg)                    # n_seg = dark sub-sample
        transmission[r0:r1] = inside.reshape(r1 - r0, ss, n, ss).mean(axis=(1, 3))
        pixel = (np.arange(r0, r1)[:, None, None, None] * n
                 + np.arange(n)[None, None, :, None])          # pixel of each sub-sample
        pixel = np.broadcast_to(pixel, (r1 - r0, ss, n, ss)).ravel()
        np.add.at(counts, (pixel, lit.reshape(r1 - r0, ss, n, ss).ravel()), 1.0)
    votes = counts[:, :n_seg].T.reshape(n_seg, n, n)
    index = np.where(transmission > 0, votes.argmax(axis=0), -1).astype(np.int16)
    circum = params.segment_flat_to_flat_m / np.sqrt(3.0)
    for arr in (transmission, index, centers):
        arr.setflags(write=False)
    return Pupil(transmission=transmission, segment_index=index, segment_centers_m=centers,
                 pixel_scale_m=pitch_px, segment_circumradius_m=circum,
                 name="LUVOIR-A" + (" with struts" if with_struts else ""))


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
