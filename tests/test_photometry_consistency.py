"""Issue 10: the yield photometry belongs to the coronagraph that produced the contrast map.

(a) contrast consistency by propagation through the package's own APLC model: a planet of
    flux ratio eps = C well outside the IWA has a PSF peak equal to the stellar leakage
    intensity at raw contrast C; leakage counts in the aperture are C x peak x area;
(b) sky counts of a uniform source (an incoherent sum of propagated point sources) equal
    surface brightness x area x extended-source throughput;
(c) completeness vs time of 3 stars against an independent Monte Carlo written here
    (3-D orbits with isotropic normals);
(d) the ETC the completeness uses is the public ``exposure_time_s``.
"""
import dataclasses

import numpy as np
import pytest

from yieldao._fourier import centered_coords, fourier_matrix
from yieldao.coronagraph.aplc import make_aplc
from yieldao.coronagraph.apodizer import default_apodizer
from yieldao.coronagraph.throughput import (offaxis_photometry, pupil_collecting_area_m2,
                                            unocculted_peak_per_lod2)
from yieldao.defaults import (ARCSEC_PER_RAD, AU_M, EARTH_RADIUS_M, PARSEC_M,
                              CoronagraphParams, YieldParams)
from yieldao.errors import InputError
from yieldao.wavefront import make_luvoir_a_pupil
from yieldao.yields.completeness import (_BandTerms, _times, completeness_curves,
                                         contrast_profiles, field_of_view_arcsec,
                                         planet_photometry, planet_times_s, time_grid_s)
from yieldao.yields.examples import example_contrast_map
from yieldao.yields.photometry import (characterisation_band, count_rate_terms, detection_band,
                                       exozodi_factor, exposure_time_s, photon_color_factor,
                                       star_photon_flux)
from yieldao.yields.population import draw_eec_population
from yields_helpers import assert_times_match, small_catalog


def count_rates(**kw):
    """(planet, background, noise floor) count rates of :func:`count_rate_terms`."""
    r = count_rate_terms(**kw)
    return r.planet, r.background, r.noise_floor


def _disk(coords, radius, supersampling):
    """Supersampled disk on the grid ``coords`` (the test's own, independent of
    yieldao._raster's exact areas)."""
    pitch = coords[1] - coords[0]
    sub = (np.arange(supersampling) - (supersampling - 1) / 2.0) * pitch / supersampling
    c = (coords[:, None] + sub[None, :]).ravel()
    inside = (np.hypot(c[None, :], c[:, None]) <= radius).astype(float)
    n = coords.size
    return inside.reshape(n, supersampling, n, supersampling).mean(axis=(1, 3))


@pytest.fixture(scope="module")
def model():
    pupil = make_luvoir_a_pupil(64)
    return make_aplc(pupil.transmission, default_apodizer(64), CoronagraphParams(),
                     diameter_m=pupil.diameter_m), pupil


def _local_image(model, src_xy, centre_xy, half=1.0, q=8.0):
    """Band-mean intensity per (lambda0/D)^2 over the entering energy, on a local grid of
    pitch 1/q lambda0/D centred on ``centre_xy``, for point sources at ``src_xy`` (S, 2)."""
    n = model.n_pixels
    x = centered_coords(n, 1.0 / n)
    m = 2 * int(np.ceil(half * q))
    v = centered_coords(m, 1.0 / q)
    ratio = model.band_center_m / model.wavelengths_m
    # energy entering a binary aperture whose pixels hold their open fraction: its open
    # area (yieldao._raster.open_area), not the Parseval sum of the grey amplitudes
    e_in = np.sum(model.pupil_transmission) / n ** 2
    src = np.atleast_2d(src_xy)
    out = np.zeros((src.shape[0], m, m))
    tilt_x = np.exp(2j * np.pi * src[:, 0, None, None] * ratio[None, :, None]
                    * x[None, None, :])                               # (S, K, N)
    tilt_y = np.exp(2j * np.pi * src[:, 1, None, None] * ratio[None, :, None]
                    * x[None, None, :])
    field = model.entrance[None, None] * tilt_y[..., :, None] * tilt_x[..., None, :]
    lyot = model.lyot_plane(field)                                   # (S, K, N, N)
    for k, r in enumerate(ratio):
        ay = fourier_matrix((v + centre_xy[1]) * r, x, 1.0 / n)
        ax = fourier_matrix((v + centre_xy[0]) * r, x, 1.0 / n)
        img = np.einsum("my,syx,px->smp", ay, lyot[:, k], ax, optimize=True)
        out += np.abs(img) ** 2 * r ** 2 / e_in       # per (lambda0/D)^2
    return out / ratio.size, v


