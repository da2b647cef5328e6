"""Zernike-WFS photometry, noise propagation and noise PSDs (paper section 3.1, app.
``sec:WFSphotonnoise``, Table 2 ``table:TelescopeParameters``).

Units and conventions
---------------------
* Modal coefficients are OPD in metres RMS over the pupil (orthonormal modes, mean of
  ``Z_i Z_j`` over the pupil = delta_ij); a phase ``phi = 2 pi OPD / lambda``.
* The WFS signal ``s = G a`` (eq. 33 (``WFS1``)) is the change of intensity in each detector
  pixel **in units of the mean photon flux per pupil pixel** ``F`` and ``a`` is in radians,
  so that a per-pixel noise ``(S/N)^-1`` (eq. 30 (``SNR-1``)) propagates to the modal noise
  variance ``diag((G^T G)^-1) (S/N)^-2`` [rad^2] (eq. 36 (``Covariance_matrix``)).
* Ideal sensor (Guyon 2005 convention, ``sigma_phi = beta / sqrt(N_ph)`` per orthonormal
  mode with ``N_ph`` the photons of the whole pupil in one frame): ``G_ideal = Z / beta``,
  hence ``diag((G^T G)^-1) = beta^2 / n_pixels``; with ``beta = 1`` and no read noise the
  modal variance per frame is ``1 / N_photons`` [rad^2].
* Noise PSDs are **one-sided** over ``0 ... 1/(2T)``: ``N_i = diag((G^T G)^-1)_i 2 (S/N)^-2 T``
  (eqs. 32 (``Pixel_PSD_noise``), 37 (``Mode_PSD_noise``)), white, integrating to the per-frame variance.
* Pixels inside the pupil: a WFS sampled with ``n_pix`` pixels across a circular beam has
  ``pi n_pix^2 / 4`` illuminated pixels (the count that reproduces the paper's
  ``sigma_RON^2 / (F T) = 0.06`` at V = 11, 128 pixels, 10 ms).
"""
from __future__ import annotations

import numpy as np

from .. import _fourier
from ..defaults import TelescopeParams, WFSParams
from ..errors import InputError, check_finite, check_in_range, check_integer, check_positive

__all__ = [
    "photon_rate_ph_s", "pupil_pixel_count", "pixel_flux_ph_s", "pixel_snr",
    "pixel_noise_psd", "ideal_noise_propagation", "noise_propagation", "modal_noise_psd",
    "zonal_pixel_sensitivity_m", "zernike_interaction_matrix", "bin_to_detector",
    "photon_noise_propagation",
    "noise_ratio_to_ideal",
]


def photon_rate_ph_s(magnitude, telescope: TelescopeParams = TelescopeParams(),
                     wfs: WFSParams = WFSParams()) -> np.ndarray:
    """Photon rate reaching the WFS [ph/s] for a star of V magnitude (Table 2).

    ``Phi_Vega 10^(-0.4 V) x pi (D/2)^2 x throughput x (Delta lambda / lambda) lambda``
    with D = 14 m (photometric diameter), throughput 0.3 (QE included), 545 nm, 20 % band.
    """
    m = check_in_range("magnitude", np.asarray(magnitude, dtype=float), -30.0, 40.0)
    check_positive("telescope.photometric_diameter_m", telescope.photometric_diameter_m)
    check_in_range("telescope.throughput_to_wfs", telescope.throughput_to_wfs, 0.0, 1.0,
                   low_inclusive=False)
    band_nm = wfs.bandwidth_fraction * wfs.central_wavelength_m * 1e9
    area = np.pi * (telescope.photometric_diameter_m / 2.0) ** 2
    return (wfs.vega_photon_flux_ph_m2_s_nm * 10.0 ** (-0.4 * m) * area
            * telescope.throughput_to_wfs * band_nm)


def pupil_pixel_count(n_pix: int) -> float:
    """Illuminated WFS pixels for ``n_pix`` pixels across a circular beam: ``pi n_pix^2/4``."""
    n = check_integer("n_pix", n_pix, 1, 100_000)
    return np.pi * n ** 2 / 4.0


def pixel_flux_ph_s(magnitude, n_pupil_pixels: float, telescope=TelescopeParams(),
                    wfs=WFSParams()) -> np.ndarray:
    """Photon rate per WFS pixel ``F_gamma`` [ph/s] (uniform illumination assumed, app.)."""
    check_positive("n_pupil_pixels", n_pupil_pixels)
    return photon_rate_ph_s(magnitude, telescope, wfs) / n_pupil_pixels


