"""Per-pixel Monte-Carlo check of the Zernike-WFS noise model (paper app.
``sec:WFSphotonnoise``, eqs. ``SNR-1``, ``Pixel_PSD_noise``, ``Covariance_matrix``,
``Mode_PSD_noise``; :mod:`yieldao.ao.wfs`, :func:`yieldao.ao.model.zernike_wfs`,
:func:`yieldao.ao.model.ideal_wfs`).

The test draws, frame by frame, Poisson photon counts plus Gaussian read noise in every
detector pixel, applies the least-squares reconstructor ``(G^T G)^-1 G^T`` to
``(counts - mean counts) / (F T)`` and compares the sample variance of each modal
coefficient [rad^2] with the package's per-frame variance, i.e. the integral of
:func:`~yieldao.ao.wfs.modal_noise_psd` over ``0 ... 1/(2T)`` converted to rad^2. The
photon rate, the flux per pixel ``F`` and the per-pixel counts are computed here from the
parameter values (Table 2), not with the package's photometry functions. The sensor is the
package's LUVOIR-A pupil at 64 samples binned onto 32 x 32 detector pixels, with and
without the shipped default APLC apodizer, and five smooth orthonormal modes. The
tolerance is 4 standard errors of the variance estimate, the standard error being
estimated from the same samples (``sqrt((<a^4> - <a^2>^2) / n_frames)``).

What is verified
----------------
* The package's convention (the paper's: "the incoming noise is assumed identical on all
  pixels") -- photon count ``F T`` with Poisson statistics plus read noise
  ``sigma_RON`` in every lit pixel, independent between pixels and frames, least-squares
  reconstructor with uniform weights -- gives exactly the package's
  ``diag((G^T G)^-1) (S/N)^-2`` per frame, in the photon-limited (V = 5, ``F T`` ~ 6e3),
  mixed (V = 12) and read-noise-limited (V = 17, ``F T`` ~ 0.1) regimes, i.e. the units
  of ``G`` (per radian, in units of ``F``), the ``n_effective_pixels`` that set ``F``
  (also with an apodizer), eq. ``SNR-1``, the factor ``2 T`` of the one-sided PSD and the
  rad -> m conversion of :func:`~yieldao.ao.wfs.modal_noise_psd` are consistent.
* The ideal sensor (``G = Z / beta``, beta = 1, no read noise): ``1 / N_photons`` rad^2
  per mode from :func:`~yieldao.ao.model.ideal_wfs` + ``modal_noise_psd`` (closed form)
  and from the Monte-Carlo, including at < 1 photon per pixel per frame.
* An own matrix-Fourier model of the ZWFS (written here) reproduces the package's ``G``,
  so the reference intensity used below belongs to the same sensor.
* With the physical per-pixel photon counts (from the ZWFS reference intensity
  ``|E_out,0|^2`` computed here) the Monte-Carlo variance equals the weighted-noise
  formula ``diag(R W R^T)`` (``W`` = per-pixel variance), and in the read-noise-limited
  regime (V = 19) it equals the package's value, which does not depend on the
  illumination there.

What is not verified (findings, see ``test_physical_reference_intensity``)
--------------------------------------------------------------------------
* The flat-noise assumption itself. The ZWFS reference intensity is not flat: with the
  1.06 lambda/D, pi/2 dot about half of the light is diffracted outside the geometric pupil
  (``|E_out,0|^2`` = 0.50-0.51 ``F`` inside a clear disk; mean 0.53 ``F`` over the lit
  pixels of this sensor, edge pixels down to 0.26 ``F``). In the photon-limited regime
  (V = 5) the physical modal variance is therefore 0.55x the package's value without
  apodizer (the package is pessimistic by 1.8x; 0.53x at 64 unbinned pixels), and 1.09-1.14x
  with the default APLC apodizer (optimistic; 1.41x at 64 unbinned pixels): the apodizer
  leaves ~40 % of the lit pixels nearly dark, so the pixels that carry the signal receive,
  and are noisier than, the mean ``F`` over all lit pixels. Read-noise-limited (V = 17) the
  ratios are 0.96 and 1.005. This is the paper's stated assumption (app.
  ``sec:WFSphotonnoise``: "Even if the light distribution might not be flat on the WFS
  detector, the incoming noise is assumed identical on all pixels"), not a coding error;
  see Chambouleyron et al. (2023, A&A, "Modeling noise propagation in Fourier-filtering
  wavefront sensing") for the photon-noise (intensity-weighted) sensitivity.
* Optimal (noise-weighted) reconstruction, the modal cross-covariances (the package keeps
  the diagonal, as the paper does), non-linearity of the ZWFS, detector effects other than
  read noise (dark current, excess noise, quantisation), temporal correlation of the noise,
  and the propagation of the noise PSD through the loop.
"""
import functools

