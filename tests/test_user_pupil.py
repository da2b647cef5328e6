"""A user's own pupil (issue 30): ``--telescope FILE`` from the pupil file to the yield.

The independent check is like for like: LUVOIR-B's pupil written to a file at 1024 px
and read back as a user's telescope must give LUVOIR-B's own pupils (area resampling of
an area-exact raster onto a grid that divides it is exact), its own coronagraph model
and, through the CLI, its own contrast maps.
"""
import re
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from yieldao.cli import main
from yieldao.defaults import TELESCOPE_PRESETS
from yieldao.errors import InputError
from yieldao.yields.catalog import default_catalog_path
from yieldao.wavefront.pupil import (PupilSamplingWarning, inscribed_diameter_m, make_pupil,
                                     measured_inscribed_diameter_m, segment_centers,
                                     telescope_from_pupil_file, write_pupil_fits)

LUVOIR_B = TELESCOPE_PRESETS["luvoir-b"]


@pytest.fixture(scope="module")
def pupil_file(tmp_path_factory):
    """LUVOIR-B's area-exact pupil at 1024 px as a user's file (no INSCRIBD: measured)."""
    path = tmp_path_factory.mktemp("pupil") / "my_telescope.fits"
    write_pupil_fits(make_pupil(1024, LUVOIR_B), path, off_axis=True)
    return path


def test_a_pupil_file_is_the_telescope_it_was_written_from(pupil_file):
    tel = telescope_from_pupil_file(pupil_file)
    assert tel.circumscribed_diameter_m == pytest.approx(8.0)
    assert tel.n_segments == 55 and tel.off_axis
    # the inscribed diameter measured on the raster: within 2 px (7.8 mm each) of the
    # layout's exact value (6.727 m; the preset states the report's rounded 6.7 m)
    assert abs(tel.inscribed_diameter_m - inscribed_diameter_m(LUVOIR_B)) < 2 * 8.0 / 1024
    assert inscribed_diameter_m(tel) == tel.inscribed_diameter_m
    ref_area = make_pupil(1024, LUVOIR_B).transmission.sum() * (8.0 / 1024) ** 2
    assert np.pi * tel.photometric_diameter_m ** 2 / 4 == pytest.approx(ref_area, rel=1e-12)
    assert tel.photometric_diameter_m == pytest.approx(LUVOIR_B.photometric_diameter_m,
                                                       abs=5e-4)
    # segment centres = transmission-weighted centroids: within a mm of the layout's
    assert np.abs(segment_centers(tel) - segment_centers(LUVOIR_B)).max() < 1e-3
    for n in (128, 256, 512):
        a, b = make_pupil(n, tel), make_pupil(n, LUVOIR_B)
        np.testing.assert_allclose(a.transmission, b.transmission, rtol=0, atol=1e-11)   # rounding of the sums
        # the segment labels agree except on ties: pixels a gap crosses with (to the
        # rounding of the sums) the same area of two segments (8 pixels at 512 px)
        differ = a.segment_index != b.segment_index
        assert differ.sum() <= 16 and np.all(b.transmission[differ] < 0.99)
        assert a.pixel_scale_m == pytest.approx(b.pixel_scale_m, rel=1e-15)
    with pytest.warns(PupilSamplingWarning, match="replicates"):
        make_pupil(2048, tel)


def test_a_pupil_files_coronagraph_geometry_is_derived_unless_the_user_set_it(pupil_file):
    from yieldao.config import load_config
    from yieldao.pipeline.telescopes import with_telescope
    tel = telescope_from_pupil_file(pupil_file)
    derived = with_telescope(load_config(None, []), str(pupil_file), design=True).coronagraph
    assert derived.lyot_inner_fraction == 0.0 and derived.lyot_outer_fraction == 0.95
    assert derived.lyot_reference_diameter_m == tel.inscribed_diameter_m
    assert derived.fpm_radius_mas == pytest.approx(28.92 * 15.0 / 8.0)
    mine = with_telescope(load_config(None, ["coronagraph.lyot_outer_fraction=0.875"]),
                          str(pupil_file), design=True).coronagraph
    assert mine.lyot_outer_fraction == 0.875 and mine.lyot_inner_fraction == 0.0


def test_the_raster_inscribed_diameter_is_the_layouts_on_every_preset():
    """measured_inscribed_diameter_m against the ray-marched layout value (independent:
    one works on pixels, the other on the hexagons' half-planes)."""
    for key, t in TELESCOPE_PRESETS.items():
        n = 1024
        got = measured_inscribed_diameter_m(make_pupil(n, t))
        assert abs(got - inscribed_diameter_m(t)) < 2.5 * t.circumscribed_diameter_m / n, key


