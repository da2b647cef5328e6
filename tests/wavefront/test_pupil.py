"""LUVOIR-A pupil: 120 segments, their areas, the diameters, and the segment index."""
import numpy as np
import pytest

from yieldao import InputError
from yieldao.wavefront.pupil import (luvoir_a_segment_centers, make_luvoir_a_pupil,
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
    assert r.min() == pytest.approx(pitch)                 # central segment removed
    assert r.max() < 6 * pitch - 0.1                       # ring-6 corners removed
    assert len(np.unique(np.round(c, 6), axis=0)) == 120


def test_segment_areas_match_the_hexagon_area(pupil):
    areas = pupil.segment_areas_m2()
    assert np.unique(pupil.segment_index[pupil.mask]).size == 120
    assert areas.mean() == pytest.approx(HEX_AREA_M2, rel=0.01)
    assert np.all(np.abs(areas / HEX_AREA_M2 - 1) < 0.06)  # pixelisation of single segments
    assert pupil.transmission.sum() * pupil.pixel_scale_m ** 2 == pytest.approx(
        120 * HEX_AREA_M2, rel=0.002)


def test_circumscribed_and_inscribed_diameters(pupil):
    x, y = pupil.coordinates_m()
    r = np.hypot(x, y)
    lit = pupil.transmission > 0.5
    assert 2 * r[lit].max() == pytest.approx(15.0, abs=2 * pupil.pixel_scale_m)
    # inscribed: the largest radius inside which every pupil pixel away from gaps is lit
    ring = np.abs(r - 13.5 / 2) < pupil.pixel_scale_m / 2
    assert lit[ring].mean() > 0.9
    assert pupil.diameter_m == pytest.approx(15.0)


def test_pupil_is_left_right_symmetric(pupil):
    np.testing.assert_allclose(pupil.transmission, pupil.transmission[:, ::-1], atol=1e-12)


def test_rigid_body_basis_gives_unit_ramps_across_a_segment(pupil):
    index, dx, dy = segment_rigid_body_basis(pupil)
    assert index.size == pupil.mask.sum()
    assert np.abs(dx).max() <= 1.0 + 1e-9 + pupil.pixel_scale_m / pupil.segment_circumradius_m
    assert np.abs(dy).max() <= np.sqrt(3) / 2 + 1e-9 + pupil.pixel_scale_m / pupil.segment_circumradius_m


def test_struts_remove_a_few_percent_of_the_area(pupil):
    with_struts = make_luvoir_a_pupil(128, with_struts=True)
    loss = 1 - with_struts.transmission.sum() / pupil.transmission.sum()
    assert 0.01 < loss < 0.04


def test_matches_hcipy_luvoir_a_aperture():
    hcipy = pytest.importorskip("hcipy")
    grid = hcipy.make_pupil_grid(64, 15.0)
    for struts in (False, True):
        ref = hcipy.evaluate_supersampled(hcipy.make_luvoir_a_aperture(with_spiders=struts),
                                          grid, 8).shaped
        ours = make_luvoir_a_pupil(64, with_struts=struts).transmission
        assert np.abs(ref - ours).sum() / ref.sum() < 1e-3


def test_bad_pixel_count_is_an_error():
    with pytest.raises(InputError, match="n_pixels"):
        make_luvoir_a_pupil(4)
