"""Telescopes as data (issue 30, first part): presets with their geometry, a general
segmented pupil, a user's pupil file, ``yieldao telescopes``."""
import dataclasses
import re

import numpy as np
import pandas as pd
import pytest
from astropy.io import fits

from yieldao.cli import main
from yieldao.defaults import TELESCOPE_PRESETS, TelescopeParams
from yieldao.errors import InputError
from yieldao.yields.catalog import default_catalog_path
from yieldao.wavefront.pupil import (inscribed_diameter_m, make_luvoir_a_pupil, make_pupil,
                                     read_pupil_fits, segment_centers, segment_vertices,
                                     write_pupil_fits)

PRESETS = sorted(TELESCOPE_PRESETS)


def test_luvoir_a_is_the_default_and_unchanged():
    assert TELESCOPE_PRESETS["luvoir-a"] == TelescopeParams()
    a, b = make_luvoir_a_pupil(128), make_pupil(128, TELESCOPE_PRESETS["luvoir-a"])
    assert a.transmission.tobytes() == b.transmission.tobytes()
    assert a.name == "LUVOIR-A" and a.n_segments == 120


@pytest.mark.parametrize("key", PRESETS)
def test_collecting_area_is_the_segments_area(key):
    t = TELESCOPE_PRESETS[key]
    p = make_pupil(256, t)
    area = p.transmission.sum() * p.pixel_scale_m ** 2
    closed = t.n_segments * t.segment_flat_to_flat_m ** 2 * np.sqrt(3) / 2    # hexagons
    # LUVOIR-A's outer vertices reach 3 mm beyond its 15 m array: a sliver is clipped
    assert area == pytest.approx(closed, rel=2e-5 if key == "luvoir-a" else 1e-9)
    assert p.n_segments == t.n_segments
    assert 2 * np.sqrt(area / np.pi) == pytest.approx(
        t.photometric_diameter_m, abs=0.001 if key != "luvoir-a" else 0.1)


@pytest.mark.parametrize("key", PRESETS)
def test_stated_diameters_are_the_layouts(key):
    t = TELESCOPE_PRESETS[key]
    verts = np.concatenate([segment_vertices(c, t.segment_flat_to_flat_m)
                            for c in segment_centers(t)])
    reach = 2 * np.hypot(*verts.T).max()
    if t.source.startswith("parametric"):   # every vertex inside, rounded up to the mm
        assert 0 <= t.circumscribed_diameter_m - reach < 1e-3
    else:                                     # the source's round number (15 m, 8 m)
        assert abs(t.circumscribed_diameter_m - reach) < 0.01
    measured = inscribed_diameter_m(t)
    assert measured == pytest.approx(t.inscribed_diameter_m, abs=0.03)
    # independent: the largest centred disc inside a rasterised pupil with bridged gaps
    n = 1024
    p = make_pupil(n, t, gap_padding=0.0)
    x, y = p.coordinates_m()
    r = np.hypot(x, y)
    hole = (p.transmission < 0.5) & (r > (0 if t.central_segment else
                                          1.1 * t.segment_flat_to_flat_m))
    raster = 2 * r[hole].min()
    assert raster == pytest.approx(measured, abs=3 * p.pixel_scale_m)


def test_a_wrong_segment_count_and_struts_off_axis_are_refused():
    with pytest.raises(InputError, match="n_segments"):
        segment_centers(dataclasses.replace(TELESCOPE_PRESETS["luvoir-b"], n_segments=61))
    with pytest.raises(InputError, match="off-axis"):
        make_pupil(64, TELESCOPE_PRESETS["luvoir-b"], with_struts=True)


def test_a_user_pupil_file_round_trips(tmp_path):
    t = TELESCOPE_PRESETS["luvoir-b"]
    p = make_pupil(128, t)
    path = write_pupil_fits(p, tmp_path / "pupil.fits")
    q = read_pupil_fits(path)
    assert q.transmission.tobytes() == p.transmission.tobytes()
    assert np.array_equal(q.segment_index, p.segment_index)
    assert q.diameter_m == pytest.approx(t.circumscribed_diameter_m)
    # centroids of the rasterised segments sit on the lattice, to the bias of the label
    # map (each edge pixel is labelled with the segment covering most of it)
    np.testing.assert_allclose(q.segment_centers_m, p.segment_centers_m,
                               atol=0.15 * p.pixel_scale_m)
    # without the stored circumradius it comes from the segments' mean area
    with fits.open(path) as hdul:
        del hdul[0].header["SEGRAD"]
        hdul.writeto(tmp_path / "nosegrad.fits")
    assert read_pupil_fits(tmp_path / "nosegrad.fits").segment_circumradius_m == \
        pytest.approx(p.segment_circumradius_m, rel=0.01)