def test_a_changed_or_bad_pupil_file_is_refused(pupil_file, tmp_path, capsys):
    import shutil
    from astropy.io import fits
    copy = tmp_path / "copy.fits"
    shutil.copy(pupil_file, copy)
    tel = telescope_from_pupil_file(copy)
    with fits.open(copy, mode="update") as h:
        h[0].data[500, 500] = 0.5
    # in this process the telescope keeps the content it was read with; a new process
    # (here: the file caches cleared) reads the file again and refuses the old telescope
    from yieldao.wavefront import pupil as pupil_module
    pupil_module._native_file_pupil.cache_clear()
    pupil_module._file_pupil.cache_clear()
    with pytest.raises(InputError, match="changed since"):
        make_pupil(300, tel)
    assert telescope_from_pupil_file(copy).pupil_sha256 != tel.pupil_sha256
    assert main(["telescopes", "--telescope", str(tmp_path / "nothing.fits")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["telescopes", "--telescope", "luvoir-c"]) == 2
    assert "not a preset" in capsys.readouterr().err


def test_a_user_pupil_from_series_to_yield_through_the_cli(pupil_file, tmp_path, capsys):
    """Issue 30's Done-when: a user pupil end to end on a small grid -- listed, refused
    without a coronagraph, an APLC designed for it, contrast maps and yields; and the
    file's chain equals the preset's it was written from (same apodizer)."""
    f = str(pupil_file)
    assert main(["telescopes", "--telescope", f]) == 0
    assert "user pupil file" in capsys.readouterr().out
    small = ["--set", "series.n_frames=800", "--set", "series.n_modes=12"]
    cmap = ["contrast", "--series", "B", "--controller", "open,integrator", "--npix", "16",
            "--mags", "-4:11:5", "--no-progress", *small]
    assert main([*cmap, "--telescope", f, "--out", str(tmp_path / "x")]) == 2
    assert "design one" in capsys.readouterr().err

    # an APLC for the user's pupil: a small LP (128 px, 32 cells); the verification at
    # 2N is reported, and fails, as it should for so coarse a design (issue 25)
    design = tmp_path / "design"
    assert main(["coronagraph", "--telescope", f, "--design", "--series", "B",
                 "--n-modes", "4", "--set", "series.n_frames=800",
                 "--set", "coronagraph.design_pupil_npix=128",
                 "--set", "coronagraph.design_apodizer_npix=32",
                 "--set", "coronagraph.pupil_npix=128", "--out", str(design),
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    m = re.search(r"static mean ([\d.e+-]+) at 128 px", text)
    assert m and float(m.group(1)) < 1e-10, text
    assert "design verification" in text and (design / "apodizer.fits").is_file()

    own = tmp_path / "own"
    assert main([*cmap, "--telescope", f, "--set", f"coronagraph.apodizer={design}/apodizer.fits",
                 "--set", "coronagraph.pupil_npix=128", "--out", str(own)]) == 0
    from yieldao.contrast.fits_io import from_fits
    ao = from_fits(next(own.glob("contrast_B-integrator*.fits")))
    assert ao.diameter_m == pytest.approx(8.0)
    assert ao.collecting_area_m2 == pytest.approx(43.44, rel=1e-3)
    assert ao.static_dark_hole_mean < 1e-10
    cat = pd.read_csv(default_catalog_path())
    cat[cat.distance_pc < 8].to_csv(tmp_path / "cat.csv", index=False)
    assert main(["yield", "--contrast", str(next(own.glob("contrast_B-integrator*.fits"))),
                 "--contrast-no-ao", str(next(own.glob("contrast_B-open*.fits"))),
                 "--scenario", "stable,no-ao", "--catalog", str(tmp_path / "cat.csv"),
                 "--planets", "200", "--no-progress", "--set", "yields.mission_time_yr=0.2",
                 "--telescope", f, "--out", str(tmp_path / "y")]) == 0
    s = pd.read_csv(tmp_path / "y" / "summary.csv")
    assert (s.yield_eecs > 0).all() and (s.relative_yield <= 1 + 1e-9).all()

    # like for like: the file with LUVOIR-B's shipped APLC is LUVOIR-B. The file states
    # the preset's inscribed diameter, to which the Lyot stop is referred: with the
    # measured 6.721 m instead of 6.7 m the stop is 2 cm wider and the shipped design's
    # static profile rises from 2e-11-2e-10 to 2e-8-6e-8 (measured: an LP design is
    # tuned to its stop)
    stated = tmp_path / "stated.fits"
    write_pupil_fits(make_pupil(1024, LUVOIR_B), stated, off_axis=True,
                     inscribed_diameter_m=LUVOIR_B.inscribed_diameter_m)
    f = str(stated)
    with resources.as_file(resources.files("yieldao") / "data"
                           / "aplc_apodizer_luvoir_b_20pct.fits") as apod:
        assert main([*cmap, "--telescope", f, "--set", f"coronagraph.apodizer={apod}",
                     "--out", str(tmp_path / "file")]) == 0
    assert main([*cmap, "--telescope", "luvoir-b", "--out", str(tmp_path / "preset")]) == 0
    for c in ("open", "integrator"):
        a = from_fits(next((tmp_path / "file").glob(f"contrast_B-{c}*.fits")))
        b = from_fits(next((tmp_path / "preset").glob(f"contrast_B-{c}*.fits")))
        np.testing.assert_allclose(a.static_contrast, b.static_contrast, rtol=1e-9)
        # the series differ only by the segment centres (centroids of the raster, < 1 mm
        # off): measured 1.7e-4
        np.testing.assert_allclose(a.raw_contrast, b.raw_contrast, rtol=2e-3)
