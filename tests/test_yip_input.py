"""Coronagraphs from yield input packages (issue 30): ``yieldao yield --yip DIR``.

The independent check is a round trip through the community's reader: the package's own
coronagraph written as a YIP (the export that yippy is already tested to read) and read
back with yippy's photometry must give the package's own photometry and yields, and the
dynamic term added to it must be the map's (closed forms at scale 0, 1, 2).
"""
import dataclasses
import importlib.util
import re

import numpy as np
import pandas as pd
import pytest

from yieldao.cli import main
from yieldao.errors import InputError
from yieldao.yields.catalog import default_catalog_path

# not imported here: yippy's logger opens ./debug.log at import (the package imports it
# from a temporary folder, yieldao.contrast.yip.load_yippy)
if importlib.util.find_spec("yippy") is None:
    pytest.skip("yippy is not installed", allow_module_level=True)

SMALL = ["--set", "series.n_frames=800", "--set", "series.n_modes=12",
         "--set", "coronagraph.pupil_npix=256"]


@pytest.fixture(scope="module")
def maps_and_yip(tmp_path_factory):
    """Contrast maps (B, open and integrator) and the static coronagraph of the same
    scenario as a YIP (the integrator map's export with every modal variance 0)."""
    from yieldao.config import load_config
    from yieldao.contrast.fits_io import from_fits
    from yieldao.pipeline.scenario import write_scenario_yip
    root = tmp_path_factory.mktemp("yipin")
    assert main(["contrast", "--series", "B", "--controller", "open,integrator", "--npix",
                 "16", "--mags", "-4:11:5", "--no-progress", "--out", str(root / "c"),
                 *SMALL]) == 0
    ao = next((root / "c").glob("contrast_B-integrator*.fits"))
    cmap = from_fits(ao)
    cfg = load_config(None, [s for s in SMALL if s != "--set"])
    from yieldao.pipeline.scenario import ContrastScenario
    # the contrast command's scenario (its defaults: the configured loop rates)
    scenario = ContrastScenario("B", "integrator", tuple(cfg.loop.rates_hz), 16,
                                tuple(map(float, cmap.magnitudes)))
    still = dataclasses.replace(cmap, modal_variances_m2=np.zeros_like(cmap.modal_variances_m2))
    write_scenario_yip(scenario, still, -4.0, root / "yip", cfg, str(root / "c" / "cache"))
    return root, ao, next((root / "c").glob("contrast_B-open*.fits")), root / "yip"


def test_a_yip_reads_back_as_the_packages_own_coronagraph(maps_and_yip):
    """Issue 36: the package's map -> its YIP -> the reader gives the map's raw contrast
    (normalised by the unocculted peak, not the farthest PSF's brightest pixel: 1.21x
    too high before) and its core throughput (photometry on the source's position)."""
    import json

    from astropy.io import fits

    from yieldao.contrast.fits_io import from_fits
    from yieldao.contrast.yip import contrast_map_from_yip
    _, ao, _, yip = maps_and_yip
    cmap = from_fits(ao)
    got = contrast_map_from_yip(yip, collecting_area_m2=cmap.collecting_area_m2,
                                separations_lod=cmap.separation_lod)
    assert got.diameter_m == pytest.approx(cmap.diameter_m)
    assert got.wavelength_m == pytest.approx(cmap.wavelength_m)
    assert got.bandwidth_fraction == pytest.approx(cmap.bandwidth_fraction, rel=1e-6)
    # the normalisation: the off-axis PSFs read at their sources, the brightest within
    # the mask's Babinet term of the unocculted peak (measured +2.5e-3; old: 0.83x)
    assert got.peak_per_lod2 == pytest.approx(cmap.peak_per_lod2, rel=5e-3)
    record = json.loads((yip / "yieldao_provenance.json").read_text())
    assert record["unocculted_peak_per_lod2"] == pytest.approx(cmap.peak_per_lod2, rel=1e-10)
    # core throughput at every separation of the map: the same photometry, the map's own
    # curve interpolated linearly from the sensitivity's 0.25 lambda/D steps (measured
    # 1.3 % at 3.5-3.8 lambda/D, < 5e-4 beyond 5; old, yippy's peak-centred aperture: 1.5x)
    np.testing.assert_allclose(got.core_throughput, cmap.core_throughput, rtol=0.02)
    s = (got.separation_lod >= 5) & (got.separation_lod <= 11)
    # yippy's radial mean of sky_trans.fits against the curve it was made from
    np.testing.assert_allclose(got.sky_throughput[s], cmap.sky_throughput[s], rtol=0.02)
    # the raw contrast: the dark hole's area-weighted mean over the map's annuli a pixel
    # inside its 3.5-12 lambda/D edges. Its integral is the same on the YIP's grid (the
    # star on a pixel) and the map's (between four); what remains is the YIP's band
    # weighting (energy per pixel weighs each wavelength by its pixel solid angle
    # (lambda0/lambda)^2, the map's contrast equally): measured 0.985 (old: 1.19). Annulus
    # by annulus the two samplings differ more (stellar_intensity_profile): 0.90-1.06 here,
    # 0.95-1.18 on the default 1024-px pupil
    sep = cmap.separation_lod
    pix = fits.getheader(yip / "stellar_intens.fits")["PIXSCALE"]        # one annulus
    inner = (sep >= 3.5 + pix) & (sep <= 12.0 - pix)
    mean = lambda c: np.sum(c[inner] * sep[inner]) / np.sum(sep[inner])  # noqa: E731
    assert mean(got.static_contrast) == pytest.approx(mean(cmap.static_contrast), rel=0.02)
    ratio = got.static_contrast[inner] / cmap.static_contrast[inner]
    assert 0.8 < ratio.min() and ratio.max() < 1.25, ratio


