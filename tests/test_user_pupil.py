"""A user's own pupil (issue 30): ``--telescope FILE`` from the pupil file to the yield.

The independent check is like for like: LUVOIR-B's pupil written to a file at 1024 px
and read back as a user's telescope must give LUVOIR-B's own pupils (area resampling of
an area-exact raster onto a grid that divides it is exact), its own coronagraph model
and, through the CLI, its own contrast maps. The same pupil drawn on an array 10 % wider
(issue 36: hcipy and FALCO pad their arrays) must be the same telescope: its
circumscribed diameter measured on the raster, its design, throughput and yields within
1 % of the unpadded file's.
"""
import dataclasses
import json
import re
import shlex
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from yieldao.cli import main
from yieldao.defaults import TELESCOPE_PRESETS
from yieldao.errors import InputError
from yieldao.yields.catalog import default_catalog_path
from yieldao.wavefront.products import Pupil
from yieldao.wavefront.pupil import (PupilSamplingWarning, inscribed_diameter_m, make_pupil,
                                     measured_circumscribed_diameter_m,
                                     measured_inscribed_diameter_m, read_pupil_fits,
                                     segment_centers, telescope_from_pupil_file,
                                     write_pupil_fits)

LUVOIR_B = TELESCOPE_PRESETS["luvoir-b"]
#: The padded array: LUVOIR-B's 8 m pupil drawn on 1126 px across 8.8 m (pixels of
#: 7.815 mm, not aligned with the 1024-px file's 7.8125 mm).
PADDED_WIDTH_M, PADDED_NPIX = 8.8, 1126


@pytest.fixture(scope="module")
def pupil_file(tmp_path_factory):
    """LUVOIR-B's area-exact pupil at 1024 px as a user's file (no INSCRIBD: measured)."""
    path = tmp_path_factory.mktemp("pupil") / "my_telescope.fits"
    write_pupil_fits(make_pupil(1024, LUVOIR_B), path, off_axis=True)
    return path


@pytest.fixture(scope="module")
def padded_file(tmp_path_factory):
    """The same pupil, area-exact, on an array 10 % wider, in the documented format
    (DIAMETER = the array's width, 8.8 m)."""
    path = tmp_path_factory.mktemp("padded") / "padded.fits"
    wide = dataclasses.replace(LUVOIR_B, circumscribed_diameter_m=PADDED_WIDTH_M)
    write_pupil_fits(make_pupil(PADDED_NPIX, wide), path, off_axis=True)
    return path


def test_a_pupil_file_is_the_telescope_it_was_written_from(pupil_file):
    tel = telescope_from_pupil_file(pupil_file)
    # an unpadded array: D is the array's width, 1024 * (8.0 / 1024) = 8.0 exactly
    assert tel.circumscribed_diameter_m == 8.0
    assert tel.n_segments == 55 and tel.off_axis
    # the inscribed diameter measured on the raster: within 2 px (7.8 mm each) of the
    # layout's exact value (6.727 m; the preset states the report's rounded 6.7 m)
    assert abs(tel.inscribed_diameter_m - inscribed_diameter_m(LUVOIR_B)) < 2 * 8.0 / 1024
    assert inscribed_diameter_m(tel) == tel.inscribed_diameter_m
    ref_area = make_pupil(1024, LUVOIR_B).transmission.sum() * (8.0 / 1024) ** 2
    # the same sum, through sqrt and back: a few ulps apart
    assert np.pi * tel.photometric_diameter_m ** 2 / 4 == pytest.approx(ref_area, rel=1e-10)
    # the preset states the photometric diameter to the mm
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
        # 8.0 / n against (1024 * (8.0 / 1024)) / n: the same number, an ulp at most apart
        assert a.pixel_scale_m == pytest.approx(b.pixel_scale_m, rel=1e-10)
    with pytest.warns(PupilSamplingWarning, match="replicates"):
        make_pupil(2048, tel)