def test_planet_peak_equals_leakage_intensity_at_its_contrast(model):
    m, pupil = model
    s = 8.0                                    # well outside the 3.5 lambda/D IWA
    img, v = _local_image(m, [[s, 0.0]], (s, 0.0), half=0.5, q=16.0)
    peak_planet = img[0].max()                 # planet of eps = 1: peak per (l/D)^2
    peak_u = unocculted_peak_per_lod2(m)
    # leakage intensity at raw contrast C is C x peak_u; planet of eps = C peaks at C x this
    assert peak_planet == pytest.approx(peak_u, rel=0.05)
    # the bare-telescope peak A / D^2 the old photometry used is ~3x larger (0.69 against
    # 0.22 for the default design): not this
    assert pupil_collecting_area_m2(pupil.transmission, 15.0) / 15.0 ** 2 > 2.5 * peak_u
    # in the package's normalised units (each wavelength over its unocculted peak) the
    # planet's peak is its flux ratio: the definition of raw contrast
    ratio = m.band_center_m / m.wavelengths_m
    e_in = np.sum(m.pupil_transmission) / m.n_pixels ** 2
    norm = peak_planet / np.mean(m.peak_amplitude ** 2 * ratio ** 2 / e_in)
    assert norm == pytest.approx(1.0, rel=0.05)


def test_leakage_counts_are_contrast_times_peak_times_area(model):
    m, _ = model
    p = YieldParams()
    thr, area, sky = offaxis_photometry(m, [6.0, 9.0])
    peak = unocculted_peak_per_lod2(m)
    band = detection_band(p, 0.10)
    a_m2 = 152.0
    kw = dict(star_flux=np.array([2e7, 2e7]), flux_ratio=np.zeros(2), core_throughput=thr,
              core_area_lod2=area, sky_throughput=sky, peak_per_lod2=peak,
              collecting_area_m2=a_m2, exozodi_factor=np.zeros(2), zodi_color=1.0,
              floor_fraction=0.0, band=band, p=p)
    c = 3e-10
    b1 = count_rate_terms(raw_contrast=c, **kw).background
    b0 = count_rate_terms(raw_contrast=0.0, **kw).background
    k = a_m2 * band.bandwidth_m * 1e9 * p.optics_throughput * p.quantum_efficiency
    # products in another order; the leakage is 99.9 % of b1 here, so the difference b1 - b0
    # cancels nothing: a few eps; house floor 1e-10
    np.testing.assert_allclose(b1 - b0, 2e7 * k * c * peak * area, rtol=1e-10)
    # not core throughput: the ratio to the planet-style C x T_core counts is far from 1
    assert np.all(np.abs((b1 - b0) / (2e7 * k * c * thr) - 1) > 0.3)
    # planet of eps = C: counts in the core over the leakage counts = T_core / (peak area)
    cp = count_rate_terms(raw_contrast=0.0, **{**kw, "flux_ratio": np.full(2, c)}).planet
    np.testing.assert_allclose(cp / (b1 - b0), thr / (peak * area), rtol=1e-10)
    img, v = _local_image(m, [[9.0, 0.0]], (9.0, 0.0), half=1.0, q=8.0)
    disk = _disk(v, 0.7, 8)
    assert (img[0] * disk).sum() / 8.0 ** 2 == pytest.approx(thr[1], rel=0.03)


