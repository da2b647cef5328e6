"""LUVOIR-A pupil: 120 segments, their areas, the diameters, and the segment index."""
import dataclasses

import numpy as np
import pytest

from yieldao import InputError
from yieldao.defaults import TELESCOPE_PRESETS
from yieldao.wavefront.pupil import (luvoir_a_segment_centers, make_luvoir_a_pupil, make_pupil,
                                     measured_circumscribed_diameter_m, resample_pupil,
                                     segment_rigid_body_basis)

HEX_AREA_M2 = np.sqrt(3) / 2 * 1.2225 ** 2   # flat-to-flat 1.2225 m


@pytest.fixture(scope="module")
def pupil():
    return make_luvoir_a_pupil(128)


def test_luvoir_a_has_120_segments_in_six_rings_without_centre_or_corners():
    c = luvoir_a_segment_centers()
    assert c.shape == (120, 2)
    r = np.hypot(*c.T)
    pitch = 1.2225 + 0.006
    # central segment removed; |(q, r) lattice vector| against the pitch: a few ulps
    assert r.min() == pytest.approx(pitch, rel=1e-10)
    assert r.max() < 6 * pitch - 0.1                       # ring-6 corners removed
    assert len(np.unique(np.round(c, 6), axis=0)) == 120


def test_segment_areas_match_the_hexagon_area(pupil):
    areas = pupil.segment_areas_m2()
    assert np.unique(pupil.segment_index[pupil.mask]).size == 120
    assert areas.mean() == pytest.approx(HEX_AREA_M2, rel=0.01)   # pixels split by index
    assert np.all(np.abs(areas / HEX_AREA_M2 - 1) < 0.06)  # pixelisation of single segments
    # clipped polygon areas summed over pixels against the hexagon formula: rounding
    assert pupil.transmission.sum() * pupil.pixel_scale_m ** 2 == pytest.approx(
        120 * HEX_AREA_M2, rel=1e-10)


def test_circumscribed_and_inscribed_diameters(pupil):
    x, y = pupil.coordinates_m()
    r = np.hypot(x, y)
    lit = pupil.transmission > 0.5
    assert 2 * r[lit].max() == pytest.approx(15.0, abs=2 * pupil.pixel_scale_m)
    # inscribed: the largest radius inside which every pupil pixel away from gaps is lit
    ring = np.abs(r - 13.5 / 2) < pupil.pixel_scale_m / 2
    assert lit[ring].mean() > 0.9
    assert pupil.diameter_m == 15.0                      # 128 * (15 / 128), exact in binary


def test_pupil_is_left_right_symmetric(pupil):
    # mirrored polygons clipped in another order: values in [0, 1] equal to rounding
    np.testing.assert_allclose(pupil.transmission, pupil.transmission[:, ::-1], atol=1e-10)


def test_rigid_body_basis_gives_unit_ramps_across_a_segment(pupil):
    index, dx, dy = segment_rigid_body_basis(pupil)
    assert index.size == pupil.mask.sum()
    assert np.abs(dx).max() <= 1.0 + 1e-9 + pupil.pixel_scale_m / pupil.segment_circumradius_m
    assert np.abs(dy).max() <= np.sqrt(3) / 2 + 1e-9 + pupil.pixel_scale_m / pupil.segment_circumradius_m


def test_struts_remove_a_few_percent_of_the_area(pupil):
    with_struts = make_luvoir_a_pupil(128, with_struts=True)
    loss = 1 - with_struts.transmission.sum() / pupil.transmission.sum()
    assert 0.01 < loss < 0.04


def test_hcipy_supersampled_aperture_converges_to_the_exact_areas():
    # hcipy's LUVOIR-A aperture, an independent geometry, sampled ss x ss per pixel: its
    # pixel values approach the exact open fractions as 1/ss (measured at 64 px: L1
    # difference 5.6e-3 of the area at ss = 8, 1.6e-3 at 32)
    hcipy = pytest.importorskip("hcipy")
    grid = hcipy.make_pupil_grid(64, 15.0)
    for struts in (False, True):
        ours = make_luvoir_a_pupil(64, with_struts=struts).transmission
        err = {}
        for ss in (8, 32):
            ref = hcipy.evaluate_supersampled(
                hcipy.make_luvoir_a_aperture(with_spiders=struts), grid, ss).shaped
            err[ss] = np.abs(ref - ours).sum() / ours.sum()
        assert err[32] < err[8] / 3
        assert err[32] < 2.5e-3


