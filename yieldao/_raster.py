"""Exact-area rasterisation: the open fraction of every pixel of a square grid.

A pupil, a Lyot stop or an occulting mask sampled on N x N pixels is, in a compact
coronagraph model, a piecewise-constant transmission: each pixel carries one number. The
number that makes the model converge with N is the pixel's *open-area fraction* (the
mean of the true transmission over the pixel), not the value at the pixel centre and not
a supersampled estimate -- a 6 mm segment gap is 0.05 of a 128-px LUVOIR-A pixel, and 8 x
8 sub-samples see it as 0 or 1/8 of the pixel (issue 25).

Two exact kernels, both vectorised over pixels:

* :func:`convex_polygon_coverage`: area of (convex polygon ∩ pixel) by Sutherland-Hodgman
  clipping of the pixel square against the polygon's half-planes, then the shoelace
  formula (Sutherland & Hodgman 1974, Comm. ACM 17, 32);
* :func:`disk_coverage` / :func:`annulus_coverage`: area of (disk ∩ pixel) in closed form
  from the primitive of sqrt(R^2 - x^2).

Coordinates are in any length unit; ``centers`` are the 1-D pixel-centre coordinates (the
same on both axes, x along columns, y along rows) and ``pitch`` the pixel width.
"""
from __future__ import annotations

import numpy as np

__all__ = ["clip_convex", "polygon_area", "convex_polygon_coverage", "disk_coverage",
           "annulus_coverage", "annulus_means", "half_planes", "open_area", "overlap_matrix"]


def open_area(transmission: np.ndarray) -> float:
    """Open area of an area-exact rendering of a binary aperture, in units of the array's
    area: sum(T) / N^2. A pixel of open fraction a lets in the energy a -- not the a^2 of
    its grey amplitude (Parseval): the rest is diffracted by its sub-pixel edges beyond the
    grid's reach. The energy entering a pupil for unit incident intensity
    (:mod:`yieldao.coronagraph.throughput`)."""
    t = np.asarray(transmission, float)
    return float(np.sum(t) / t.shape[-1] ** 2)


def half_planes(vertices: np.ndarray):
    """(normals (k, 2), offsets (k,)) of a convex polygon given counter-clockwise:
    the polygon is ``{p : normals @ p <= offsets}``."""
    v = np.asarray(vertices, float)
    edge = np.roll(v, -1, axis=0) - v
    normals = np.column_stack([edge[:, 1], -edge[:, 0]])      # outward for CCW order
    normals /= np.hypot(normals[:, 0], normals[:, 1])[:, None]
    return normals, np.einsum("ij,ij->i", normals, v)


def clip_convex(poly: np.ndarray, count: np.ndarray, normal, offset):
    """Clip polygons by one half-plane ``normal . p <= offset`` (Sutherland-Hodgman).

    Parameters
    ----------
    poly : (n, K, 2) float
        Vertices; only the first ``count[i]`` of polygon i are used.
    count : (n,) int
    normal : (2,) float
    offset : float or (n,) float

    Returns
    -------
    poly : (n, K', 2), count : (n,)
        The clipped polygons (K' = the largest vertex count, at least 1).
    """
    n, k, _ = poly.shape
    if n == 0:
        return poly, count
    slot = np.arange(k)
    valid = slot[None, :] < count[:, None]
    nxt_i = np.where(slot[None, :] + 1 < count[:, None], slot[None, :] + 1, 0)
    nxt = np.take_along_axis(poly, nxt_i[:, :, None], axis=1)
    d_cur = poly @ np.asarray(normal, float) - np.reshape(offset, (-1, 1))
    d_nxt = np.take_along_axis(d_cur, nxt_i, axis=1)
    in_cur, in_nxt = d_cur <= 0, d_nxt <= 0
    keep = valid & in_cur
    cross = valid & (in_cur != in_nxt)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(cross, d_cur / np.where(cross, d_cur - d_nxt, 1.0), 0.0)
    hit = poly + t[:, :, None] * (nxt - poly)
    out = np.stack([poly, hit], axis=2).reshape(n, 2 * k, 2)
    flag = np.stack([keep, cross], axis=2).reshape(n, 2 * k)
    order = np.argsort(~flag, axis=1, kind="stable")
    new_count = flag.sum(axis=1)
    width = max(int(new_count.max()), 1)
    return np.take_along_axis(out, order[:, :width, None], axis=1), new_count