def test_sky_counts_of_a_uniform_source(model):
    """A uniform source is an incoherent sum of point sources: the counts it gives in the
    aperture at r0 equal Omega x T_sky(r0) (T_sky = all the light of a source at r0 that
    reaches the detector). Checked in two propagated steps: (1) reciprocity -- the sum over
    sources within R of their light in the aperture equals Omega x the light of one source
    within R of it; (2) Parseval -- one source's image over the whole alias-free field
    (+-N/2 lambda/D) holds T_sky."""
    m, _ = model
    r0, radius, step = 8.0, 3.0, 0.3
    g = np.arange(-radius, radius + step / 2, step)
    gx, gy = np.meshgrid(g, g)
    sel = np.hypot(gx, gy) <= radius
    src = np.stack([gx[sel] + r0, gy[sel]], axis=1)
    total = 0.0
    for i in range(0, src.shape[0], 48):
        img, v = _local_image(m, src[i:i + 48], (r0, 0.0), half=1.0, q=8.0)
        disk = _disk(v, 0.7, 8)
        total += float((img * disk).sum()) / 8.0 ** 2
    # uniform source of unit surface brightness per (lambda0/D)^2: density 1 / step^2
    counts = total * step ** 2
    _, area, sky = offaxis_photometry(m, [r0])
    one, w = _local_image(m, [[r0, 0.0]], (r0, 0.0), half=radius + 1, q=4.0)
    within = float((one[0] * _disk(w, radius, 4)).sum()) / 4.0 ** 2
    assert counts == pytest.approx(area[0] * within, rel=0.05)           # (1)
    whole, _ = _local_image(m, [[r0, 0.0]], (0.0, 0.0), half=m.n_pixels / 2, q=2.0)
    assert whole[0].sum() / 2.0 ** 2 == pytest.approx(sky[0], rel=0.02)   # (2)
    # the old convention T_core / 0.68 is far off for this apodized PSF
    thr, _, _ = offaxis_photometry(m, [r0])
    assert abs(thr[0] / 0.68 / sky[0] - 1) > 0.3
    # count_rates turns it into B x Omega x A x T_sky (zodi term only)
    p = dataclasses.replace(YieldParams(), dark_current_e_pix_s=0.0, cic_e_pix_frame=0.0)
    band = detection_band(p, 0.10)
    kw = dict(star_flux=np.zeros(1), flux_ratio=np.zeros(1), raw_contrast=0.0,
              core_throughput=thr, core_area_lod2=area, sky_throughput=sky,
              peak_per_lod2=0.08, collecting_area_m2=150.0, exozodi_factor=np.zeros(1),
              zodi_color=1.0, floor_fraction=0.0, band=band, p=p)
    _, cb, _ = count_rates(**kw)
    b = p.vega_photon_flux_ph_m2_s_nm * 10 ** (-0.4 * p.zodi_mag_arcsec2)
    omega = area[0] * band.lod_arcsec(p.telescope_diameter_m) ** 2
    expect = b * omega * 150.0 * sky[0] * band.bandwidth_m * 1e9 * p.optics_throughput \
        * p.quantum_efficiency
    assert cb[0] == pytest.approx(expect, rel=1e-10)   # products reordered: house floor


