"""Yield input packages read by a real external reader (yippy) -- issues 13 and 36."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from yieldao._fourier import centered_coords, fourier_matrix
from yieldao._raster import open_area
from yieldao.contrast.export import (PROVENANCE_FILE, disk_quadrature, offaxis_psfs,
                                     stellar_intensity_cube, write_yield_input_package,
                                     yip_model)
from yieldao.contrast.yip import (band_limited_samples, offaxis_core_throughput,
                                  unocculted_peak_per_lod2)
from yieldao.coronagraph.aplc import make_aplc
from yieldao.coronagraph.apodizer import default_apodizer
from yieldao.coronagraph.design_default import luvoir_pupil_transmission
from yieldao.coronagraph.throughput import (core_throughput, offaxis_photometry,
                                            unocculted_peak_per_lod2 as model_peak_per_lod2)
from yieldao.defaults import CoronagraphParams
from yieldao.errors import InputError

PARAMS = dataclasses.replace(CoronagraphParams(), image_half_width_lod=9.0, n_wavelengths=3)


@pytest.fixture(scope="module")
def model64():
    pupil = luvoir_pupil_transmission(64)
    return make_aplc(pupil, default_apodizer(64), PARAMS)


#: Separations of the sky-throughput curve given to the export [lambda0/D] (the
#: sensitivities' default step; beyond the YIP grid's corner, 9 sqrt(2) = 12.7).
SKY_SEPARATIONS_LOD = np.arange(0.0, 13.01, 0.25)


@pytest.fixture(scope="module")
def sky_curve(model64):
    """(separation_lod, sky throughput) of model64, computed here (Parseval)."""
    _, _, sky = offaxis_photometry(model64, SKY_SEPARATIONS_LOD)
    return SKY_SEPARATIONS_LOD, sky


@pytest.fixture(scope="module")
def yip(model64, sky_curve, tmp_path_factory):
    rng = np.random.default_rng(3)
    modes = rng.standard_normal((2, 64, 64)) * (model64.pupil_transmission > 0)
    return write_yield_input_package(tmp_path_factory.mktemp("yip") / "pkg", model64,
                                     sky_throughput=sky_curve,
                                     modes=modes, variances_m2=np.array([4e-24, 1e-24]),
                                     offsets_lod=np.arange(0.0, 9.01, 0.5),
                                     stellar_diameters_lod=(0.0, 0.1, 0.3, 1.0))


def _psfs(path):
    from astropy.io import fits
    psf = fits.getdata(path / "offax_psf.fits").astype(float)
    off = fits.getdata(path / "offax_psf_offset_list.fits").astype(float)
    return psf, off, float(fits.getheader(path / "offax_psf.fits")["PIXSCALE"])


def _yippy_throughput(path, seps):
    """yippy's core throughput (its default 0.7 lambda/D aperture) of a package."""
    import yippy
    from lod_unit import lod
    return np.asarray(yippy.Coronagraph(path).throughput(np.asarray(seps) * lod), float)


def test_band_limited_samples_interpolate_a_band_limited_image_exactly():
    # a periodic image below its Nyquist frequency is its own trigonometric interpolant:
    # exact at any point, to the rounding of an M^2-term sum (M^2 eps, 1e-12 here)
    m = 24
    y, x = np.mgrid[:m, :m]
    f = lambda xx, yy: (2.0 + np.cos(2 * np.pi * 5 * xx / m)         # noqa: E731
                        * np.sin(2 * np.pi * (3 * yy + 2 * xx) / m))
    xs, ys = np.array([0.0, 3.25, 10.5, 23.0]), np.array([1.0, 7.75, 12.5])
    got = band_limited_samples(f(x, y), xs, ys)
    np.testing.assert_allclose(got, f(xs[None, :], ys[:, None]), rtol=0, atol=1e-12)


def test_yippy_reads_the_exports_throughput_curve_without_sampling_loss(model64, sky_curve,
                                                                        tmp_path,
                                                                        monkeypatch):
    # issue 36: yippy interpolates the core throughput linearly between the off-axis
    # offsets; with the old 0.5 lambda/D steps its curve was 7 % off its own values at
    # 3.7 lambda/D, where the throughput bends (0.025 to 0.21 from 3.5 to 5). The
    # reference is yippy's photometry at each separation itself: a package whose offsets
    # are those separations (its values at its own nodes do not depend on the others)
    monkeypatch.chdir(tmp_path)        # yippy's logger opens ./debug.log at import
    pytest.importorskip("yippy")
    seps = np.round(np.arange(3.5, 5.001, 0.05), 3)
    kw = dict(sky_throughput=sky_curve, stellar_diameters_lod=(0.0, 0.1))
    default = write_yield_input_package(tmp_path / "default", model64, **kw)
    nodes = write_yield_input_package(tmp_path / "nodes", model64, offsets_lod=seps, **kw)
    got, ref = _yippy_throughput(default, seps), _yippy_throughput(nodes, seps)
    # the default's steps, 0.1 lambda/D from 3 to 6: <= h^2 max|T''| / (8 T) = 1.4 %
    np.testing.assert_allclose(got, ref, rtol=0.02)