def test_bad_user_pupils_are_refused(tmp_path):
    t = np.ones((32, 32))
    fits.PrimaryHDU(t).writeto(tmp_path / "noseg.fits")
    with pytest.raises(InputError, match="SEGMENTS"):
        read_pupil_fits(tmp_path / "noseg.fits", diameter_m=6.0)
    seg = np.full((32, 32), -1, np.int16)
    seg[:16] = 0
    fits.HDUList([fits.PrimaryHDU(t), fits.ImageHDU(seg, name="SEGMENTS")]).writeto(
        tmp_path / "leak.fits")
    with pytest.raises(InputError, match="outside every segment"):
        read_pupil_fits(tmp_path / "leak.fits", diameter_m=6.0)
    with pytest.raises(InputError, match="DIAMETER"):
        read_pupil_fits(tmp_path / "leak.fits")


def test_the_telescopes_command_lists_the_presets(tmp_path, capsys):
    assert main(["telescopes", "--pupil-npix", "128", "--csv", str(tmp_path / "t.csv")]) == 0
    out = capsys.readouterr().out
    table = pd.read_csv(tmp_path / "t.csv")
    assert len(table) >= 4 and set(table.preset) == set(TELESCOPE_PRESETS)
    for key in TELESCOPE_PRESETS:
        assert key in out
    assert (table.off_axis.sum() >= 3) and table.source.str.len().min() > 20


def test_series_on_another_telescope_keep_table1s_statistics(tmp_path):
    """`yieldao modes --telescope luvoir-b`: series B built from LUVOIR-B's own segments,
    calibrated to the same total RMS and Table 1 variance fractions (issue 30)."""
    out = tmp_path / "m"
    assert main(["modes", "--telescope", "luvoir-b", "--series", "B", "--n-modes", "10",
                 "--set", "series.n_frames=1600", "--set", "series.n_pixels=64",
                 "--out", str(out), "--no-progress"]) == 0
    with fits.open(out / "modes.fits") as hdul:
        mask = np.asarray(hdul["MASK"].data, bool)
    assert np.array_equal(mask, make_pupil(64, TELESCOPE_PRESETS["luvoir-b"]).mask)
    table = pd.read_csv(out / "modes_table.csv")
    from yieldao.defaults import SERIES_TOTAL_RMS_PM, table1_rows
    rms = np.sqrt(np.sum(table.opd_rms_pm.to_numpy() ** 2) / table.var_pct.sum() * 100)
    assert rms == pytest.approx(SERIES_TOTAL_RMS_PM["B"], rel=0.03)
    paper = [row[2] for row in table1_rows("B")][:3]          # % variance, modes 1-3
    np.testing.assert_allclose(table.var_pct[:3], paper, rtol=0.15)


def test_every_command_takes_a_telescope_and_every_preset_has_its_coronagraph():
    from yieldao.cli import build_parser
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    takes = {name for name, p in sub.choices.items()
             if any("--telescope" in a.option_strings or "--telescopes" in a.option_strings
                    for a in p._actions)}
    assert takes >= set(sub.choices) - {"config"}, set(sub.choices) - takes
    from yieldao.pipeline.telescopes import telescope_recipe, with_telescope
    from yieldao.defaults import Config
    for key in TELESCOPE_PRESETS:
        if key != "luvoir-a":
            assert telescope_recipe(key) is not None, key
            cfg = with_telescope(Config(), key)
            assert cfg.coronagraph.lyot_reference_diameter_m == \
                TELESCOPE_PRESETS[key].inscribed_diameter_m


