"""Zernike-WFS photometry and noise (paper Table 2, app. ``sec:WFSphotonnoise``)."""
import numpy as np
import pytest

from yieldao.ao.wfs import (ideal_noise_propagation, modal_noise_psd, noise_propagation,
                            noise_ratio_to_ideal, photon_rate_ph_s, pixel_flux_ph_s,
                            pixel_noise_psd, pixel_snr, pupil_pixel_count,
                            zernike_interaction_matrix, zonal_pixel_sensitivity_m)
from yieldao.defaults import WFSParams
from yieldao.errors import InputError


def disk_modes(n=64, n_modes=5):
    """Orthonormal (mean Z_i Z_j = delta_ij) low- and mid-order modes on a disk."""
    x = (np.arange(n) - (n - 1) / 2) / (n / 2)
    X, Y = np.meshgrid(x, x)
    R = np.hypot(X, Y)
    mask = R <= 1
    raw = [X, Y, 2 * R ** 2 - 1, np.sin(2 * np.pi * 4 * X), np.cos(2 * np.pi * 4 * Y) * np.sin(2.5 * np.pi * X)]
    out = []
    for m in raw[:n_modes]:
        m = np.where(mask, m, 0.0)
        m = np.where(mask, m - m[mask].mean(), 0.0)
        for q in out:
            m = m - np.mean(m[mask] * q[mask]) * q
        out.append(m / np.sqrt(np.mean(m[mask] ** 2)))
    return np.array(out), mask


def test_vega_photon_rate_from_table2():
    # 1e8 ph/m2/s/nm x pi 7^2 m2 x 0.3 x 109 nm; the products in another order and
    # numpy's 10 ** (-0.4 V) (SIMD or libm: an ulp or two): a few eps; house floor 1e-10
    assert photon_rate_ph_s(0.0) == pytest.approx(1e8 * np.pi * 49 * 0.3 * 109, rel=1e-10)
    assert photon_rate_ph_s(5.0) == pytest.approx(photon_rate_ph_s(0.0) / 100, rel=1e-10)


def test_paper_zonal_sensitivity_statements():
    """App.: V = 0, 1 pm per pixel in ~1 s with 10 pixels, ~100 s with 64 pixels.
    The formulas give 1.08 pm in 1 s (10 px) and 48 s for 1 pm (64 px): the time ratio is
    fixed at (64/10)^2 = 41 by the pixel count, so the paper's 'almost 100 s' (read off its
    log-log Fig. 12) is a factor ~2 above; we test within a factor 2.5."""
    s10 = zonal_pixel_sensitivity_m(0.0, 10, 1.0)
    assert s10 == pytest.approx(1e-12, rel=0.15)
    t64 = (zonal_pixel_sensitivity_m(0.0, 64, 1.0) / 1e-12) ** 2   # sigma ~ t^-1/2
    assert 100 / 2.5 < t64 < 100
    # the pixel counts' ratio through sqrt and powers: a few eps; house floor 1e-10
    assert t64 / (s10 / 1e-12) ** 2 == pytest.approx((64 / 10) ** 2, rel=1e-10)


def test_read_noise_ratio_at_v11_128px_10ms():
    """Discussion: sigma_RON^2 / (F T) = 0.06 at V = 11, 128 pixels, 10 ms (we get 0.064)."""
    f = pixel_flux_ph_s(11.0, pupil_pixel_count(128))
    assert WFSParams().read_noise_e ** 2 / (f * 0.01) == pytest.approx(0.06, rel=0.1)


def test_pixel_noise_psd_integrates_to_inverse_snr_squared():
    T = 1e-3
    snr = pixel_snr(1e6, T, read_noise_e=1.0)
    assert snr == pytest.approx(1e3 / np.sqrt(1e3 + 1))
    f = np.linspace(0, 1 / (2 * T), 101)
    assert np.trapezoid(np.full_like(f, pixel_noise_psd(snr, T)), f) == pytest.approx(snr ** -2)


