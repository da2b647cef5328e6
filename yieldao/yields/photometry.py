"""Count rates and exposure times of a coronagraphic observation (AYO photometry).

Follows Stark et al. 2014 (ApJ 795, 122, sec. 2 and eqs. 3-10), Stark et al. 2015 and
Stark et al. 2019 (JATIS 5, 024009, sec. 2): a planet is measured in a photometric core
aperture of solid angle Omega (the contrast map's core area) with the map's core
throughput; the background is the coronagraph's stellar leakage, local zodiacal light,
exozodiacal light and detector noise; a systematic noise floor limits the measurable
flux ratio. The paper's change (section 4.3, ``subsec:yield_performance``): the 5-sigma
noise floor is a fraction f of the raw contrast at the star's guide-star magnitude and at
the planet's separation, not a constant.

Exposure time to reach signal-to-noise S (Stark et al. 2014, eq. 3 with the floor of
Stark et al. 2019)::

    t = S^2 (CR_p + 2 CR_b) / (CR_p^2 - S^2 CR_nf^2),

infinite when CR_p <= S CR_nf (the planet is below the floor). The factor 2 on the
background accounts for its subtraction with an equally noisy estimate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import ARCSEC_PER_RAD, PLANCK_J_S, SPEED_OF_LIGHT_M_S, YieldParams
from ..errors import InputError, check_positive

__all__ = ["Band", "detection_band", "characterisation_band", "exposure_time_s",
           "photon_color_factor", "star_photon_flux", "count_rates", "exozodi_factor",
           "validate_params"]

_BOLTZMANN_J_K = 1.380_649e-23
V_BAND_M = 550e-9  # reference wavelength of V magnitudes and of the zero point


@dataclass(frozen=True)
class Band:
    """One observing mode: wavelength, bandwidth, S/N goal, working angles, sampling.

    The working angles are in lambda/D at ``wavelength_m`` (so in arcsec they scale with
    lambda, as the paper requires for the 950 nm characterisation).
    """

    name: str
    wavelength_m: float
    bandwidth_m: float
    snr: float
    iwa_lod: float
    owa_lod: float
    pixels_per_lod2: float

    def lod_arcsec(self, diameter_m: float) -> float:
        """lambda / D in arcsec."""
        return self.wavelength_m / diameter_m * ARCSEC_PER_RAD


def detection_band(p: YieldParams) -> Band:
    """V-band detection: 550 nm, 20 % bandwidth, S/N 7 ([P22] sec. 4.3)."""
    return Band("detection", p.detection_wavelength_m,
                p.detection_wavelength_m * p.detection_bandwidth_fraction,
                p.detection_snr, p.iwa_lod, p.owa_lod, p.detection_pixels_per_lod2)


def characterisation_band(p: YieldParams) -> Band:
    """Water-band spectrum: 950 nm, R = 70, S/N 10 ([P22] sec. 4.3); the spectral element
    lambda / R is the bandwidth of one measurement."""
    lam = p.characterisation_wavelength_m
    return Band("characterisation", lam, lam / p.characterisation_resolution,
                p.characterisation_snr, p.iwa_lod, p.owa_lod,
                p.characterisation_pixels_per_lod2)


def photon_color_factor(wavelength_m: float, teff_k) -> np.ndarray:
    """Photon spectral flux density at ``wavelength_m`` relative to 550 nm for a blackbody.

    N_lambda ~ lambda^-4 / (exp(hc / lambda k T) - 1). Used to carry V magnitudes to the
    characterisation band (a choice; the paper gives no stellar spectra).
    """
    t = np.asarray(teff_k, dtype=float)
    x = PLANCK_J_S * SPEED_OF_LIGHT_M_S / _BOLTZMANN_J_K / t

    def n(lam):
        return lam ** -4 / np.expm1(x / lam)

    return n(wavelength_m) / n(V_BAND_M)


def star_photon_flux(v_mag, teff_k, wavelength_m: float, p: YieldParams) -> np.ndarray:
    """Stellar photon flux density [ph m^-2 s^-1 nm^-1] at ``wavelength_m``."""
    return (p.vega_photon_flux_ph_m2_s_nm * 10 ** (-0.4 * np.asarray(v_mag, dtype=float))
            * photon_color_factor(wavelength_m, teff_k))


def exposure_time_s(cr_planet, cr_background, cr_floor, snr) -> np.ndarray:
    """t = S^2 (CR_p + 2 CR_b) / (CR_p^2 - S^2 CR_nf^2) [s]; inf below the noise floor.

    Parameters
    ----------
    cr_planet, cr_background, cr_floor : array_like
        Planet, background and systematic-floor (1-sigma) count rates [counts/s].
    snr : float
        Required signal-to-noise ratio.
    """
    check_positive("snr", snr)
    cp = np.asarray(cr_planet, dtype=float)
    cb = np.asarray(cr_background, dtype=float)
    cf = np.asarray(cr_floor, dtype=float)
    den = cp * cp - snr * snr * cf * cf
    with np.errstate(divide="ignore", invalid="ignore"):
        t = snr * snr * (cp + 2.0 * cb) / den
    return np.where((den > 0) & (cp > 0), t, np.inf)


def count_rates(*, star_flux, flux_ratio, raw_contrast, core_throughput, core_area_lod2,
                exozodi_factor, zodi_color, floor_fraction, band: Band, p: YieldParams):
    """Planet, background and noise-floor count rates [counts/s], vectorised over planets.

    Parameters
    ----------
    star_flux : array
        Stellar photon flux density in the band [ph m^-2 s^-1 nm^-1].
    flux_ratio, raw_contrast : array
        Planet-to-star flux ratio; raw contrast (normalised intensity, relative to the
        unocculted PSF peak) at the planet's separation.
    core_throughput, core_area_lod2 : array
        Off-axis core throughput and core solid angle [(lambda/D)^2] at the separation.
    exozodi_factor : array
        Exozodi surface brightness in units of the zodi-normalised flux
        F0 10^(-0.4 x) (see :func:`exozodi_factor`), already including the star colour.
    zodi_color : float
        Solar photon colour factor of the local zodiacal light.
    floor_fraction : float
        f: the 5-sigma noise floor is f x raw contrast; 1-sigma = f C / ``noise_floor_sigma``.

    Notes
    -----
    Leakage: F_* C (A / D^2) Omega -- the unocculted PSF peak holds A / D^2 of the energy
    per (lambda/D)^2 (Fraunhofer). Sky (zodi, exozodi) throughput is the core throughput
    divided by the core's encircled-energy fraction ([S14] sec. 2.2). Detector: pixels x
    (dark + CIC / t_frame + RN^2 / t_frame).
    """
    d = p.telescope_diameter_m
    common = p.collecting_area_m2 * band.bandwidth_m * 1e9 * p.optics_throughput \
        * p.quantum_efficiency
    omega_arcsec2 = core_area_lod2 * band.lod_arcsec(d) ** 2
    t_sky = core_throughput / p.core_energy_fraction
    cr_p = star_flux * flux_ratio * core_throughput * common
    cr_leak = star_flux * raw_contrast * (p.collecting_area_m2 / d ** 2) * core_area_lod2 \
        * common
    f0 = p.vega_photon_flux_ph_m2_s_nm
    cr_zodi = f0 * 10 ** (-0.4 * p.zodi_mag_arcsec2) * zodi_color * omega_arcsec2 * t_sky \
        * common
    cr_ez = f0 * 10 ** (-0.4 * p.exozodi_mag_arcsec2_per_zodi) * p.exozodi_zodis \
        * exozodi_factor * omega_arcsec2 * t_sky * common
    cr_det = core_area_lod2 * band.pixels_per_lod2 * (
        p.dark_current_e_pix_s + (p.cic_e_pix_frame + p.read_noise_e_pix ** 2)
        / p.frame_time_s)
    cr_nf = star_flux * (floor_fraction * raw_contrast / p.noise_floor_sigma) \
        * core_throughput * common
    return cr_p, cr_leak + cr_zodi + cr_ez + cr_det, cr_nf


def exozodi_factor(abs_v_mag, orbit_radius_au, color, p: YieldParams):
    """Exozodi surface brightness relative to 1 zodi at the EEID of a solar twin.

    Stark et al. 2014 eq. 8: the dust at the Earth-equivalent distance sqrt(L) AU sees the
    same insolation as the Earth, so its V-band surface brightness scales as
    10^(-0.4 (M_V - M_V,sun)) / L, times (sqrt(L) AU / r)^2 at orbital distance r;
    ``color`` carries it to the band.
    """
    # 10^(-0.4 dM) / L x (sqrt(L) / r)^2: the L cancels, leaving 10^(-0.4 dM) / r^2.
    return (10 ** (-0.4 * (np.asarray(abs_v_mag, dtype=float) - p.sun_abs_v_mag))
            / np.asarray(orbit_radius_au, dtype=float) ** 2 * color)


def validate_params(p: YieldParams) -> None:
    """Raise InputError for non-physical yield parameters (the fields used here)."""
    for name in ("collecting_area_m2", "vega_photon_flux_ph_m2_s_nm", "optics_throughput",
                 "quantum_efficiency", "frame_time_s", "core_energy_fraction",
                 "noise_floor_sigma", "telescope_diameter_m", "detection_snr",
                 "characterisation_snr", "detection_wavelength_m",
                 "characterisation_wavelength_m", "characterisation_resolution",
                 "mission_time_yr", "max_single_observation_s", "time_grid_min_s"):
        check_positive(f"yields.{name}", getattr(p, name))
    for name in ("dark_current_e_pix_s", "cic_e_pix_frame", "read_noise_e_pix",
                 "overhead_fixed_s", "exozodi_zodis"):
        if not getattr(p, name) >= 0:
            raise InputError(f"yields.{name} = {getattr(p, name)!r} must be >= 0")
    if p.overhead_multiplier < 1:
        raise InputError(f"yields.overhead_multiplier = {p.overhead_multiplier} must be >= 1")
    if not 0 < p.iwa_lod < p.owa_lod:
        raise InputError(f"yields.iwa_lod, owa_lod = {p.iwa_lod}, {p.owa_lod}: need "
                         "0 < IWA < OWA")
    if not 0 < p.eta_earth <= 1:
        raise InputError(f"yields.eta_earth = {p.eta_earth} must be in (0, 1]")
    if p.min_visits < 1:
        raise InputError(f"yields.min_visits = {p.min_visits} must be >= 1")
    if p.time_grid_points < 4:
        raise InputError(f"yields.time_grid_points = {p.time_grid_points} must be >= 4")
    if p.time_grid_min_s >= p.max_single_observation_s:
        raise InputError(f"yields.time_grid_min_s = {p.time_grid_min_s} must be below "
                         f"max_single_observation_s = {p.max_single_observation_s}")