import numpy as np
import pytest

from yieldao.ao.model import ideal_wfs, zernike_wfs
from yieldao.ao.wfs import modal_noise_psd, zernike_interaction_matrix
from yieldao.coronagraph.apodizer import default_apodizer
from yieldao.defaults import TelescopeParams, WFSParams
from yieldao.wavefront.pupil import make_luvoir_a_pupil

N_ARRAY = 64          # pupil samples across the array
N_PIX = 32            # detector pixels across the array (2 x 2 binning)
PERIOD_S = 1e-3
N_FRAMES = 6_000
N_SIGMA = 4.0


# ---------------------------------------------------------------------------- helpers
def _photon_rate(mag, tel=TelescopeParams(), wfs=WFSParams()):
    """Photons per second reaching the WFS [ph/s] from the Table 2 values."""
    band_nm = wfs.bandwidth_fraction * wfs.central_wavelength_m * 1e9
    return (wfs.vega_photon_flux_ph_m2_s_nm * 10 ** (-0.4 * mag)
            * np.pi * (tel.photometric_diameter_m / 2) ** 2 * tel.throughput_to_wfs * band_nm)


def _orthonormal_modes(mask):
    """Five smooth modes, zero mean and orthonormal (mean Z_i Z_j = delta_ij) over mask."""
    n = mask.shape[0]
    x = (np.arange(n) - (n - 1) / 2) / (n / 2)
    X, Y = np.meshgrid(x, x)
    raw = [X, Y, X * Y, X ** 2 - Y ** 2, np.sin(5 * X) * np.cos(4 * Y)]
    out = []
    for m in raw:
        m = np.where(mask, m - m[mask].mean(), 0.0)
        for q in out:
            m = m - np.mean(m[mask] * q[mask]) * q
        out.append(m / np.sqrt(np.mean(m[mask] ** 2)))
    return np.array(out)


def _bin(a, n_pix):
    k = a.shape[-1] // n_pix
    return a.reshape(a.shape[:-2] + (n_pix, k, n_pix, k)).sum(axis=(-3, -1))


def _zwfs(field, dot_lod, theta, n_focal=101):
    """Own Zernike-WFS model: ``E - (1 - e^{i theta}) b``, ``b`` the inverse Fourier
    integral over the dot of the Fourier integral of ``E`` (pupil array = D, focal
    coordinates in lambda/D), both as midpoint sums."""
    n = field.shape[-1]
    x = (np.arange(n) - (n - 1) / 2) / n                  # pupil, units of D
    du = dot_lod / n_focal
    u = (np.arange(n_focal) - (n_focal - 1) / 2) * du     # focal, lambda/D
    fwd = np.exp(-2j * np.pi * np.outer(u, x)) / n        # x pitch 1/n
    dot = (u[:, None] ** 2 + u[None, :] ** 2) <= (dot_lod / 2) ** 2
    focal = fwd @ field @ fwd.T * dot
    b = fwd.conj().T @ focal @ fwd.conj() * (n * du) ** 2
    return field - (1 - np.exp(1j * theta)) * b


def _monte_carlo_variance(rng, mean_counts, read_noise, recon, ft, n_frames=N_FRAMES,
                          chunk=3000):
    """Sample variance [rad^2] and its standard error of ``recon @ (counts - mean) / ft``."""
    s2 = np.zeros(recon.shape[0])
    s4 = np.zeros(recon.shape[0])
    for start in range(0, n_frames, chunk):
        m = min(chunk, n_frames - start)
        counts = rng.poisson(mean_counts, size=(m, mean_counts.size)).astype(float)
        if read_noise > 0:
            counts += rng.normal(0.0, read_noise, size=counts.shape)
        a = (counts - mean_counts) / ft @ recon.T
        s2 += (a ** 2).sum(axis=0)
        s4 += (a ** 4).sum(axis=0)
    var = s2 / n_frames
    return var, np.sqrt((s4 / n_frames - var ** 2) / n_frames)


def _package_frame_variance_rad2(mag, noise_model, wfs=WFSParams()):
    """Integral of the package's one-sided modal noise PSD over 0 ... 1/(2T), in rad^2."""
    level = modal_noise_psd([mag], PERIOD_S, noise_model.propagation_rad2,
                            noise_model.n_pupil_pixels, wfs=wfs)[0]
    f = np.linspace(0.0, 1.0 / (2 * PERIOD_S), 3)
    var_m2 = np.trapezoid(np.broadcast_to(level[:, None], (level.size, f.size)), f, axis=1)
    return var_m2 * (2 * np.pi / wfs.central_wavelength_m) ** 2