def test_coronagraph_for_luvoir_b_holds_its_dark_hole_at_n_and_2n(tmp_path, capsys):
    """Issue 30's bar: `yieldao coronagraph --telescope luvoir-b --series B` reports a
    static dark-hole mean <= 1e-10 at its design sampling and at twice it."""
    out = tmp_path / "c"
    assert main(["coronagraph", "--telescope", "luvoir-b", "--series", "B", "--n-modes", "4",
                 "--set", "series.n_frames=800", "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    m = re.search(r"static dark-hole mean ([\d.e+-]+) at 1024 px, ([\d.e+-]+) at 2048 px "
                  r"\(passed", text)
    assert m and max(float(m.group(1)), float(m.group(2))) <= 1e-10, text
    from yieldao.coronagraph.products import ContrastSensitivity
    sens = ContrastSensitivity.from_fits(out / "sensitivity.fits")
    assert sens.diameter_m == pytest.approx(8.0) and sens.static_contrast() <= 1e-10
    assert sens.collecting_area_m2 == pytest.approx(43.44, rel=1e-3)


def test_luvoir_b_from_series_to_yield_through_the_cli(tmp_path, capsys):
    """`contrast` and `yield` with --telescope luvoir-b: the maps carry LUVOIR-B's
    diameter, area and static dark hole; the yield reads them (and refuses them for the
    default telescope, whose diameter differs)."""
    out = tmp_path / "c"
    assert main(["contrast", "--telescope", "luvoir-b", "--series", "B", "--controller",
                 "open,integrator", "--npix", "16", "--mags", "-4:11:5", "--out", str(out),
                 "--no-progress", "--set", "series.n_frames=800",
                 "--set", "series.n_modes=12"]) == 0
    from yieldao.contrast.fits_io import from_fits
    ao = from_fits(next(out.glob("contrast_B-integrator*.fits")))
    assert ao.diameter_m == pytest.approx(8.0)
    assert ao.collecting_area_m2 == pytest.approx(43.44, rel=1e-3)
    assert ao.static_dark_hole_mean == pytest.approx(6.69e-11, rel=0.02)   # the design's
    assert np.all(ao.raw_contrast >= ao.static_contrast[None, :])
    small = pd.read_csv(default_catalog_path())
    small[small.distance_pc < 8].to_csv(tmp_path / "cat.csv", index=False)
    argv = ["yield", "--contrast", str(next(out.glob("contrast_B-integrator*.fits"))),
            "--contrast-no-ao", str(next(out.glob("contrast_B-open*.fits"))),
            "--scenario", "stable,no-ao", "--catalog", str(tmp_path / "cat.csv"),
            "--planets", "200", "--no-progress", "--set", "yields.mission_time_yr=0.2"]
    capsys.readouterr()
    assert main(argv + ["--out", str(tmp_path / "y")]) == 2          # 15 m params, 8 m map
    assert "telescope_diameter_m" in capsys.readouterr().err
    assert main(argv + ["--telescope", "luvoir-b", "--out", str(tmp_path / "y")]) == 0
    s = pd.read_csv(tmp_path / "y" / "summary.csv")
    assert (s.yield_eecs > 0).all() and (s.relative_yield <= 1 + 1e-9).all()


def test_the_stability_by_telescope_study_runs_on_a_small_grid(tmp_path):
    """studies/stability_by_telescope.py (issue 30) on a reduced grid: a requirement per
    telescope, shape and option; the yields fall as the series grows; the smaller
    telescope has the smaller stable yield."""
    import sys
    from pathlib import Path
    studies = str(Path(__file__).resolve().parents[1] / "studies")
    sys.path.insert(0, studies)
    try:
        import stability_by_telescope as study
        summary = study.main(["--out", str(tmp_path), "--telescopes", "luvoir-a,luvoir-b",
                              "--shapes", "B", "--scales", "0.3,3",
                              "--set", "series.n_frames=800", "--set", "series.n_modes=12",
                              "--set", "loop.magnitude_step=5",
                              "--scheduler", "serial", "--planets", "200"])
    finally:
        sys.path.remove(studies)
    assert len(summary) == 2 * 3
    table = pd.read_csv(tmp_path / "stability_by_telescope.csv")
    for _, g in table.groupby("telescope"):
        g = g.sort_values("rms_scale")
        assert (np.diff(g["no AO"]) < 0).all()                  # more WFE, less yield
        assert (g["LGS V=-4"] >= g["no AO"] - 1e-9).all()       # a bright LGS helps
    stable = table.groupby("telescope").stable_eecs.first()
    assert stable["luvoir-b"] < stable["luvoir-a"]
    assert (tmp_path / "stability_by_telescope.png").stat().st_size > 1000


def test_the_product_store_keys_series_by_telescope(tmp_path):
    """A synthetic series is built from the telescope's segments, so its stored PCA is
    keyed by the telescope too (it was not: LUVOIR-B was answered LUVOIR-A's modes)."""
    from yieldao.config import apply_overrides
    from yieldao.defaults import Config
    from yieldao.pipeline.store import cached_series_modes
    from yieldao.pipeline.telescopes import with_telescope
    cfg = apply_overrides(Config(), ["series.n_frames=200", "series.n_pixels=32"])
    a, _ = cached_series_modes("B", cfg, n_modes=4, store=tmp_path)
    b, _ = cached_series_modes("B", with_telescope(cfg, "luvoir-b"), n_modes=4, store=tmp_path)
    assert np.array_equal(a.mask, make_pupil(32).mask)
    assert np.array_equal(b.mask, make_pupil(32, TELESCOPE_PRESETS["luvoir-b"]).mask)


def test_the_time_domain_check_holds_on_luvoir_b(tmp_path, capsys):
    """`yieldao validate --telescope luvoir-b`: residual frames propagated through the
    LUVOIR-B APLC give the modal formula's contrast (eq. 20) -- the per-telescope
    contrast model checked by direct simulation, not by its own code path."""
    assert main(["validate", "--telescope", "luvoir-b", "--series", "B", "--controller",
                 "integrator", "--mags", "0", "--frames", "8000", "--realisations", "1",
                 "--pupil-frames", "400", "--truncation-frames", "0",
                 "--set", "series.n_frames=800", "--out", str(tmp_path / "v")]) == 0
    out = capsys.readouterr().out
    ratio = float(re.search(r"contrast propagated [\d.e+-]+ / modal [\d.e+-]+ = ([\d.]+)",
                            out).group(1))
    assert ratio == pytest.approx(1.0, abs=0.03)


def test_the_demo_runs_on_another_telescope_with_its_stability_section(tmp_path):
    """`yieldao demo --telescope luvoir-b --stability` on the reduced sizes: the report
    says which telescope it is and that the paper's numbers are LUVOIR-A's; the
    stability section's LUVOIR-B C row at k = 1 is the demo's own C yields (two code
    paths: the study's sweep tasks and the demo's yield stage)."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from conftest import reduced_demo_inputs
    from yieldao.pipeline import run_demo
    from yieldao.pipeline.telescopes import with_telescope
    cfg, settings = reduced_demo_inputs()
    cfg = with_telescope(cfg, "luvoir-b")
    settings = dataclasses.replace(settings, stability=True, stability_scales=(0.3, 1.0),
                                   stability_telescopes=("luvoir-b",), single_visit=False,
                                   convention_planets_per_star=0)
    r = run_demo(tmp_path, cfg, settings, progress=False)
    report = (tmp_path / "report.md").read_text()
    assert "**Telescope: LUVOIR-B**" in report and "are LUVOIR-A's" in report
    m = re.search(r"The luvoir-b C-shaped row at k = 1 is the demo's own C series "
                  r"\(floor 0.1\): stable ([\d.]+) EECs \(demo ([\d.]+)\), no AO ([\d.]+) "
                  r"\(demo ([\d.]+)\), NGS ([\d.]+) \(demo ([\d.]+)\), LGS V = -4 ([\d.]+) "
                  r"\(demo ([\d.]+)\)", report)
    assert m, report[report.find("## Beyond the paper: the dynamic"):][:1500]
    values = [float(v) for v in m.groups()]
    for study, demo in zip(values[::2], values[1::2]):
        assert study == pytest.approx(demo, abs=1e-3)
    assert r.yields.stable_eecs[0.1] < 60               # an 8 m telescope, not LUVOIR-A
    assert (tmp_path / "stability" / "stability.png").stat().st_size > 1000