@pytest.mark.parametrize("n", [100, 128, 257])
def test_open_area_is_exact_at_any_sampling(n):
    # the 120 hexagons' area (6 mm gaps resolved or not), whatever the grid
    p = make_luvoir_a_pupil(n)
    # clipped polygon areas summed over pixels against the hexagon formula: rounding
    assert p.transmission.sum() * p.pixel_scale_m ** 2 == pytest.approx(120 * HEX_AREA_M2,
                                                                        rel=1e-10)
    assert np.unique(p.segment_index[p.mask]).size == 120


def test_gap_pixels_transmit_their_open_fraction(pupil):
    # a 6 mm gap crosses a 117 mm pixel: ~0.95 open, not the 0 or 7/8 of 8x8 samples
    t = pupil.transmission
    interior = t[(t > 0.5) & (t < 1 - 1e-12)]
    assert np.median(interior) == pytest.approx(1 - 0.006 / pupil.pixel_scale_m, abs=0.01)


def test_gap_padding_narrows_the_segments_at_fixed_pitch():
    p = make_luvoir_a_pupil(128, gap_padding=4.0)
    f2f = 1.2225 + 0.006 - 4 * 0.006
    assert p.transmission.sum() * p.pixel_scale_m ** 2 == pytest.approx(
        120 * np.sqrt(3) / 2 * f2f ** 2, rel=1e-10)                # rounding, as above
    np.testing.assert_array_equal(p.segment_centers_m, make_luvoir_a_pupil(128).segment_centers_m)
    with pytest.raises(InputError, match="gap_padding"):
        make_luvoir_a_pupil(64, gap_padding=-1)


def test_bad_pixel_count_is_an_error():
    with pytest.raises(InputError, match="n_pixels"):
        make_luvoir_a_pupil(4)


def test_a_pupil_resampled_onto_a_narrower_grid_keeps_its_light_and_its_place():
    """resample_pupil onto another width (a padded pupil file onto its circumscribed
    diameter, issue 36): LUVOIR-B rendered on 8.8 m and resampled onto 128 px across 8 m
    is LUVOIR-B rendered on 8 m, to the resampling of unaligned grids."""
    lb = TELESCOPE_PRESETS["luvoir-b"]
    wide = make_pupil(1126, dataclasses.replace(lb, circumscribed_diameter_m=8.8))
    got = resample_pupil(wide, 128, 8.0)
    ref = make_pupil(128, lb)
    assert got.diameter_m == 8.0 and got.n_pixels == 128         # 128 * (8.0 / 128)
    # every bit of light inside 8 m is kept: the area to the rounding of the sums
    assert got.transmission.sum() * got.pixel_scale_m ** 2 == pytest.approx(
        wide.transmission.sum() * wide.pixel_scale_m ** 2, rel=1e-10)
    # each 62.5 mm pixel the mean of the 7.8 mm pixels it covers, cut ones pro rata
    # (their light taken as uniform): measured L1 difference 0.008 % of the area, 0.4 %
    # on the worst edge pixel, 0.27 % of the labels (ties at the gaps)
    diff = np.abs(got.transmission - ref.transmission)
    assert diff.sum() < 5e-4 * ref.transmission.sum() and diff.max() < 0.02
    assert np.mean(got.segment_index != ref.segment_index) < 0.01
    # centred: left-right symmetric as the layout is (to the resampling's rounding)
    np.testing.assert_allclose(got.transmission, got.transmission[:, ::-1], atol=1e-10)
    assert resample_pupil(ref, 128, ref.diameter_m) is ref       # nothing to do


@pytest.mark.parametrize("key", sorted(TELESCOPE_PRESETS))
def test_the_raster_circumscribed_diameter_sees_the_pupil_not_its_padding(key):
    """measured_circumscribed_diameter_m of a preset on its own array and on one 10 %
    wider: its layout's circumscribed diameter within a pixel diagonal both times."""
    t = TELESCOPE_PRESETS[key]
    for width, n in ((t.circumscribed_diameter_m, 256), (1.1 * t.circumscribed_diameter_m, 282)):
        p = make_pupil(n, dataclasses.replace(t, circumscribed_diameter_m=width))
        got = measured_circumscribed_diameter_m(p)
        assert abs(got - t.circumscribed_diameter_m) < np.sqrt(2) * p.pixel_scale_m, (key, n)