@functools.lru_cache(maxsize=None)
def _pupil():
    return make_luvoir_a_pupil(N_ARRAY)


@functools.lru_cache(maxsize=None)
def _sensor(kind):
    """LUVOIR-A pupil (64 samples, 32 x 32 detector), five modes, with or without the
    default apodizer: the package's G and noise model, and own photometry of the beam."""
    pupil = _pupil()
    mask, t = pupil.mask, pupil.transmission
    modes = _orthonormal_modes(mask)
    apod = default_apodizer(N_ARRAY) if kind == "apodized" else None
    wfs = WFSParams()
    g, n_eff = zernike_interaction_matrix(modes, mask, t, N_PIX, apodizer=apod,
                                          dot_diameter_lod=wfs.zernike_dot_diameter_lod,
                                          phase_shift_rad=wfs.zernike_phase_shift_rad)
    model = zernike_wfs(modes, mask, t, N_PIX, apodizer=apod, wfs=wfs)
    amp = t if apod is None else t * apod
    clear = _bin(t ** 2, N_PIX)
    lit = clear > 0
    # fraction of the clear-pupil photons landing in each lit detector pixel
    beam_fraction = _bin(amp ** 2, N_PIX)[lit] / (t ** 2).sum()
    e0 = _zwfs(amp.astype(complex), wfs.zernike_dot_diameter_lod, wfs.zernike_phase_shift_rad)
    ref_fraction = _bin(np.abs(e0) ** 2, N_PIX)[lit] / (t ** 2).sum()
    de = _zwfs(1j * amp[None] * modes, wfs.zernike_dot_diameter_lod,
               wfs.zernike_phase_shift_rad)
    di_fraction = _bin(2 * np.real(np.conj(e0)[None] * de), N_PIX)[:, lit].T / (t ** 2).sum()
    recon = np.linalg.solve(g.T @ g, g.T)
    return dict(kind=kind, g=g, n_eff=n_eff, model=model, recon=recon,
                n_lit=int(lit.sum()), mean_fraction=beam_fraction.mean(),
                ref_fraction=ref_fraction, di_fraction=di_fraction)


# ---------------------------------------------------------------------------- tests
@pytest.mark.parametrize("kind", ["clear", "apodized"])
def test_own_zwfs_model_reproduces_package_interaction_matrix(kind):
    """Same sensor: own ZWFS response per mode, in units of the mean flux per lit pixel,
    equals the package's G (the dot is sampled differently: 101 vs 64 focal samples)."""
    sensor = _sensor(kind)
    g_own = sensor["di_fraction"] / sensor["mean_fraction"]
    assert g_own.shape == sensor["g"].shape
    np.testing.assert_allclose(g_own, sensor["g"], atol=1e-2 * np.abs(sensor["g"]).max())
    # the package's F = photon rate / n_effective_pixels is the mean beam flux per lit pixel
    assert 1.0 / sensor["n_eff"] == pytest.approx(sensor["mean_fraction"], rel=1e-9)
    assert sensor["model"].n_pupil_pixels == pytest.approx(sensor["n_eff"], rel=1e-12)


@pytest.mark.parametrize("kind, mag", [("clear", 5.0), ("clear", 12.0), ("clear", 17.0),
                                       ("apodized", 5.0), ("apodized", 17.0)])
def test_flat_noise_convention_matches_montecarlo(kind, mag):
    """Photon count F T in every lit pixel (the package's and paper's assumption), Poisson
    + 1 e- read noise: the sample modal variance equals the package's per-frame variance
    (the mixed regime V = 12 only without apodizer, to keep the run time short)."""
    sensor = _sensor(kind)
    wfs = WFSParams()
    ft = _photon_rate(mag, wfs=wfs) * sensor["mean_fraction"] * PERIOD_S
    rng = np.random.default_rng([12, int(mag), int(sensor["kind"] == "apodized")])
    var, se = _monte_carlo_variance(rng, np.full(sensor["n_lit"], ft), wfs.read_noise_e,
                                    sensor["recon"], ft)
    expected = _package_frame_variance_rad2(mag, sensor["model"], wfs)
    assert np.all(np.abs(var - expected) < N_SIGMA * se), (var / expected, se / expected)
    # the statistics resolve a 10 % error of the model
    assert np.all(N_SIGMA * se < 0.1 * expected)