def test_ideal_sensor_beta_one_gives_one_over_nphotons_per_mode():
    """beta = 1, photon noise only: sigma^2 = 1/N_photons rad^2 per orthonormal mode."""
    wfs = WFSParams(read_noise_e=0.0, beta=1.0)
    T, mag, npx = 1e-3, 2.0, pupil_pixel_count(64)
    prop = ideal_noise_propagation(3, npx, wfs.beta)
    level = modal_noise_psd([mag], T, prop, npx, wfs=wfs)
    var_rad2 = level * (1 / (2 * T)) / (wfs.central_wavelength_m / (2 * np.pi)) ** 2
    n_ph = photon_rate_ph_s(mag, wfs=wfs) * T
    # the noise PSD level integrated back, in rad^2: a few roundings; house floor 1e-10
    np.testing.assert_allclose(var_rad2, 1 / n_ph, rtol=1e-10)
    # beta scales sigma linearly
    prop2 = ideal_noise_propagation(3, npx, 2.0)
    np.testing.assert_allclose(modal_noise_psd([mag], T, prop2, npx, wfs=wfs), 4 * level)


def test_ideal_interaction_matrix_propagation_is_beta2_over_npix():
    modes, mask = disk_modes(32, 3)
    g = modes[:, mask].T / 1.0                       # ideal sensor G = Z / beta, beta = 1
    np.testing.assert_allclose(noise_propagation(g), 1 / mask.sum(), rtol=1e-10)


def test_zwfs_model_matches_hcipy_linear_response():
    hcipy = pytest.importorskip("hcipy")
    n = 32
    grid = hcipy.make_pupil_grid(n, 1.0)
    ap = hcipy.evaluate_supersampled(hcipy.make_circular_aperture(1.0), grid, 4)
    amp = np.asarray(ap).reshape(n, n)
    modes, mask = disk_modes(n, 5)
    mask = amp > 0
    z = np.where(mask, modes[3], 0.0)
    zw = hcipy.ZernikeWavefrontSensorOptics(grid, num_pix=64)
    eps = 1e-5

    def power(phi):
        return np.asarray(zw.forward(hcipy.Wavefront(hcipy.Field(np.asarray(ap) * np.exp(1j * phi.ravel()), grid))).power)

    di_h = ((power(eps * z) - power(-eps * z)) / (2 * eps)).reshape(n, n) * n ** 2  # grid weight
    g, _ = zernike_interaction_matrix(z[None], mask, amp, n)
    ref = (amp ** 2)[mask].mean()
    np.testing.assert_allclose(g[:, 0] * ref, di_h[mask], atol=1e-3 * np.abs(di_h).max())


def test_zwfs_noise_ratio_to_ideal():
    """Well-sampled mid-order modes ~ ideal (beta ~ 1); tip/tilt ~1.7 (dot filters them);
    under-sampling inflates the ratio; a uniform 0.5 apodizer multiplies it by 4."""
    modes, mask = disk_modes(64, 5)
    t = mask.astype(float)
    g, neff = zernike_interaction_matrix(modes, mask, t, 64)
    r = noise_ratio_to_ideal(g, neff)
    assert np.all(r[2:] == pytest.approx(1.0, abs=0.15))
    assert np.all((r[:2] > 1.4) & (r[:2] < 2.0))
    g8, neff8 = zernike_interaction_matrix(modes, mask, t, 8)
    assert noise_ratio_to_ideal(g8, neff8)[4] > 10 * r[4]
    ga, neffa = zernike_interaction_matrix(modes, mask, t, 64, apodizer=np.full_like(t, 0.5))
    np.testing.assert_allclose(noise_ratio_to_ideal(ga, neffa), 4 * r, rtol=1e-6)


def test_bad_inputs():
    modes, mask = disk_modes(32, 2)
    with pytest.raises(InputError, match="n_pix"):
        zernike_interaction_matrix(modes, mask, mask.astype(float), 12)
    with pytest.raises(InputError, match="singular"):
        noise_propagation(np.ones((10, 2)))
    with pytest.raises(InputError, match="magnitude"):
        photon_rate_ph_s(np.nan)
