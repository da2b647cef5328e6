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
    from yieldao.contrast.fits_io import from_fits
    from yieldao.contrast.yip import contrast_map_from_yip
    _, ao, _, yip = maps_and_yip
    cmap = from_fits(ao)
    got = contrast_map_from_yip(yip, collecting_area_m2=cmap.collecting_area_m2)
    assert got.diameter_m == pytest.approx(cmap.diameter_m)
    assert got.wavelength_m == pytest.approx(cmap.wavelength_m)
    assert got.bandwidth_fraction == pytest.approx(cmap.bandwidth_fraction, rel=1e-6)
    s = (got.separation_lod >= 5) & (got.separation_lod <= 11)
    at = lambda arr: np.interp(got.separation_lod[s], cmap.separation_lod, arr)  # noqa: E731
    # two photometry codes on the same PSFs (yippy: aperture on the PSF peak of the
    # sampled image; ours: on the source's position, fine local grid)
    np.testing.assert_allclose(got.core_throughput[s], at(cmap.core_throughput), rtol=0.02)
    np.testing.assert_allclose(got.sky_throughput[s], at(cmap.sky_throughput), rtol=0.02)
    # the stellar leakage in the core: yippy's core-mean intensity vs our azimuthal mean
    # of |E0|^2 times the core area, as energy (the raw contrasts' normalisations differ)
    ours = at(cmap.static_contrast) * cmap.peak_per_lod2 * at(cmap.core_area_lod2)
    theirs = got.static_contrast[s] * got.peak_per_lod2 * got.core_area_lod2[s]
    ratio = theirs / ours
    assert np.median(ratio) == pytest.approx(1.0, abs=0.25), ratio


def test_the_dynamic_term_added_to_a_yip_is_the_maps(maps_and_yip):
    from yieldao.contrast.fits_io import from_fits
    from yieldao.contrast.yip import contrast_map_from_yip, with_dynamic_term
    _, ao, _, yip = maps_and_yip
    cmap = from_fits(ao)
    static = contrast_map_from_yip(yip, collecting_area_m2=cmap.collecting_area_m2,
                                   separations_lod=cmap.separation_lod)
    zero, one, two = (with_dynamic_term(static, cmap, s) for s in (0.0, 1.0, 2.0))
    np.testing.assert_array_equal(zero.raw_contrast,
                                  np.repeat(static.static_contrast[None], 4, axis=0))
    np.testing.assert_allclose(two.raw_contrast - one.raw_contrast,
                               one.raw_contrast - zero.raw_contrast, rtol=1e-12, atol=0)
    np.testing.assert_allclose(one.raw_contrast - one.static_contrast[None],
                               cmap.raw_contrast - cmap.static_contrast[None], rtol=1e-12,
                               atol=1e-25)
    np.testing.assert_array_equal(one.magnitudes, cmap.magnitudes)
    with pytest.raises(InputError, match="separations"):
        with_dynamic_term(contrast_map_from_yip(yip, collecting_area_m2=1.0), cmap)
    with pytest.raises(InputError, match="lambda/D differ"):
        with_dynamic_term(static, dataclasses.replace(cmap, diameter_m=8.0))
    with pytest.raises(InputError, match="dynamic-scale"):
        with_dynamic_term(static, cmap, -1.0)


def test_yield_with_a_yip_through_the_cli(maps_and_yip, tmp_path, capsys):
    """The stable yield of the package's own coronagraph read as a YIP is its own stable
    yield (two photometry codes: within 5 %); with the maps' dynamic terms at scale 1 the
    relative yields are the maps' own; a bad folder is refused naming what is missing."""
    root, ao, no_ao, yip = maps_and_yip
    cat = pd.read_csv(default_catalog_path())
    cat[cat.distance_pc < 10].to_csv(tmp_path / "cat.csv", index=False)
    common = ["--catalog", str(tmp_path / "cat.csv"), "--planets", "200", "--floor", "0.1",
              "--no-progress", "--set", "yields.mission_time_yr=0.2"]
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
    pick = lambda t, s: t[t.scenario == s].iloc[0]  # noqa: E731
    assert pick(st, "stable").yield_eecs == pytest.approx(pick(own, "stable").yield_eecs,
                                                          rel=0.05)
    # the same package read on its own offsets (0.5 lambda/D apart) and on the map's
    # separations: measured 16.12 / 16.13 EECs (own coronagraph: 15.88)
    assert pick(dyn, "stable").yield_eecs == pytest.approx(pick(st, "stable").yield_eecs,
                                                           rel=0.01)
    for s in ("no-ao", "lgs"):
        assert pick(dyn, s).relative_yield == pytest.approx(pick(own, s).relative_yield,
                                                            abs=0.03), s
    assert main(["yield", "--yip", str(tmp_path), "--scenario", "stable", *common,
                 "--out", str(tmp_path / "bad")]) == 2
    assert re.search(r"not a yield input package \(missing", capsys.readouterr().err)
    assert main(["yield", "--yip", str(yip), "--scenario", "stable,no-ao", *common,
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--contrast" in capsys.readouterr().err