def pixel_snr(flux_ph_s, period_s, read_noise_e: float = 1.0) -> np.ndarray:
    """Per-pixel signal-to-noise ``F T / sqrt(F T + sigma_RON^2)`` (eq. 30 (``SNR-1``))."""
    check_positive("period_s", period_s)
    check_in_range("read_noise_e", read_noise_e, 0.0, None)
    ft = check_in_range("flux_ph_s", np.asarray(flux_ph_s, dtype=float), 0.0, None,
                        low_inclusive=False) * period_s
    return ft / np.sqrt(ft + read_noise_e ** 2)


def pixel_noise_psd(snr, period_s) -> np.ndarray:
    """One-sided white noise PSD per pixel ``2 (S/N)^-2 T`` [1/Hz] (eq. 32 (``Pixel_PSD_noise``));
    it integrates to ``(S/N)^-2`` over ``0 ... 1/(2T)``."""
    check_positive("period_s", period_s)
    return 2.0 * np.asarray(snr, dtype=float) ** -2 * period_s


def ideal_noise_propagation(n_modes: int, n_pupil_pixels: float, beta: float = 1.0):
    """``diag((G^T G)^-1)`` [rad^2] of the ideal sensor ``G = Z / beta``: ``beta^2 / n_pix``."""
    check_integer("n_modes", n_modes, 1)
    check_positive("n_pupil_pixels", n_pupil_pixels)
    check_positive("beta", beta)
    return np.full(n_modes, beta ** 2 / n_pupil_pixels)


def noise_propagation(interaction_matrix) -> np.ndarray:
    """``diag((G^T G)^-1)`` (eq. 36 (``Covariance_matrix``)) of an interaction matrix (n_pix, n_modes).

    Raises :class:`InputError` when ``G^T G`` is singular (a mode the WFS cannot see).
    """
    g = check_finite("interaction_matrix", np.asarray(interaction_matrix, dtype=float))
    if g.ndim != 2 or g.shape[0] < g.shape[1]:
        raise InputError(f"interaction_matrix must be (n_pixels, n_modes) with n_pixels >= "
                         f"n_modes, got shape {g.shape}")
    gtg = g.T @ g
    cond = np.linalg.cond(gtg)
    if not np.isfinite(cond) or cond > 1e14:
        raise InputError(f"G^T G is singular (condition number {cond:.3g}): at least one "
                         "mode is invisible to the WFS at this sampling")
    return np.diag(np.linalg.inv(gtg)).copy()


def modal_noise_psd(magnitudes, period_s, propagation_rad2, n_pupil_pixels: float,
                    telescope=TelescopeParams(), wfs=WFSParams(),
                    photon_propagation_rad2=None) -> np.ndarray:
    """One-sided white noise PSD of each mode [m^2/Hz] (eq. 37 (``Mode_PSD_noise``)).

    ``N_i = 2 T [P_i^ph / (F T) + P_i sigma_RON^2 / (F T)^2]`` with ``P`` the propagation
    and ``P^ph`` the photon-noise propagation (default ``P``: the paper's uniform pixel
    noise, ``N_i = P_i 2 T (S/N)^-2``; :func:`photon_noise_propagation` for the pixels'
    actual reference intensity).

    Parameters
    ----------
    magnitudes : (n_mag,)
        Guide-star V magnitudes.
    period_s : float
        WFS exposure = loop period T [s].
    propagation_rad2 : (n_modes,)
        ``diag((G^T G)^-1)`` [rad^2] with G in the units of the module notes.
    n_pupil_pixels : float
        Illuminated WFS pixels (sets the flux per pixel).

    Returns
    -------
    (n_mag, n_modes) : level of the flat one-sided PSD on ``0 ... 1/(2T)`` [m^2/Hz].
    """
    prop = check_in_range("propagation_rad2", np.asarray(propagation_rad2, dtype=float),
                          0.0, None)
    mags = np.atleast_1d(np.asarray(magnitudes, dtype=float))
    flux = pixel_flux_ph_s(mags, n_pupil_pixels, telescope, wfs)
    snr = pixel_snr(flux, period_s, wfs.read_noise_e)
    rad_to_m = wfs.central_wavelength_m / (2.0 * np.pi)
    if photon_propagation_rad2 is None:
        return pixel_noise_psd(snr, period_s)[:, None] * prop[None, :] * rad_to_m ** 2
    ph = check_in_range("photon_propagation_rad2",
                        np.asarray(photon_propagation_rad2, dtype=float), 0.0, None)
    if ph.shape != prop.shape:
        raise InputError(f"photon_propagation_rad2 {ph.shape} must match propagation_rad2 "
                         f"{prop.shape}")
    ft = (flux * period_s)[:, None]
    return (2.0 * period_s * (ph[None] / ft + prop[None] * wfs.read_noise_e ** 2 / ft ** 2)
            * rad_to_m ** 2)