# ----------------------------------------------------------------- (c) independent MC
def _mc_completeness(cat, cmap, p, tg, n, seed):
    """Completeness vs exposure from 3-D circular orbits with isotropic normals."""
    rng = np.random.default_rng(seed)
    band = detection_band(p, cmap.bandwidth_fraction)
    lod = band.wavelength_m / p.telescope_diameter_m * ARCSEC_PER_RAD
    out = []
    for s in range(len(cat)):
        lum = cat.lbol_lsun[s]
        a_ee = np.exp(rng.uniform(np.log(p.hz_inner_au), np.log(p.hz_outer_au), n))
        rad = np.exp(rng.uniform(np.log(p.radius_min_coeff_rearth / np.sqrt(a_ee)),
                                 np.log(p.radius_max_rearth)))
        a = a_ee * np.sqrt(lum)
        nrm = rng.standard_normal((n, 3))
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)       # isotropic normals
        u = np.cross(nrm, [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        w = np.cross(nrm, u)
        th = rng.uniform(0, 2 * np.pi, n)
        pos = a[:, None] * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * w)  # AU
        sep = np.hypot(pos[:, 0], pos[:, 1]) * AU_M / (cat.distance_pc[s] * PARSEC_M) \
            * ARCSEC_PER_RAD
        beta = np.arccos(np.clip(-pos[:, 2] / a, -1, 1))       # observer along +z
        phi = (np.sin(beta) + (np.pi - beta) * np.cos(beta)) / np.pi
        eps = p.geometric_albedo * phi * (rad * EARTH_RADIUS_M / (a * AU_M)) ** 2
        x = sep / lod
        g = cmap.separation_lod
        xc = np.clip(x, g[0], g[-1])
        c = np.exp(np.interp(xc, g, np.log(cmap.static_contrast)))
        cr_p, cr_b, cr_nf = count_rates(
            star_flux=star_photon_flux(cat.v_mag[s:s + 1], cat.teff_k[s:s + 1],
                                       band.wavelength_m, p),
            flux_ratio=eps, raw_contrast=c,
            core_throughput=np.interp(xc, g, cmap.core_throughput),
            core_area_lod2=np.interp(xc, g, cmap.core_area_lod2),
            sky_throughput=np.interp(xc, g, cmap.sky_throughput),
            peak_per_lod2=cmap.peak_per_lod2, collecting_area_m2=cmap.collecting_area_m2,
            exozodi_factor=exozodi_factor(cat.abs_v_mag[s], a, photon_color_factor(
                band.wavelength_m, cat.teff_k[s]), p),
            zodi_color=float(photon_color_factor(band.wavelength_m, p.sun_teff_k)),
            floor_fraction=0.1, band=band, p=p)
        t = exposure_time_s(cr_p, cr_b, cr_nf, p.detection_snr)
        t = np.where((x >= p.iwa_lod) & (x <= p.owa_lod), t, np.inf)
        out.append((t[:, None] <= tg[None, :]).mean(axis=0))
    return np.array(out)


def test_completeness_against_independent_monte_carlo():
    # HZ of each star inside the 3.5-12 lambda/D (26-90 mas) field
    cat = small_catalog(distance_pc=(14.0, 18.0, 25.0), lbol=(0.5, 1.0, 2.5),
                        teff=(4800.0, 5778.0, 6500.0), v_mag=(6.3, 6.1, 7.8))
    cmap = example_contrast_map()
    p = YieldParams(n_planets_per_star=6000, time_grid_points=24)
    phot = planet_photometry(cat, cmap, p)
    cc = completeness_curves(phot, contrast_profiles(cmap, 3, static=True, p=p), 0.1, p)
    tg = time_grid_s(p)
    n_mc = 20000
    mc = _mc_completeness(cat, cmap, p, tg, n_mc, seed=99)
    assert mc[:, -1].min() > 0.1                  # the test has something to compare
    sigma = np.sqrt(mc * (1 - mc) * (1 / n_mc + 1 / p.n_planets_per_star)) + 1e-3
    assert np.all(np.abs(cc.completeness - mc) < 4.5 * sigma), \
        np.max(np.abs(cc.completeness - mc) / sigma)
    # and it can fail: a 15 % completeness error would be caught
    assert np.max(np.abs(cc.completeness - 1.15 * mc) / sigma) > 4.5


# ----------------------------------------------------------------- (d) one ETC
def test_completeness_etc_is_the_public_etc_on_random_inputs():
    rng = np.random.default_rng(5)
    n, n_sep, n_prof = 4000, 12, 3
    terms = _BandTerms(cr_p=10 ** rng.uniform(-4, 0, n), b0=10 ** rng.uniform(-3, 0, n),
                       leak=10 ** rng.uniform(6, 9, n), nf=10 ** rng.uniform(7, 9, n),
                       usable=rng.uniform(size=n) < 0.9,
                       i0=rng.integers(0, n_sep - 1, n).astype(np.int32),
                       w=rng.uniform(size=n), snr=7.0)
    logc = np.log(10 ** rng.uniform(-11, -8, (n_prof, n_sep)))
    prof = rng.integers(0, n_prof, n)
    f = 0.3
    t = _times(terms, logc, prof, f)
    c = np.exp((1 - terms.w) * logc[prof, terms.i0] + terms.w * logc[prof, terms.i0 + 1])
    ref = exposure_time_s(terms.cr_p, terms.b0 + terms.leak * c, terms.nf * f * c, 7.0)
    ref = np.where(terms.usable, ref, np.inf)
    assert np.isinf(t).sum() > 100 and np.isfinite(t).sum() > 100
    # the kernel's exp against numpy's, amplified near the floor (yields_helpers)
    assert_times_match(t, ref, terms.cr_p, terms.nf * f * c, 7.0)


def test_planet_times_equal_public_etc_on_count_rates():
    cat = small_catalog(distance_pc=(5.0, 9.0))
    cmap = example_contrast_map()
    p = YieldParams(n_planets_per_star=500)
    phot = planet_photometry(cat, cmap, p)
    t_det, _ = planet_times_s(phot, contrast_profiles(cmap, 2, 3.0, p=p), 0.5)
    det = phot.detection
    c = np.exp((1 - det.w) * np.log(cmap.contrast_at(3.0, cmap.separation_lod))[det.i0]
               + det.w * np.log(cmap.contrast_at(3.0, cmap.separation_lod))[det.i0 + 1])
    ref = exposure_time_s(det.cr_p, det.b0 + det.leak * c, det.nf * 0.5 * c, 7.0)
    ref = np.where(det.usable, ref, np.inf)
    assert_times_match(t_det, ref, det.cr_p, det.nf * 0.5 * c, 7.0)


def test_band_terms_equal_count_rates_at_zero_and_unit_contrast():
    # the terms linear in C are computed from one evaluation of the six rates; they must
    # equal, bit for bit, the two evaluations of the public count_rates at C = 0 and 1
    cat = small_catalog(distance_pc=(5.0, 9.0))
    cmap = example_contrast_map()
    p = YieldParams(n_planets_per_star=300)
    phot = planet_photometry(cat, cmap, p)
    pop = draw_eec_population(cat, p, field_arcsec=field_of_view_arcsec(p),
                              n_epochs=p.detection_epochs)
    mp = phot.map_photometry
    for band, terms in ((detection_band(p, mp.bandwidth_fraction), phot.detection),
                        (characterisation_band(p), phot.characterisation)):
        s = pop.star_index
        sep_lod = pop.separation_arcsec / band.lod_arcsec(p.telescope_diameter_m)
        grid = cmap.separation_lod
        x = np.clip(sep_lod, grid[0], grid[-1])
        i1 = np.clip(np.searchsorted(grid, x), 1, grid.size - 1)
        w = (x - grid[i1 - 1]) / (grid[i1] - grid[i1 - 1])

        def at(arr):
            return (1 - w) * arr[i1 - 1] + w * arr[i1]
        kw = dict(star_flux=star_photon_flux(cat.v_mag, cat.teff_k, band.wavelength_m, p)[s],
                  flux_ratio=pop.flux_ratio, core_throughput=at(cmap.core_throughput),
                  core_area_lod2=at(cmap.core_area_lod2), sky_throughput=at(cmap.sky_throughput),
                  peak_per_lod2=mp.peak_per_lod2, collecting_area_m2=mp.collecting_area_m2,
                  exozodi_factor=exozodi_factor(cat.abs_v_mag, pop.semi_major_axis_au,
                                                photon_color_factor(band.wavelength_m,
                                                                    cat.teff_k), p, s),
                  zodi_color=float(photon_color_factor(band.wavelength_m, p.sun_teff_k)),
                  band=band, p=p)
        cr_p, b0, _ = count_rates(raw_contrast=0.0, floor_fraction=1.0, **kw)
        _, b1, nf = count_rates(raw_contrast=1.0, floor_fraction=1.0, **kw)
        np.testing.assert_array_equal(terms.cr_p, cr_p)
        np.testing.assert_array_equal(terms.b0, b0)
        np.testing.assert_array_equal(terms.leak, b1 - b0)
        np.testing.assert_array_equal(terms.nf, nf)


# ----------------------------------------------------------------- mismatch guard
def test_band_and_area_mismatch_is_an_error_unless_overridden():
    cat = small_catalog(distance_pc=(5.0,))
    cmap = example_contrast_map()            # 10 % band, 152.8 m^2
    with pytest.raises(InputError, match=r"bandwidth_fraction = 0.1 .*0.2"):
        planet_photometry(cat, cmap, YieldParams(n_planets_per_star=50,
                                                 detection_bandwidth_fraction=0.2))
    with pytest.raises(InputError, match=r"collecting_area_m2 = 152.8 .*135"):
        planet_photometry(cat, cmap, YieldParams(n_planets_per_star=50,
                                                 collecting_area_m2=135.0))
    with pytest.raises(InputError, match=r"diameter_m = 15 .*12"):
        planet_photometry(cat, cmap, YieldParams(n_planets_per_star=50,
                                                 telescope_diameter_m=12.0))
    ok = planet_photometry(cat, cmap, YieldParams(n_planets_per_star=50,
                                                  detection_bandwidth_fraction=0.2,
                                                  allow_map_mismatch=True))
    assert ok.map_photometry.bandwidth_fraction == 0.2
    bare = dataclasses.replace(cmap, peak_per_lod2=None)
    with pytest.raises(InputError, match="lacks peak_per_lod2"):
        planet_photometry(cat, bare, YieldParams(n_planets_per_star=50))
