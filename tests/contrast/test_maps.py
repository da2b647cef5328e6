"""Contrast maps: long-exposure sums, monotonicity in magnitude, the static floor of A,
FITS/ECSV outputs, the CLI, and a real sweep on a Dask LocalCluster."""
import dataclasses

import numpy as np
import pytest

from yieldao import InputError
from yieldao.cli import main
from yieldao.config import apply_overrides
from yieldao.contrast.fits_io import from_fits, to_fits
from yieldao.contrast.maps import contrast_map, modal_variances, open_loop_map
from yieldao.contrast.products import map_from_arrays, map_to_arrays
from yieldao.pipeline.scenario import (ContrastScenario, SweepTask, compute_contrast,
                                       scenario_sweep_compute)
from yieldao.pipeline.sweep import run_sweep
from yieldao.coronagraph.products import ContrastSensitivity
from yieldao.defaults import Config

#: Reduced configuration: the 128-pixel pupil the default apodizer was designed on (a
#: resampled apodizer on another grid loses the dark hole) but only
#: 1600 frames (4 s) -- the pipeline end to end
#: in seconds; the full-size runs are in the studies and the slow tests.
SMALL = apply_overrides(Config(), ["series.n_frames=1600", "series.n_pixels=128",
                                   "coronagraph.pupil_npix=256",
                                   "series.n_modes=24"])
MAGS = (-4.0, -1.0, 2.0, 5.0, 8.0, 11.0)


def toy_sensitivity(n_modes=4, m=24, seed=0):
    rng = np.random.default_rng(seed)
    u = (np.arange(m) - (m - 1) / 2) * 0.75
    r = np.hypot(u[None], u[:, None])
    dh = (r >= 3.5) & (r <= 8.0)
    e0 = 1e-5 * (rng.standard_normal((2, m, m)) + 1j * rng.standard_normal((2, m, m)))
    de = 1e6 * (rng.standard_normal((n_modes, 2, m, m)) + 1j * rng.standard_normal((n_modes, 2, m, m)))
    sep = np.arange(0.0, 12.01, 0.5)
    return ContrastSensitivity(np.array([520e-9, 580e-9]), u, e0, de, dh, sep,
                               np.clip(sep / 4, 0, 1) * 0.1, np.full(sep.size, 1.54),
                               550e-9, 15.0, "toy", {})


def test_open_loop_contrast_is_static_plus_variance_weighted_sensitivities():
    sens = toy_sensitivity()
    ol = np.array([4e-23, 1e-23, 3e-24, 1e-24, 5e-25])
    cmap = open_loop_map(sens, MAGS, ol)
    de2_dh = np.mean(np.abs(sens.de_per_m) ** 2, axis=1)[:, sens.dark_hole].mean(axis=1)
    static = np.mean(np.abs(sens.e0) ** 2, axis=0)[sens.dark_hole].mean()
    expected = static + np.sum(ol[:4] * de2_dh)
    # per-pixel maps then their mean, against the mean of each mode's map then the sum:
    # ~300 positive terms in another order (<= 300 eps); house floor 1e-10
    np.testing.assert_allclose(cmap.dark_hole_mean, expected, rtol=1e-10)
    assert cmap.static_dark_hole_mean == pytest.approx(static, rel=1e-12)
    np.testing.assert_allclose(cmap.dynamic_contrast, cmap.raw_contrast - cmap.static_contrast)


def test_uncontrolled_modes_keep_their_open_loop_variance():
    res = np.array([[1.0, 2.0, 3.0], [0.5, 0.5, 0.5]])
    ol = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    var = modal_variances(res, ol, n_sensitivity_modes=5, n_controlled=2)
    np.testing.assert_array_equal(var, [[1, 2, 30, 40, 50], [0.5, 0.5, 30, 40, 50]])
    with pytest.raises(InputError, match="n_controlled"):
        modal_variances(res, ol, 5, n_controlled=4)
    with pytest.raises(InputError, match="fewer"):
        modal_variances(res, ol[:3], 5)


def test_magnitude_outside_the_grid_is_an_error():
    cmap = open_loop_map(toy_sensitivity(), MAGS, np.full(4, 1e-24))
    with pytest.raises(InputError, match="magnitude"):
        cmap.contrast_at(12.0, 5.0)
    mid = cmap.contrast_at(0.5, cmap.separation_lod[3])
    assert mid == pytest.approx(cmap.raw_contrast[0, 3], rel=1e-9)