def test_a_pupil_files_coronagraph_geometry_is_derived_unless_the_user_set_it(pupil_file):
    from yieldao.config import load_config
    from yieldao.pipeline.telescopes import with_telescope
    tel = telescope_from_pupil_file(pupil_file)
    derived = with_telescope(load_config(None, []), str(pupil_file), design=True).coronagraph
    assert derived.lyot_inner_fraction == 0.0 and derived.lyot_outer_fraction == 0.95
    assert derived.lyot_reference_diameter_m == tel.inscribed_diameter_m
    assert derived.fpm_radius_mas == 28.92 * 15.0 / 8.0      # the same product and quotient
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
    pupil_module._pupil_file.cache_clear()
    pupil_module._file_pupil.cache_clear()
    with pytest.raises(InputError, match="changed since"):
        make_pupil(300, tel)
    assert telescope_from_pupil_file(copy).pupil_sha256 != tel.pupil_sha256
    assert main(["telescopes", "--telescope", str(tmp_path / "nothing.fits")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["telescopes", "--telescope", "luvoir-c"]) == 2
    assert "not a preset" in capsys.readouterr().err


#: Small-grid settings appended to the design command the hint prints (the LP on 128 px
#: and 32 x 32 cells, 4 modes of a short series: seconds instead of minutes).
SMALL_DESIGN = ["--n-modes", "4", "--set", "series.n_frames=800",
                "--set", "coronagraph.design_pupil_npix=128",
                "--set", "coronagraph.design_apodizer_npix=32",
                "--set", "coronagraph.pupil_npix=128", "--no-progress"]


def _design_as_the_hint_says(cmap, pupil, capsys) -> list:
    """Run ``cmap`` on a pupil without a coronagraph, run the design command its error
    prints as written (small-grid settings appended) and return the ``--set`` option the
    error says to give the other commands."""
    assert main([*cmap, "--telescope", pupil, "--out", "refused"]) == 2
    err = capsys.readouterr().err
    hint = re.search(r"design one with `([^`]+)` and give it as (--set \S+)$", err.strip())
    assert hint, err
    command = shlex.split(hint.group(1))
    assert command[0] == "yieldao"
    assert main([*command[1:], *SMALL_DESIGN]) == 0
    return shlex.split(hint.group(2))


def test_a_user_pupil_from_series_to_yield_through_the_cli(pupil_file, padded_file, tmp_path,
                                                            capsys, monkeypatch):
    """Issue 30's Done-when: a user pupil end to end on a small grid -- listed, refused
    without a coronagraph with a design command that runs as printed, an APLC designed for
    it, contrast maps and yields; the file's chain equals the preset's it was written from
    (same apodizer). Issue 36's: the same pupil on a padded array gives the same core
    throughput and yields within 1 %."""
    monkeypatch.chdir(tmp_path)                  # the hint's output folder is relative
    f = str(pupil_file)
    assert main(["telescopes", "--telescope", f]) == 0
    assert "user pupil file" in capsys.readouterr().out
    small = ["--set", "series.n_frames=800", "--set", "series.n_modes=12"]
    cmap = ["contrast", "--series", "B", "--controller", "open,integrator", "--npix", "16",
            "--mags", "-4:11:5", "--no-progress", *small]
    cat = pd.read_csv(default_catalog_path())
    cat[cat.distance_pc < 8].to_csv(tmp_path / "cat.csv", index=False)

    throughput, eecs = {}, {}
    for name, path in (("unpadded", f), ("padded", str(padded_file))):
        # an APLC for the user's pupil: a small LP (128 px, 32 cells); the verification
        # at 2N is reported, and fails, as it should for so coarse a design (issue 25)
        apodizer = _design_as_the_hint_says(cmap, path, capsys)
        text = capsys.readouterr().out
        m = re.search(r"static dark-hole mean ([\d.e+-]+) at 128 px, [\d.e+-]+ at 256 px "
                      r"\((passed|FAILED)", text)
        assert m and float(m.group(1)) < 1e-10, text
        folder = Path(apodizer[1].split("=", 1)[1]).parent
        assert (folder / "apodizer.fits").is_file()
        throughput[name] = json.loads((folder / "summary.json").read_text())[
            "core_throughput_10lod"]

        own = tmp_path / f"own-{name}"
        assert main([*cmap, "--telescope", path, *apodizer,
                     "--set", "coronagraph.pupil_npix=128", "--out", str(own)]) == 0
        from yieldao.contrast.fits_io import from_fits
        ao = from_fits(next(own.glob("contrast_B-integrator*.fits")))
        # the D of lambda/D: 8 m exactly unpadded, measured within a pixel diagonal padded
        assert ao.diameter_m == pytest.approx(8.0, abs=1.5 * PADDED_WIDTH_M / PADDED_NPIX)
        # the open area of the raster (43.44 m^2 to the rounding of the value stated)
        assert ao.collecting_area_m2 == pytest.approx(43.44, rel=1e-3)
        assert ao.static_dark_hole_mean < 1e-10
        assert main(["yield", "--contrast", str(next(own.glob("contrast_B-integrator*.fits"))),
                     "--contrast-no-ao", str(next(own.glob("contrast_B-open*.fits"))),
                     "--scenario", "stable,no-ao", "--catalog", str(tmp_path / "cat.csv"),
                     "--planets", "200", "--no-progress", "--set", "yields.mission_time_yr=0.2",
                     "--telescope", path, "--out", str(tmp_path / f"y-{name}")]) == 0
        s = pd.read_csv(tmp_path / f"y-{name}" / "summary.csv")
        assert (s.yield_eecs > 0).all() and (s.relative_yield <= 1 + 1e-9).all()
        eecs[name] = s.yield_eecs.to_numpy()
    # padded against unpadded (issue 36: 0.076 against 0.223 before; measured after: core
    # throughput 1.0017x, EECs 1.0004-1.0009x): two LP designs on pupils 0.4 px apart in
    # D and resampled differently, so agreement to the 1 % the issue asks, not to rounding
    assert throughput["padded"] == pytest.approx(throughput["unpadded"], rel=0.01)
    np.testing.assert_allclose(eecs["padded"], eecs["unpadded"], rtol=0.01)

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
    from yieldao.contrast.fits_io import from_fits
    for c in ("open", "integrator"):
        a = from_fits(next((tmp_path / "file").glob(f"contrast_B-{c}*.fits")))
        b = from_fits(next((tmp_path / "preset").glob(f"contrast_B-{c}*.fits")))
        # the same model on pupils equal to 1e-11 (the rounding of the area sums): E0
        # agrees far below the 1e-9 asked
        np.testing.assert_allclose(a.static_contrast, b.static_contrast, rtol=1e-9)
        # the series differ only by the segment centres (centroids of the raster, < 1 mm
        # off): measured 1.7e-4
        np.testing.assert_allclose(a.raw_contrast, b.raw_contrast, rtol=2e-3)


def test_a_padded_pupil_file_is_the_telescope_of_its_pupil(pupil_file, padded_file):
    """DIAMETER is the array's width; the D of lambda/D is the pupil's, measured on the
    raster (issue 36: the padded file was an 8.8 m telescope)."""
    flat, padded = telescope_from_pupil_file(pupil_file), telescope_from_pupil_file(padded_file)
    pixel = PADDED_WIDTH_M / PADDED_NPIX
    # LUVOIR-B's vertices reach 4.0 m from the centre (the preset rounds up to the mm);
    # the raster measures it within a pixel diagonal (measured: 8.0033 m, 0.42 px)
    assert abs(padded.circumscribed_diameter_m - 8.0) < np.sqrt(2) * pixel
    assert padded.circumscribed_diameter_m != PADDED_WIDTH_M
    # what the telescope holds is the raster's measurement (the same function and raster)
    assert padded.circumscribed_diameter_m == measured_circumscribed_diameter_m(
        read_pupil_fits(padded_file))
    # the same raster measurements of two renderings: within the 2 px of the measurement
    assert abs(padded.inscribed_diameter_m - flat.inscribed_diameter_m) < 2 * pixel
    # the same area-exact pupil: its open area to the rounding of the sums
    assert padded.photometric_diameter_m == pytest.approx(flat.photometric_diameter_m,
                                                          rel=1e-10)
    assert np.abs(segment_centers(padded) - segment_centers(flat)).max() < 2e-3
    assert "8.8 m array" in padded.source
    for n in (128, 256):
        a, b = make_pupil(n, flat), make_pupil(n, padded)
        assert b.diameter_m == padded.circumscribed_diameter_m and b.n_pixels == n
        # every pixel of light kept (the open area to rounding); the maps differ by the
        # 0.4-px error of D and the resampling of unaligned grids (measured 0.10-0.11 %)
        assert b.transmission.sum() * b.pixel_scale_m ** 2 == pytest.approx(
            a.transmission.sum() * a.pixel_scale_m ** 2, rel=1e-10)
        assert np.abs(a.transmission - b.transmission).sum() < 3e-3 * a.transmission.sum()
    # the file's own sampling across D, not across its array: 1126 * 8.0033 / 8.8
    from yieldao.wavefront.pupil import pupil_file_sampling
    assert pupil_file_sampling(padded) == 1024 and pupil_file_sampling(flat) == 1024
    with pytest.warns(PupilSamplingWarning, match="1024 px across"):
        make_pupil(1100, padded)


def test_hcipys_padded_luvoir_b_is_an_8_m_telescope(tmp_path):
    """hcipy's LUVOIR-B aperture (its own geometry: D_CIRC = 8.0 m) written on an array
    10 % wider reads as an 8 m telescope, like the unpadded array."""
    hcipy = pytest.importorskip("hcipy")
    tel = {}
    for pad in (1.0, 1.1):
        n = int(round(256 * pad))
        grid = hcipy.make_pupil_grid(n, 8.0 * pad)
        aperture, segments = hcipy.make_luvoir_b_aperture(return_segments=True)
        t = np.clip(hcipy.evaluate_supersampled(aperture, grid, 4).shaped, 0.0, 1.0)
        cover = np.array([hcipy.evaluate_supersampled(s, grid, 4).shaped for s in segments])
        index = np.where(t > 0, np.argmax(cover, axis=0), -1).astype(np.int16)
        pupil = Pupil(transmission=t, segment_index=index,
                      segment_centers_m=np.zeros((len(segments), 2)),
                      pixel_scale_m=8.0 * pad / n, segment_circumradius_m=0.955 / np.sqrt(3))
        write_pupil_fits(pupil, tmp_path / f"hcipy{pad}.fits", off_axis=True)
        tel[pad] = telescope_from_pupil_file(tmp_path / f"hcipy{pad}.fits")
        assert read_pupil_fits(tmp_path / f"hcipy{pad}.fits").diameter_m == pytest.approx(
            8.0 * pad, rel=1e-12)                 # n * (8 pad / n): the array's width
    assert tel[1.0].circumscribed_diameter_m == 8.0               # unpadded: DIAMETER
    pixel = 8.8 / 282
    assert abs(tel[1.1].circumscribed_diameter_m - 8.0) < np.sqrt(2) * pixel
    assert abs(tel[1.1].inscribed_diameter_m - tel[1.0].inscribed_diameter_m) < 2 * pixel
    # supersampled 4 x 4 on two unaligned grids: the open areas agree to ~1e-3
    assert tel[1.1].photometric_diameter_m == pytest.approx(tel[1.0].photometric_diameter_m,
                                                            rel=2e-3)


@pytest.mark.filterwarnings("ignore::yieldao.wavefront.pupil.PupilSamplingWarning")
def test_a_check_at_2n_finer_than_the_pupil_file_is_not_performed(tmp_path, capsys):
    """A design verified at 2N on an N-px file would only replicate its pixels: the check
    says "not performed" and why, printed and in apodizer_design.json (issue 36: it said
    passed or FAILED). The series' 128-px pupil replicates the 64-px file too (ignored)."""
    path = tmp_path / "coarse.fits"
    write_pupil_fits(make_pupil(64, LUVOIR_B), path, off_axis=True)
    out = tmp_path / "d"
    assert main(["coronagraph", "--telescope", str(path), "--design", "--series", "B",
                 "--n-modes", "2", "--set", "series.n_frames=400",
                 "--set", "coronagraph.design_pupil_npix=64",
                 "--set", "coronagraph.design_apodizer_npix=32",
                 "--set", "coronagraph.pupil_npix=64",
                 "--set", "coronagraph.sensitivity_pupil_npix=64",
                 "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.startswith("design verification"))
    assert "check at 128 px not performed" in line and "64 px across" in line, line
    assert "passed" not in line and "FAILED" not in line
    check = json.loads((out / "apodizer_design.json").read_text())["verification"]
    assert check["performed"] is False and check["passed"] is None
    assert check["static_mean_2n"] is None and "replicates" in check["reason"]
    assert check["static_mean_n"] > 0 and check["pupil_npix"] == 64
