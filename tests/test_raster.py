"""Exact-area rasterisation (yieldao._raster) against closed forms and brute force."""
import numpy as np
import pytest

from yieldao._raster import annulus_coverage, convex_polygon_coverage, disk_coverage, open_area


def _brute(inside, centers, pitch, ss=64):
    """Open fraction of each pixel by ss x ss point samples (the independent route)."""
    sub = (np.arange(ss) - (ss - 1) / 2) * pitch / ss
    c = (centers[:, None] + sub[None, :]).ravel()
    xx, yy = np.meshgrid(c, c)
    n = centers.size
    return inside(xx, yy).reshape(n, ss, n, ss).mean(axis=(1, 3))


@pytest.mark.parametrize("radius", [0.37, 1.0, 2.345, 3.2])
def test_disk_coverage_sums_to_the_disk_area(radius):
    c = (np.arange(64) - 31.5) * 0.1
    # exact pixel areas (libm's asin / sqrt per edge pixel) summed over 4096 pixels: a
    # few eps of the area (measured 9e-16); house floor 1e-10
    assert disk_coverage(c, radius).sum() * 0.01 == pytest.approx(np.pi * radius ** 2,
                                                                  rel=1e-10)
    ann = annulus_coverage(c, 0.2, radius)
    assert ann.sum() * 0.01 == pytest.approx(np.pi * (radius ** 2 - 0.04), rel=1e-10)


def test_disk_coverage_matches_point_sampling():
    c = (np.arange(24) - 11.5) * 0.25
    ref = _brute(lambda x, y: np.hypot(x, y) <= 2.1, c, 0.25)
    assert np.abs(disk_coverage(c, 2.1) - ref).max() < 2.5 / 64


def test_hexagon_coverage_is_exact_and_matches_point_sampling():
    th = np.deg2rad(np.arange(6) * 60.0)
    hexv = np.column_stack([np.cos(th), np.sin(th)]) * 1.7 + [0.123, -0.2]
    c = (np.arange(48) - 23.5) * 0.1
    rows, cols, frac = convex_polygon_coverage(hexv, c, 0.1)
    # clipped polygon areas summed (vertices from libm's cos / sin): a few eps; house floor
    assert frac.sum() * 0.01 == pytest.approx(3 * np.sqrt(3) / 2 * 1.7 ** 2, rel=1e-10)
    img = np.zeros((48, 48))
    img[rows, cols] = frac
    c30 = np.cos(np.pi / 6)

    def inside(x, y):
        dx, dy = x - 0.123, y + 0.2
        h = 1.7 * c30
        return ((np.abs(dy) <= h) & (np.abs(c30 * dx + 0.5 * dy) <= h)
                & (np.abs(c30 * dx - 0.5 * dy) <= h))
    assert np.abs(img - _brute(inside, c, 0.1)).max() < 2.5 / 64


def test_excluded_strip_is_removed_exactly():
    th = np.deg2rad(np.arange(6) * 60.0)
    hexv = np.column_stack([np.cos(th), np.sin(th)]) * 1.7
    strip = np.array([[-0.05, -5.0], [0.05, -5.0], [0.05, 5.0], [-0.05, 5.0]])
    c = (np.arange(64) - 31.5) * 0.1
    _, _, full = convex_polygon_coverage(hexv, c, 0.1)
    _, _, cut = convex_polygon_coverage(hexv, c, 0.1, exclude=[strip])
    # the strip crosses the hexagon through its centre, where it is 2 x 1.7 sin60 tall
    assert (full.sum() - cut.sum()) * 0.01 == pytest.approx(0.1 * 2 * 1.7 * np.sin(np.pi / 3),
                                                            rel=1e-9)


def test_open_area_is_the_mean_transmission():
    t = np.random.default_rng(0).uniform(0, 1, (16, 16))
    assert open_area(t) == pytest.approx(t.mean())