@pytest.fixture(scope="module")
def small_maps(shared_cache):
    cache = shared_cache
    out = {}
    # series C with every controller; A's open loop only (the tests use no other A map)
    for series, ctrl in [("C", c) for c in ("open", "integrator", "predictive")] + [("A", "open")]:
        sc = ContrastScenario(series, ctrl, n_pix=16, magnitudes=MAGS)
        out[series, ctrl] = compute_contrast(sc, SMALL, store=cache)
    return out


def test_contrast_never_rises_for_a_brighter_guide_star(small_maps):
    for ctrl in ("integrator", "predictive"):
        dh = small_maps["C", ctrl].dark_hole_mean
        # magnitudes increase along the axis: contrast must not decrease with magnitude
        assert np.all(np.diff(dh) >= -1e-3 * dh[:-1]), ctrl
    assert small_maps["C", "predictive"].dark_hole_mean[0] <= \
        small_maps["C", "integrator"].dark_hole_mean[0] * (1 + 1e-3)
    # the AO gains something on C with a bright star and nothing is worse than open loop
    assert small_maps["C", "predictive"].dark_hole_mean[0] < \
        0.5 * small_maps["C", "open"].dark_hole_mean[0]
    assert np.all(small_maps["C", "integrator"].dark_hole_mean
                  <= small_maps["C", "open"].dark_hole_mean * (1 + 1e-9))


def test_series_A_is_dominated_by_the_static_floor(small_maps):
    cmap = small_maps["A", "open"]
    dynamic = cmap.dark_hole_mean[0] - cmap.static_dark_hole_mean
    assert 0 < dynamic < 0.2 * cmap.static_dark_hole_mean


def test_fits_and_array_round_trips(small_maps, tmp_path):
    cmap = small_maps["C", "predictive"]
    back = from_fits(to_fits(cmap, tmp_path / "c.fits"))
    np.testing.assert_array_equal(back.raw_contrast, cmap.raw_contrast)
    np.testing.assert_array_equal(back.dark_hole_mean, cmap.dark_hole_mean)
    again = map_from_arrays(map_to_arrays(cmap))
    np.testing.assert_array_equal(again.raw_contrast, cmap.raw_contrast)
    assert again.metadata["scenario"]["controller"] == "predictive"
    # issue 10: the coronagraph's photometry travels with the map, with units
    assert cmap.has_photometry
    # (default design: peak 0.22 per (lambda0/D)^2, open area 155.3 m^2 = 120 hexagons)
    assert 0.15 < cmap.peak_per_lod2 < 0.3 and 155 < cmap.collecting_area_m2 < 155.5
    # the band is the one of the design that made the map (20 % default since issue 13)
    assert cmap.bandwidth_fraction == pytest.approx(Config().coronagraph.bandwidth_fraction)
    assert cmap.pupil_id
    for m in (back, again):
        np.testing.assert_array_equal(m.sky_throughput, cmap.sky_throughput)
        for name in ("peak_per_lod2", "bandwidth_fraction", "collecting_area_m2",
                     "pupil_id"):
            assert getattr(m, name) == getattr(cmap, name), name
    from astropy.io import fits
    with fits.open(tmp_path / "c.fits") as hdul:
        h = hdul[0].header
        assert h["BANDWID"] == pytest.approx(cmap.bandwidth_fraction * cmap.wavelength_m)
        assert "[m^2]" in h.comments["COLLAREA"]
        assert hdul["SEPARATION"].columns["sky_throughput"].unit in (None, "")