def test_yippy_centres_its_aperture_on_the_psf_peak_so_it_reads_more_near_the_mask(
        model64, yip, monkeypatch):
    """What remains between yippy's core throughput and the map's near the inner edge
    (issue 36) is not the export: yippy centres its 0.7 lambda/D aperture on the PSF's
    peak, the map's photometry on the source's position, and the mask pushes the peak
    outwards. At the package's nodes (3.5 ... 5, sampling-free) yippy / ours is the
    peak-centred photometry of the same model over ours, computed here."""
    monkeypatch.chdir(yip)
    pytest.importorskip("yippy")
    seps = np.array([3.5, 4.0, 4.5, 5.0])
    ours, _ = core_throughput(model64, seps)
    n, samp = model64.n_pixels, 16.0
    x = centered_coords(n, 1.0 / n)
    v = centered_coords(2 * int(2.5 * samp), 1.0 / samp)          # +-2.5 lambda/D, fine
    ratio = model64.band_center_m / model64.wavelengths_m
    peak_centred = []
    for s in seps:
        tilt = np.exp(2j * np.pi * s * ratio[:, None, None] * x[None, None, :])
        lyot = model64.lyot_plane((model64.entrance[None] * tilt)[None])[0]
        img = np.stack([fourier_matrix(v * r, x, 1 / n) @ lyot[k]
                        @ fourier_matrix((v + s) * r, x, 1 / n).T for k, r in enumerate(ratio)])
        e = (np.abs(img) ** 2 * (ratio[:, None, None] / samp) ** 2).mean(0)
        e /= open_area(model64.pupil_transmission)
        iy, ix = np.unravel_index(e.argmax(), e.shape)
        peak_centred.append(e[np.hypot(v[None, :] - v[ix], v[:, None] - v[iy]) <= 0.7].sum())
    expected = np.array(peak_centred) / ours          # 1.56, 1.15, 1.03, 1.01
    theirs = _yippy_throughput(yip, seps) / ours      # 1.54, 1.14, 1.02, 1.00
    assert expected[0] > 1.4 and theirs[0] > 1.4
    # two discretisations of a peak-centred disk (ours: 1/16 lambda/D pixels, the peak on
    # that grid; yippy: 1/6 lambda/D, its own peak pixel): measured within 1.2 %
    np.testing.assert_allclose(theirs, expected, rtol=0.02)


def test_the_package_records_its_normalisation_and_a_reader_finds_it_in_the_psfs(yip,
                                                                                 model64):
    import json
    record = json.loads((yip / PROVENANCE_FILE).read_text())
    truth = model_peak_per_lod2(model64)
    # the same terms, associated differently (per wavelength x pixel area, then / area^2)
    assert record["unocculted_peak_per_lod2"] == pytest.approx(truth, rel=1e-10)
    psf, off, pix = _psfs(yip)
    # the PSFs read at their sources (half of them between pixels: 0.5 lambda/D = 1.5 px)
    # give the unocculted peak to the mask's Babinet term far from it (measured +2.5e-3
    # on the package's default grid); the brightest pixel of the farthest PSF did not
    got = unocculted_peak_per_lod2(psf, off, pix)
    assert got == pytest.approx(truth, rel=5e-3)
    assert psf[-1].max() / pix ** 2 < 0.9 * truth     # 9 lambda/D: at the frame's edge
    # and the core photometry read from the PSFs is the model's own (same definition)
    sep, thr = offaxis_core_throughput(psf, off, pix)
    keep = sep >= 3.0
    ours, _ = core_throughput(model64, sep[keep])
    # the band-limited interpolation of a 3 px / (lambda/D) image onto the 8 px local grid,
    # against the model's own local grid: measured 5e-5 (2e-3 at the frame's edge)
    np.testing.assert_allclose(thr[keep], ours, rtol=3e-3)
    assert sep[-1] == pytest.approx(8.0)              # 8.5 has its core at the edge