def test_ideal_sensor_closed_form_and_montecarlo():
    """beta = 1, photon noise only: 1/N_photons rad^2 per orthonormal mode, from
    ideal_wfs + modal_noise_psd and from Poisson draws with G = Z (one pixel per sample of
    a 24-sample disk), also at ~0.7 photon per pixel per frame (V = 15.5)."""
    wfs = WFSParams(read_noise_e=0.0, beta=1.0)
    n = 24
    x = (np.arange(n) - (n - 1) / 2) / (n / 2)
    mask = np.hypot(*np.meshgrid(x, x)) <= 1
    modes = _orthonormal_modes(mask)
    g = modes[:, mask].T / wfs.beta
    recon = np.linalg.solve(g.T @ g, g.T)
    model = ideal_wfs(modes.shape[0], n, wfs)
    for mag in (5.0, 15.5):
        n_ph = _photon_rate(mag, wfs=wfs) * PERIOD_S
        closed = _package_frame_variance_rad2(mag, model, wfs)
        np.testing.assert_allclose(closed, 1.0 / n_ph, rtol=1e-10)
        # the MC spreads N_photons over the mask's pixels, ideal_wfs over pi n^2 / 4; with
        # photon noise only the modal variance does not depend on the pixel count
        ft = n_ph / mask.sum()
        rng = np.random.default_rng([12, int(10 * mag)])
        var, se = _monte_carlo_variance(rng, np.full(mask.sum(), ft), 0.0, recon, ft)
        assert np.all(np.abs(var - 1.0 / n_ph) < N_SIGMA * se), var * n_ph


@pytest.mark.parametrize("kind", ["clear", "apodized"])
@pytest.mark.parametrize("mag", [5.0, 19.0])
def test_physical_reference_intensity(kind, mag):
    """Per-pixel counts from the ZWFS reference intensity (not flat): the Monte-Carlo
    equals the weighted formula diag(R W R^T); read-noise-limited (V = 19) it equals the
    package's value. Photon-limited the ratio to the package measures the flat-noise
    assumption (module notes: 0.55 without apodizer, 1.1 with it at V = 5) -- checked
    against the weighted formula only, not against the package."""
    sensor = _sensor(kind)
    wfs = WFSParams()
    rate = _photon_rate(mag, wfs=wfs)
    ft = rate * sensor["mean_fraction"] * PERIOD_S
    counts = rate * PERIOD_S * sensor["ref_fraction"]
    recon = sensor["recon"]
    rng = np.random.default_rng([12, int(mag), int(sensor["kind"] == "apodized"), 1])
    var, se = _monte_carlo_variance(rng, counts, wfs.read_noise_e, recon, ft)
    weights = (counts + wfs.read_noise_e ** 2) / ft ** 2
    weighted = np.einsum("ip,p,ip->i", recon, weights, recon)
    assert np.all(np.abs(var - weighted) < N_SIGMA * se), (var / weighted, se / weighted)
    package = _package_frame_variance_rad2(mag, sensor["model"], wfs)
    if mag > 18:
        assert np.all(np.abs(var - package) < N_SIGMA * se), var / package


@pytest.mark.parametrize("kind", ["clear", "apodized"])
def test_reference_intensity_option_matches_the_per_pixel_montecarlo(kind):
    """``wfs.pixel_noise = "reference_intensity"`` (the package's option beyond the paper's
    flat assumption): its per-frame modal variance equals the Monte-Carlo with per-pixel
    counts from the ZWFS reference intensity, photon-limited (V = 5) and mixed (V = 14)."""
    sensor = _sensor(kind)
    pupil = _pupil()
    apod = default_apodizer(N_ARRAY) if kind == "apodized" else None
    wfs = WFSParams(pixel_noise="reference_intensity")
    model = zernike_wfs(_orthonormal_modes(pupil.mask), pupil.mask, pupil.transmission, N_PIX,
                        apodizer=apod, wfs=wfs)
    assert model.photon_propagation_rad2 is not None
    for mag in (5.0, 14.0):
        rate = _photon_rate(mag, wfs=wfs)
        ft = rate * sensor["mean_fraction"] * PERIOD_S
        counts = rate * PERIOD_S * sensor["ref_fraction"]
        rng = np.random.default_rng([13, int(mag), int(kind == "apodized")])
        var, se = _monte_carlo_variance(rng, counts, wfs.read_noise_e, sensor["recon"], ft)
        level = model.noise_psd_m2_per_hz([mag], 1.0 / PERIOD_S)[0]
        package = level / (2 * PERIOD_S) * (2 * np.pi / wfs.central_wavelength_m) ** 2
        assert np.all(np.abs(var - package) < N_SIGMA * se), (var / package, se / package)