def test_dask_local_cluster_sweep_gives_the_serial_numbers(tmp_path, shared_cache):
    distributed = pytest.importorskip("distributed")
    tasks = [SweepTask(ContrastScenario("B", c, n_pix=16, magnitudes=(0.0, 6.0)), SMALL,
                       str(shared_cache)) for c in ("open", "integrator")]
    serial = run_sweep(tasks, scenario_sweep_compute, tmp_path / "serial", progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = run_sweep(tasks, scenario_sweep_compute, tmp_path / "dask", scheduler=client,
                         progress=False)
    for t in tasks:
        assert serial[t]["raw_contrast"].tobytes() == dask[t]["raw_contrast"].tobytes()


def test_contrast_cli_writes_maps_profiles_and_figure(tmp_path, capsys, shared_cache):
    out = tmp_path / "c"
    rc = main(["contrast", "--series", "A,B", "--controller", "open,integrator",
               "--npix", "16", "--mags", "-4:11:5", "--out", str(out),
               "--cache", str(shared_cache),
               "--set", "series.n_frames=1600", "--set", "series.n_pixels=128",
               "--set", "series.n_modes=24"])
    assert rc == 0
    fits_files = sorted(out.glob("contrast_*.fits"))
    assert len(fits_files) == 4
    assert from_fits(fits_files[0]).magnitudes.tolist() == [-4.0, 1.0, 6.0, 11.0]
    assert (out / "profiles.ecsv").stat().st_size > 1000
    assert (out / "fig10_contrast_vs_magnitude.png").stat().st_size > 1000
    assert "dark-hole mean contrast" in capsys.readouterr().out
    # a rerun finds every scenario done
    assert main(["contrast", "--series", "A,B", "--controller", "open,integrator",
                 "--npix", "16", "--mags", "-4:11:5", "--out", str(out),
                 "--cache", str(shared_cache),
                 "--set", "series.n_frames=1600", "--set", "series.n_pixels=128",
                 "--set", "series.n_modes=24"]) == 0


def test_bad_scenarios_are_refused():
    with pytest.raises(InputError, match="controller"):
        ContrastScenario("B", "pid")
    with pytest.raises(InputError, match="rates_hz"):
        ContrastScenario("B", "integrator", rates_hz=(0.0,))


def test_yield_input_package_export(small_maps, tmp_path, shared_cache):
    from astropy.io import fits

    from yieldao.pipeline.scenario import write_scenario_yip
    sc = ContrastScenario("C", "predictive", n_pix=16, magnitudes=MAGS)
    cmap = small_maps["C", "predictive"]
    with pytest.raises(InputError, match="grid"):
        write_scenario_yip(sc, cmap, 0.3, tmp_path / "x", SMALL)
    yip = write_scenario_yip(sc, cmap, 5.0, tmp_path / "yip", SMALL,
                             store=shared_cache)
    star = fits.getdata(yip / "stellar_intens.fits")
    psf = fits.getdata(yip / "offax_psf.fits")
    offsets = fits.getdata(yip / "offax_psf_offset_list.fits")
    sky = fits.getdata(yip / "sky_trans.fits")
    hdr = fits.getheader(yip / "stellar_intens.fits")
    assert {"PIXSCALE", "LAMBDA", "D"} <= set(hdr)
    assert hdr["D"] == pytest.approx(15.0) and hdr["LAMBDA"] == pytest.approx(0.55)
    from yieldao.contrast.export import DEFAULT_STELLAR_DIAMETERS_LOD
    diams = fits.getdata(yip / "stellar_intens_diam_list.fits")
    assert star.shape[0] == diams.size == len(DEFAULT_STELLAR_DIAMETERS_LOD)
    assert psf.shape[0] == offsets.shape[0]
    # far from the mask the off-axis PSF is the unocculted one: its peak, in the same unit
    # as the stellar map, converts the stellar map back to normalised intensity
    far = psf[np.argmin(np.abs(offsets[:, 0] - 8.0))]
    pix = (np.arange(star.shape[-1]) - hdr["XCENTER"]) * hdr["PIXSCALE"]
    r = np.hypot(pix[None, :], pix[:, None])
    in_dh = (r >= 3.5) & (r <= 12.0)
    i5 = int(np.argmin(np.abs(cmap.magnitudes - 5.0)))
    assert np.mean(star[0][in_dh] / far.max()) == pytest.approx(cmap.dark_hole_mean[i5],
                                                                rel=0.1)
    # the sky is the extended-source throughput of the map's own sensitivities (issue 26):
    # along +x, the Lyot-plane energy of a point source at each pixel's radius
    from yieldao.pipeline.scenario import scenario_sensitivity
    sens = scenario_sensitivity(sc, SMALL, store=shared_cache)
    c = sky.shape[0] // 2
    on_axis = pix[c:] <= sens.separation_lod[-1]
    expected = np.interp(pix[c:][on_axis], sens.separation_lod, sens.sky_throughput)
    # the radii rebuilt from the header (PIXSCALE, XCENTER), not the model's own grid:
    # other products of the same numbers (equal here); house floor 1e-10
    np.testing.assert_allclose(sky[c, c:][on_axis], expected, rtol=1e-10)
    # low behind the occulting mask (there: the light of an on-axis source that the Lyot
    # stop passes, landing outside the exported grid), transmitting away from it
    assert sky[c, c] < 0.2 * sky.max()
    assert 0 < sky.max() <= 1