def polygon_area(poly: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Area of each polygon (shoelace); polygons with fewer than 3 vertices have area 0."""
    n, k, _ = poly.shape
    if n == 0:
        return np.zeros(0)
    slot = np.arange(k)
    # unused slots repeat vertex 0, so their edges add nothing to the shoelace sum
    p = np.where((slot[None, :] < count[:, None])[:, :, None], poly, poly[:, :1, :])
    q = np.roll(p, -1, axis=1)
    area = 0.5 * np.sum(p[..., 0] * q[..., 1] - q[..., 0] * p[..., 1], axis=1)
    return np.where(count >= 3, np.abs(area), 0.0)


def _pixel_squares(xc: np.ndarray, yc: np.ndarray, pitch: float) -> np.ndarray:
    """(n, 4, 2) counter-clockwise squares of side ``pitch`` centred on (xc, yc)."""
    h = pitch / 2.0
    dx = np.array([-h, h, h, -h])
    dy = np.array([-h, -h, h, h])
    return np.stack([xc[:, None] + dx, yc[:, None] + dy], axis=-1)


def convex_polygon_coverage(vertices: np.ndarray, centers: np.ndarray, pitch: float,
                            exclude=()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Open-area fraction of every pixel inside a convex polygon (minus convex holes).

    Parameters
    ----------
    vertices : (k, 2) float
        The polygon, counter-clockwise.
    centers : (n,) float
        Pixel-centre coordinates of the grid (both axes).
    pitch : float
        Pixel width.
    exclude : sequence of (m, 2) arrays
        Convex polygons (counter-clockwise) whose area is removed (e.g. struts). They may
        overlap the polygon partly but must not overlap one another.

    Returns
    -------
    rows, cols : (p,) int
        Pixels the polygon touches (in its bounding box, fraction > 0).
    fraction : (p,) float
        Open-area fraction of each of those pixels, in (0, 1].
    """
    v = np.asarray(vertices, float)
    centers = np.asarray(centers, float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    first = centers[0] - pitch / 2.0
    n = centers.size
    c0, c1 = (np.clip(np.floor((np.array([lo[0], hi[0]]) - first) / pitch), 0, n - 1)
              .astype(int))
    r0, r1 = (np.clip(np.floor((np.array([lo[1], hi[1]]) - first) / pitch), 0, n - 1)
              .astype(int))
    rr, cc = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
    rr, cc = rr.ravel(), cc.ravel()
    frac = _coverage(v, centers[cc], centers[rr], pitch)
    for hole in exclude:
        frac -= _coverage(v, centers[cc], centers[rr], pitch, also=np.asarray(hole, float))
    keep = frac > 0
    return rr[keep], cc[keep], np.clip(frac[keep], 0.0, 1.0)


def _coverage(vertices, xc, yc, pitch, also=None) -> np.ndarray:
    """Fraction of each pixel inside ``vertices`` (and inside ``also`` when given)."""
    normals, offsets = half_planes(vertices)
    if also is not None:
        n2, o2 = half_planes(also)
        normals, offsets = np.vstack([normals, n2]), np.concatenate([offsets, o2])
    h = pitch / 2.0
    # signed distance of the pixel's farthest / nearest corner to each edge line
    reach = h * (np.abs(normals[:, 0]) + np.abs(normals[:, 1]))
    d = np.outer(xc, normals[:, 0]) + np.outer(yc, normals[:, 1]) - offsets[None, :]
    outside = np.any(d - reach[None, :] >= 0, axis=1)
    inside = np.all(d + reach[None, :] <= 0, axis=1)
    frac = inside.astype(float)
    partial = np.nonzero(~outside & ~inside)[0]
    if partial.size:
        poly = _pixel_squares(xc[partial], yc[partial], pitch)
        count = np.full(partial.size, 4)
        for nrm, off in zip(normals, offsets):
            poly, count = clip_convex(poly, count, nrm, off)
        frac[partial] = polygon_area(poly, count) / pitch ** 2
    return frac


def _quadrant_primitive(x: np.ndarray, y: np.ndarray, radius: float) -> np.ndarray:
    """Area of the disk of ``radius`` inside [0, x] x [0, y], oddly extended to x, y < 0."""
    sx, sy = np.sign(x), np.sign(y)
    x = np.minimum(np.abs(x), radius)
    y = np.minimum(np.abs(y), radius)
    r2 = radius * radius
    u0 = np.sqrt(np.maximum(r2 - y * y, 0.0))          # where the circle meets height y

    def prim(u):                                       # integral_0^u sqrt(R^2 - t^2) dt
        return 0.5 * (u * np.sqrt(np.maximum(r2 - u * u, 0.0))
                      + r2 * np.arcsin(np.clip(u / radius, -1.0, 1.0)))

    corner_in = x * x + y * y <= r2
    bent = u0 * y + prim(x) - prim(np.minimum(u0, x))
    return sx * sy * np.where(corner_in, x * y, bent)


def disk_coverage(centers: np.ndarray, radius: float, pitch: float | None = None
                  ) -> np.ndarray:
    """Exact fraction of each pixel of the square grid inside the disk ``r <= radius``
    centred on the origin, (n, n) with rows along y."""
    c = np.asarray(centers, float)
    if pitch is None:
        pitch = c[1] - c[0] if c.size > 1 else 1.0
    if radius <= 0:
        return np.zeros((c.size, c.size))
    h = pitch / 2.0
    lo, hi = c - h, c + h
    f = _quadrant_primitive
    x1, x0 = hi[None, :], lo[None, :]
    y1, y0 = hi[:, None], lo[:, None]
    area = f(x1, y1, radius) - f(x0, y1, radius) - f(x1, y0, radius) + f(x0, y0, radius)
    return np.clip(area / pitch ** 2, 0.0, 1.0)


def annulus_coverage(centers: np.ndarray, inner: float, outer: float,
                     pitch: float | None = None) -> np.ndarray:
    """Exact fraction of each pixel inside ``inner <= r <= outer`` (n, n)."""
    return np.clip(disk_coverage(centers, outer, pitch) - disk_coverage(centers, inner, pitch),
                   0.0, 1.0)


def annulus_means(radius: np.ndarray, maps: np.ndarray, width: float):
    """Azimuthal means of (..., M, M) maps in annuli ``k width <= r < (k + 1) width`` of the
    pixels' distances ``radius`` (M, M) from the star: (mean radius of each annulus (n,),
    means (..., n)), only the annuli holding pixels (so no NaN). The contrast maps' profile
    (:meth:`yieldao.coronagraph.products.ContrastSensitivity.azimuthal_profile`, one
    pixel wide) and the yield input packages' (:mod:`yieldao.contrast.yip`)."""
    maps = np.asarray(maps, float)
    r = np.asarray(radius, float).ravel()
    idx = np.floor(r / width).astype(int)
    counts = np.bincount(idx)
    used = np.flatnonzero(counts)
    flat = maps.reshape(-1, r.size)
    sums = np.stack([np.bincount(idx, weights=row, minlength=counts.size) for row in flat])
    prof = sums[:, used] / counts[used]
    sep = np.bincount(idx, weights=r)[used] / counts[used]
    return sep, prof.reshape(maps.shape[:-2] + (used.size,))


def overlap_matrix(n_out: int, n_in: int, in_width: float = 1.0) -> np.ndarray:
    """R (n_out, n_in): fraction of output pixel i covered by input pixel j when two
    centred grids span the same width (rows sum to 1) or, with ``in_width``, an input grid
    ``in_width`` times as wide as the output's (rows sum to 1 where the input covers the
    output pixel, and the input's area outside the output grid is dropped); ``R @ image @
    R.T`` is the area-weighted resampling of a square image."""
    edges_out = np.linspace(0.0, 1.0, n_out + 1)
    edges_in = np.linspace(0.0, 1.0, n_in + 1)
    if in_width != 1.0:
        edges_in = 0.5 + (edges_in - 0.5) * in_width
    lo = np.maximum(edges_out[:-1, None], edges_in[None, :-1])
    hi = np.minimum(edges_out[1:, None], edges_in[None, 1:])
    return np.clip(hi - lo, 0.0, None) * n_out