def zonal_pixel_sensitivity_m(magnitude, n_pix: int, exposure_s, telescope=TelescopeParams(),
                              wfs=WFSParams()) -> np.ndarray:
    """Zonal ZWFS sensitivity per pixel [m OPD] (app. ``sec:WFSphotonnoise``, first subsection).

    With ``beta = sqrt(2)`` the noise of one pixel of the difference of two images is
    ``1 / sqrt(I_pix)`` rad, ``I_pix`` = photo-electrons in the pixel in one image of length
    ``exposure_s`` (here the photon-noise limit, no read noise).
    """
    check_positive("exposure_s", exposure_s)
    ipix = pixel_flux_ph_s(magnitude, pupil_pixel_count(n_pix), telescope, wfs) * exposure_s
    return wfs.central_wavelength_m / (2.0 * np.pi) / np.sqrt(ipix)


def bin_to_detector(images, n_pix: int) -> np.ndarray:
    """Sum (..., N, N) images over ``N / n_pix`` square blocks -> (..., n_pix, n_pix)."""
    images = np.asarray(images)
    n = images.shape[-1]
    n_pix = check_integer("n_pix", n_pix, 1, n)
    if n % n_pix:
        raise InputError(f"n_pix = {n_pix} must divide the pupil sampling N = {n} "
                         f"(allowed: {[k for k in range(1, n + 1) if n % k == 0]})")
    k = n // n_pix
    return images.reshape(images.shape[:-2] + (n_pix, k, n_pix, k)).sum(axis=(-3, -1))