def test_the_dynamic_term_added_to_a_yip_is_the_maps(maps_and_yip):
    from yieldao.contrast.fits_io import from_fits
    from yieldao.contrast.yip import contrast_map_from_yip, with_dynamic_term
    _, ao, _, yip = maps_and_yip
    cmap = from_fits(ao)
    static = contrast_map_from_yip(yip, collecting_area_m2=cmap.collecting_area_m2,
                                   separations_lod=cmap.separation_lod)
    zero, one, two = (with_dynamic_term(static, cmap, s) for s in (0.0, 1.0, 2.0))
    # C_static + 0.0 x dyn is C_static exactly (x + 0.0 == x for finite dyn)
    np.testing.assert_array_equal(zero.raw_contrast,
                                  np.repeat(static.static_contrast[None], 4, axis=0))
    # (2 - 1) and (1 - 0) are differences of nearly equal numbers: each sum C + s dyn and
    # each difference carries half an ulp of its own magnitude, so the identity holds to
    # 2.5 eps of the largest raw contrast (bound; 4 eps asserted), not to an rtol of the
    # small difference (1.34e-12 relative seen on a fresh machine)
    eps = np.finfo(float).eps
    atol = 4 * eps * np.abs(two.raw_contrast).max()
    np.testing.assert_allclose(two.raw_contrast - one.raw_contrast,
                               one.raw_contrast - zero.raw_contrast, rtol=0, atol=atol)
    np.testing.assert_allclose(one.raw_contrast - one.static_contrast[None],
                               cmap.raw_contrast - cmap.static_contrast[None], rtol=0,
                               atol=4 * eps * np.abs(one.raw_contrast).max())
    np.testing.assert_array_equal(one.magnitudes, cmap.magnitudes)
    with pytest.raises(InputError, match="separations"):
        with_dynamic_term(contrast_map_from_yip(yip, collecting_area_m2=1.0), cmap)
    with pytest.raises(InputError, match="lambda/D differ"):
        with_dynamic_term(static, dataclasses.replace(cmap, diameter_m=8.0))
    with pytest.raises(InputError, match="dynamic-scale"):
        with_dynamic_term(static, cmap, -1.0)


def test_yield_with_a_yip_through_the_cli(maps_and_yip, tmp_path, capsys):
    """The stable yield of the package's own coronagraph read as a YIP is its own stable
    yield within 2 % at floors 1/2 and 1/10 (issue 36); with the maps' dynamic terms at
    scale 1 the relative yields are the maps' own; a bad folder is refused naming what is
    missing."""
    root, ao, no_ao, yip = maps_and_yip
    cat = pd.read_csv(default_catalog_path())
    cat[cat.distance_pc < 10].to_csv(tmp_path / "cat.csv", index=False)
    common = ["--catalog", str(tmp_path / "cat.csv"), "--planets", "200", "--floor",
              "0.5,0.1", "--no-progress", "--set", "yields.mission_time_yr=0.2"]
    assert main(["yield", "--contrast", str(ao), "--contrast-no-ao", str(no_ao),
                 "--scenario", "stable,no-ao,lgs", *common, "--out", str(tmp_path / "own")]) == 0
    assert main(["yield", "--yip", str(yip), "--scenario", "stable", *common,
                 "--out", str(tmp_path / "stable")]) == 0
    assert "yield input package" in capsys.readouterr().out
    assert main(["yield", "--yip", str(yip), "--contrast", str(ao), "--contrast-no-ao",
                 str(no_ao), "--dynamic-scale", "1", "--scenario", "stable,no-ao,lgs",
                 *common, "--out", str(tmp_path / "dyn")]) == 0
    own = pd.read_csv(tmp_path / "own" / "summary.csv")
    st = pd.read_csv(tmp_path / "stable" / "summary.csv")
    dyn = pd.read_csv(tmp_path / "dyn" / "summary.csv")

    def pick(t, s, f):
        return t[(t.scenario == s) & np.isclose(t.floor_fraction, f)].iloc[0]
    for f in (0.5, 0.1):
        # the same coronagraph, photometered alike; measured 0.993 / 0.992 of the map's
        # EECs on the package's offsets, 0.999 / 0.998 on the map's separations (before:
        # 1.008 / 1.015, a raw contrast 1.2x too high against yippy's throughput 1.14x at
        # 4 lambda/D)
        assert pick(st, "stable", f).yield_eecs == pytest.approx(
            pick(own, "stable", f).yield_eecs, rel=0.02), f
        assert pick(dyn, "stable", f).yield_eecs == pytest.approx(
            pick(own, "stable", f).yield_eecs, rel=0.02), f
        for s in ("no-ao", "lgs"):
            assert pick(dyn, s, f).relative_yield == pytest.approx(
                pick(own, s, f).relative_yield, abs=0.03), (s, f)
    assert main(["yield", "--yip", str(tmp_path), "--scenario", "stable", *common,
                 "--out", str(tmp_path / "bad")]) == 2
    assert re.search(r"not a yield input package \(missing", capsys.readouterr().err)
    assert main(["yield", "--yip", str(yip), "--scenario", "stable,no-ao", *common,
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--contrast" in capsys.readouterr().err