def test_yippy_loads_the_export_and_agrees_on_core_throughput(yip, model64, monkeypatch):
    monkeypatch.chdir(yip)             # yippy's logger opens ./debug.log at import
    yippy = pytest.importorskip("yippy")
    from astropy.io import fits
    from lod_unit import lod
    coro = yippy.Coronagraph(yip)
    seps = np.array([5.0, 6.5, 8.0])
    ours, _ = core_throughput(model64, seps, "aperture", 0.7)
    theirs = np.asarray(coro.throughput(seps * lod), float)
    # same PSFs, two photometry codes (ours: aperture on the geometric position, fine
    # local grid; yippy: aperture on the peak of the 3 px / (lambda/D) image, oversampled)
    np.testing.assert_allclose(theirs, ours, rtol=0.01)
    # the header units reach yippy as Quantities
    assert coro.header.lambda0.to_value("um") == pytest.approx(0.55)
    assert coro.header.diameter.to_value("m") == pytest.approx(15.0)
    # the stellar cube is interpolated over the diameters written; at a node it is exact
    cube = fits.getdata(yip / "stellar_intens.fits")
    np.testing.assert_allclose(coro.stellar_intens(0.3 * lod), cube[2], rtol=1e-6)


def test_yippy_reads_back_the_sky_throughput_of_the_contrast_map(yip, model64, monkeypatch):
    # issue 26: the sky transmission a YIP reader gets is the extended-source throughput
    # of the package's own contrast map (Lyot-plane energy, Parseval), not the sum of the
    # off-axis PSFs over this +-9 lambda/D grid (0.82 / 0.75 / 0.32 of it at 5 / 8 / 10)
    monkeypatch.chdir(yip)             # yippy's logger opens ./debug.log at import
    yippy = pytest.importorskip("yippy")
    from astropy.io import fits
    from lod_unit import lod
    coro = yippy.Coronagraph(yip)
    seps = np.array([5.0, 8.0, 10.0])
    _, _, ours = offaxis_photometry(model64, seps)
    # the map yippy holds, at pixels exactly 5, 8 and 10 lambda/D from the star (15 and 24
    # px along +x, (18, 24) px on the diagonal): nodes of the curve, so equal to rounding
    sky = np.asarray(coro.sky_trans(), float)
    m = sky.shape[0]
    pix = (np.arange(m) - m // 2) * fits.getheader(yip / "sky_trans.fits")["PIXSCALE"]
    r = np.hypot(pix[None, :], pix[:, None])
    at = [np.unravel_index(np.argmin(np.abs(r - s)), r.shape) for s in seps]
    np.testing.assert_allclose([r[i] for i in at], seps, rtol=1e-9)
    np.testing.assert_allclose([sky[i] for i in at], ours, rtol=1e-9)
    # the curve EXOSIMS and pyEDITH read: yippy's radial mean of the map (0.46 lambda/D
    # bins about the geometric centre, half a pixel off the star) through a spline.
    # Measured against ours: -1.2 % at 5 lambda/D (the bins average the curve where it
    # still bends, near the 4 lambda/D mask edge), < 1e-4 at 8 and 10; hence 2 %, far
    # below the 18-68 % the grid-truncated PSF sum lost
    theirs = np.asarray(coro.occulter_transmission(seps * lod), float)
    np.testing.assert_allclose(theirs, ours, rtol=0.02)
    np.testing.assert_allclose(theirs[1:], ours[1:], rtol=1e-3)


def test_sky_throughput_is_required_and_checked(model64, sky_curve, tmp_path):
    sep, sky = sky_curve
    out = tmp_path / "pkg"
    with pytest.raises(InputError, match="sky_throughput is required"):
        write_yield_input_package(out, model64)
    with pytest.raises(InputError, match="sky_throughput must be"):
        write_yield_input_package(out, model64, sky_throughput=sky)
    with pytest.raises(InputError, match="same length"):
        write_yield_input_package(out, model64, sky_throughput=(sep, sky[:-1]))
    with pytest.raises(InputError, match="increase strictly"):
        write_yield_input_package(out, model64, sky_throughput=(sep[::-1], sky))
    with pytest.raises(InputError, match="start at 0"):
        write_yield_input_package(out, model64, sky_throughput=(sep + 1.0, sky))
    with pytest.raises(InputError, match=r"outside the allowed range \[0, 1\]"):
        write_yield_input_package(out, model64, sky_throughput=(sep, sky * 3.0))
    with pytest.raises(InputError, match="non-finite"):
        write_yield_input_package(out, model64, sky_throughput=(sep, np.where(sep > 5, np.nan,
                                                                             sky)))
    assert not out.exists()            # checked before anything is computed or written


def test_export_grid_puts_the_star_on_pixel_m_over_2(yip, model64):
    from astropy.io import fits
    hdr = fits.getheader(yip / "stellar_intens.fits")
    psf = fits.getdata(yip / "offax_psf.fits")
    m = psf.shape[-1]
    assert hdr["XCENTER"] == hdr["YCENTER"] == m // 2          # yippy's PSF centre
    # the off-axis PSF at 6 lambda/D peaks 6 lambda/D right of that pixel
    offsets = fits.getdata(yip / "offax_psf_offset_list.fits")[:, 0]
    img = psf[np.argmin(np.abs(offsets - 6.0))]
    iy, ix = np.unravel_index(np.argmax(img), img.shape)
    assert iy == m // 2 and (ix - m // 2) * hdr["PIXSCALE"] == pytest.approx(6.0, abs=0.2)


def test_offaxis_psf_energy_balance(model64):
    # far from the mask, on a grid wide enough to hold the halo, the PSF carries the
    # energy transmitted by pupil x apodizer x Lyot stop (Parseval), as a fraction of the
    # energy entering the pupil, its open area sum(P): an independent check of the
    # energy-per-pixel unit
    wide = make_aplc(model64.pupil_transmission, model64.apodizer,
                     dataclasses.replace(PARAMS, image_half_width_lod=30.0),
                     wavelengths_m=[550e-9])
    img = offaxis_psfs(yip_model(wide), [6.0])[0]
    integrated = np.sum((wide.entrance * wide.lyot) ** 2) / np.sum(wide.pupil_transmission)
    assert 0.95 * integrated < img.sum() <= 1.001 * integrated


def test_finite_star_leakage_grows_as_diameter_squared(model64):
    ym = yip_model(model64)
    d = np.array([0.0, 0.05, 0.1, 1.0])
    cube = stellar_intensity_cube(ym, d)
    u = ym.image_lod
    r = np.hypot(u[None, :], u[:, None])
    dh = (r >= 3.5) & (r <= 8.0)
    excess = cube[1:, dh].mean(axis=1) - cube[0, dh].mean()
    # the disk is symmetric, so the first-order term cancels and the change is second
    # order in theta (|dE_tt|^2 + Re(E0* d2E), either sign): doubling theta -> x 4
    assert excess[1] / excess[0] == pytest.approx(4.0, rel=0.05)
    # and a 1 lambda/D star leaks more than a point star, by far more than a 0.1 lambda/D one
    assert excess[2] > 10 * abs(excess[1])


def test_disk_average_matches_monte_carlo(model64):
    ym = yip_model(model64)
    cube = stellar_intensity_cube(ym, [0.0, 1.0])
    u = ym.image_lod
    r = np.hypot(u[None, :], u[:, None])
    ring = (r >= 3.5) & (r <= 5.0)
    # independent estimate: uniform random points on the disk, same propagation
    rng = np.random.default_rng(7)
    n = 96
    rad = 0.5 * np.sqrt(rng.uniform(size=n))
    phi = rng.uniform(0, 2 * np.pi, n)
    pts = np.column_stack([rad * np.cos(phi), rad * np.sin(phi)])
    mc = np.stack([offaxis_psfs_xy(ym, p) for p in pts])
    est, err = mc[:, ring].mean(), mc[:, ring].mean(axis=1).std() / np.sqrt(n)
    assert abs(cube[1, ring].mean() - est) < 4 * err + 1e-3 * est


def offaxis_psfs_xy(model, xy):
    from yieldao.contrast.export import _source_images
    return _source_images(model, np.asarray(xy, float)[None]).mean(axis=1)[0]


def test_disk_quadrature_weights_and_moments():
    pts, w = disk_quadrature(2.0)
    assert w.sum() == pytest.approx(1.0)
    r2 = (pts ** 2).sum(axis=1)
    assert w @ r2 == pytest.approx(0.5)                 # <r^2> over a unit disk = R^2 / 2
    assert w @ r2 ** 2 == pytest.approx(1.0 / 3.0)      # <r^4> = R^4 / 3
    assert np.allclose(w @ pts, 0.0)


def test_bad_stellar_diameters_are_refused(model64):
    with pytest.raises(InputError, match="at least|>= 2|start at 0"):
        stellar_intensity_cube(model64, [0.0])
    with pytest.raises(InputError, match="start at 0"):
        stellar_intensity_cube(model64, [0.1, 0.2])
    with pytest.raises(InputError, match="stellar diameter"):
        disk_quadrature(-1.0)
    with pytest.raises(InputError):
        offaxis_psfs(model64, [-1.0])