def zernike_interaction_matrix(modes, mask, transmission, n_pix: int, apodizer=None,
                               dot_diameter_lod: float = 1.06,
                               phase_shift_rad: float = np.pi / 2, n_focal: int = 64,
                               return_reference: bool = False):
    """Linear Zernike-WFS interaction matrix of spatial modes (eqs. 33 (``WFS1``) to
    36 (``Covariance_matrix``)).

    Model (own MFT, :mod:`yieldao._fourier`): the pupil field ``E = A e^{i phi}`` with
    amplitude ``A = transmission x apodizer`` is filtered by a focal-plane dot of diameter
    ``dot_diameter_lod`` (lambda/D of the array width) and phase shift ``theta``:
    ``E_out = E - (1 - e^{i theta}) IMFT(M MFT(E))``. Linearised about phi = 0, the
    intensity response to one radian RMS of mode j is
    ``dI_j = 2 Re(conj(E_out0) dE_out_j)`` with ``dE_j = i A Z_j``. Intensities are binned
    onto ``n_pix x n_pix`` detector pixels and expressed in units of the mean clear-pupil
    flux per illuminated detector pixel (module notes), so the ideal sensor has
    ``G = Z / beta``.

    Parameters
    ----------
    modes : (n_modes, N, N)
        Orthonormal modes (mean of Z_i Z_j over ``mask`` = delta_ij), e.g. ``ModalBasis.modes``.
    mask : (N, N) bool
        Pupil where the modes are defined.
    transmission : (N, N)
        Pupil amplitude transmission (e.g. ``Pupil.transmission``).
    n_pix : int
        Detector pixels across the array (must divide N).
    apodizer : (N, N) or None
        Coronagraph apodizer amplitude in the WFS beam.

    Returns
    -------
    G : (n_lit, n_modes)
        Rows for the detector pixels that receive clear-pupil light, in units of the mean
        photon flux per lit pixel of the (apodized) beam, per radian.
    n_effective_pixels : float
        ``n_lit x sum(T^2) / sum(A^2)``: the flux per lit pixel of the beam is
        ``photon_rate_ph_s / n_effective_pixels`` (pass it as ``n_pupil_pixels`` to
        :func:`modal_noise_psd`). Without apodizer it is the number of lit pixels.
    reference_intensity : (n_lit,)  only with ``return_reference``
        ZWFS reference (phi = 0) intensity of each lit pixel in the same units (mean flux
        per lit pixel = 1 for a flat beam): the weights of
        :func:`photon_noise_propagation`.

    Notes
    -----
    As in the paper the photon noise is taken uniform over the lit pixels, at the level of
    the mean flux per pixel of the beam. An apodizer therefore costs both signal
    (``dI ~ A^2``) and photons (noise ``~ A``): a uniform apodizer of amplitude ``a``
    multiplies the modal noise variance by ``1 / a^2``.
    """
    modes = check_finite("modes", np.asarray(modes, dtype=float))
    if modes.ndim != 3 or modes.shape[1] != modes.shape[2]:
        raise InputError(f"modes must be (n_modes, N, N), got shape {modes.shape}")
    n = modes.shape[-1]
    mask = np.asarray(mask, dtype=bool)
    t = check_in_range("transmission", np.asarray(transmission, dtype=float), 0.0, 1.0)
    if mask.shape != (n, n) or t.shape != (n, n):
        raise InputError(f"mask {mask.shape} and transmission {t.shape} must be ({n}, {n})")
    amp = t.copy()
    if apodizer is not None:
        ap = check_in_range("apodizer", np.asarray(apodizer, dtype=float), 0.0, 1.0)
        if ap.shape != (n, n):
            raise InputError(f"apodizer must have shape ({n}, {n}), got {ap.shape}")
        amp = amp * ap
    check_positive("dot_diameter_lod", dot_diameter_lod)
    u = _fourier.centered_coords(n_focal, dot_diameter_lod / n_focal)
    dot = (u[:, None] ** 2 + u[None, :] ** 2) <= (dot_diameter_lod / 2.0) ** 2
    shift = 1.0 - np.exp(1j * phase_shift_rad)

    def zwfs(field):
        foc = _fourier.mft(field, n_focal, dot_diameter_lod) * dot
        return field - shift * _fourier.imft(foc, n, dot_diameter_lod)

    e0 = zwfs(amp.astype(complex))
    de = zwfs(1j * amp[None] * np.where(mask, modes, 0.0))
    di = 2.0 * np.real(np.conj(e0)[None] * de)
    clear = bin_to_detector(t ** 2, n_pix)
    lit = clear > 0
    beam = bin_to_detector(amp ** 2, n_pix)
    if not lit.any() or beam.sum() <= 0:
        raise InputError("transmission x apodizer is zero everywhere: no light on the WFS")
    # F = photons reaching the detector per lit pixel = photon_rate x (sum A^2 / sum T^2) / n_lit
    ref_flux = beam[lit].mean()
    g = bin_to_detector(di, n_pix)[:, lit].T / ref_flux
    n_eff = lit.sum() * clear.sum() / beam.sum()
    if return_reference:
        return g, float(n_eff), bin_to_detector(np.abs(e0) ** 2, n_pix)[lit] / ref_flux
    return g, float(n_eff)


def photon_noise_propagation(interaction_matrix, pixel_intensity) -> np.ndarray:
    """``diag(R diag(w) R^T)``, ``R = (G^T G)^-1 G^T``: the modal photon-noise propagation of
    the least-squares reconstructor when pixel ``p`` receives ``w_p`` times the mean flux
    (eq. 36 (``Covariance_matrix``) with unequal pixel variances; ``w = 1`` gives
    :func:`noise_propagation`)."""
    g = check_finite("interaction_matrix", np.asarray(interaction_matrix, dtype=float))
    w = check_in_range("pixel_intensity", np.asarray(pixel_intensity, dtype=float), 0.0, None)
    if w.shape != (g.shape[0],):
        raise InputError(f"pixel_intensity must have shape ({g.shape[0]},), got {w.shape}")
    noise_propagation(g)            # the same singularity check
    r = np.linalg.solve(g.T @ g, g.T)
    return np.einsum("ip,p,ip->i", r, w, r)


def noise_ratio_to_ideal(interaction_matrix, n_effective_pixels: float, beta: float = 1.0):
    """Per-mode ``diag((G^T G)^-1) / ideal`` = modal noise variance of the model over the
    ideal sensor's ``beta^2 / N_photons`` (same photons: those of the clear pupil)."""
    check_positive("beta", beta)
    return noise_propagation(interaction_matrix) * n_effective_pixels / beta ** 2
