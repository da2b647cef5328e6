"""Physical constants and every default of the package, each with its source.

This is the one place where numbers live. Sections follow the data flow; the parameter
groups are frozen dataclasses so that a configuration is an immutable value that can be
hashed into cache keys (see :mod:`yieldao.config` for TOML loading and overrides).

Sources
-------
[P22]  Potier et al. 2022, "Adaptive optics performance of a simulated coronagraph
       instrument on a large, segmented space telescope in steady state" (the reference
       paper): Table 1 (label ``table:modeParams``), Table 2 (``table:TelescopeParameters``)
       and the text of sections 2-4.
[L19]  LUVOIR final report (2019): LUVOIR-A aperture (120 segments, 1.2225 m flat to flat,
       6 mm gaps, 15 m circumscribed, 13.5 m inscribed).
[S14]  Stark et al. 2014, ApJ 795, 122 (AYO); [S15] Stark et al. 2015, ApJ 808, 149;
[S19]  Stark et al. 2019, JATIS 5, 024009 (exoEarth yield assumptions).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError

# --------------------------------------------------------------------------- constants
SPEED_OF_LIGHT_M_S = 299_792_458.0
PLANCK_J_S = 6.626_070_15e-34
AU_M = 1.495_978_707e11
PARSEC_M = 3.085_677_581_491_367e16
EARTH_RADIUS_M = 6.371e6
SOLAR_RADIUS_M = 6.957e8
ARCSEC_PER_RAD = 206_264.806_247_096_36
MAS_PER_RAD = ARCSEC_PER_RAD * 1e3
SECONDS_PER_YEAR = 365.25 * 86400.0
SECONDS_PER_DAY = 86400.0

PM = 1e-12  # metres per picometre
#: LUVOIR-A circumscribed and inscribed pupil diameters [m] (Table 2).
LUVOIR_A_DIAMETER_M = 15.0
LUVOIR_A_INSCRIBED_M = 13.5
#: Photon flux density of a V = 0 (Vega) star [ph m^-2 s^-1 nm^-1] ([P22] Table 2).
VEGA_PHOTON_FLUX_PH_M2_S_NM = 1.0e8
#: Dark-hole inner and outer working angles [lambda/D] ([P22] section 4.2: 3.5-12).
DARK_HOLE_IWA_LOD = 3.5
DARK_HOLE_OWA_LOD = 12.0
NM = 1e-9   # metres per nanometre

# --------------------------------------------------------------------------- Table 1
#: Paper Table 1 [P22]: (series, mode, RMS OPD [pm], % of variance, RMS |dE|^2 in the dark
#: hole at the central wavelength for 10 pm RMS of the mode, x 1e10). Copied from the
#: paper so that users do not need the reference folder.
TABLE1 = (
    ("A", 1, 2.0, 39.8, 0.1), ("A", 2, 1.4, 18.9, 0.2), ("A", 3, 0.9, 7.9, 0.1),
    ("A", 4, 0.9, 7.1, 0.2), ("A", 5, 0.8, 6.7, 0.3), ("A", 6, 0.6, 3.0, 0.2),
    ("A", 7, 0.5, 2.8, 0.9), ("A", 8, 0.4, 1.9, 0.3), ("A", 9, 0.4, 1.7, 0.4),
    ("A", 10, 0.4, 1.4, 0.2),
    ("B", 1, 6.3, 41.0, 1.0), ("B", 2, 5.1, 26.1, 0.0), ("B", 3, 2.9, 8.9, 0.9),
    ("B", 4, 2.7, 7.6, 0.1), ("B", 5, 2.2, 4.8, 0.1), ("B", 6, 1.9, 3.5, 0.1),
    ("B", 7, 1.5, 2.4, 0.2), ("B", 8, 1.3, 1.8, 0.3), ("B", 9, 0.9, 0.9, 0.2),
    ("B", 10, 0.7, 0.5, 0.2),
    ("C", 1, 73.7, 41.9, 0.2), ("C", 2, 59.2, 27.0, 0.9), ("C", 3, 29.4, 6.7, 0.7),
    ("C", 4, 28.9, 6.4, 0.4), ("C", 5, 25.2, 4.9, 0.1), ("C", 6, 21.2, 3.5, 0.1),
    ("C", 7, 18.7, 2.7, 0.2), ("C", 8, 16.7, 2.1, 0.2), ("C", 9, 12.4, 1.2, 0.2),
    ("C", 10, 10.3, 0.8, 0.2),
)

#: Total RMS OPD of each series [pm] ([P22] section 2.1 and 4.4).
SERIES_TOTAL_RMS_PM = {"A": 3.2, "B": 9.9, "C": 114.0, "random": 110.0}

# --- the stability-by-telescope study (issue 30, ``yieldao stability``; beyond the paper)
#: Series shapes it scales (Table 1's B and C families, drawn on each telescope).
STABILITY_SHAPES = ("B", "C")
#: RMS scale factors k of the series (B: 0.99-29.7 pm, C: 11.4-342 pm).
STABILITY_SCALES = (0.1, 0.3, 1.0, 3.0)
#: Fractions of a telescope's own stable yield a requirement keeps.
STABILITY_TARGETS = (0.9, 0.5)
#: Noise floor of the study (fraction of the raw contrast): the paper's 1/10 case.
STABILITY_FLOOR = 0.1

#: Number of PCA modes controlled by the AO loop per series ([P22] sections 2.2, 4.4, app. C).
CONTROLLED_MODES = {"A": 10, "B": 8, "C": 20, "random": 40}

SERIES_NAMES = ("A", "B", "C", "random")


def table1_rows(series: str):
    """Rows of :data:`TABLE1` for one series, as (mode, opd_pm, var_pct, dE2_1e10)."""
    return [row[1:] for row in TABLE1 if row[0] == series]


def table1_dynamic_contrast(series: str) -> float:
    """Open-loop dynamic contrast of ``series`` implied by Table 1 alone:
    ``sum_i (sigma_i / 10 pm)^2 |dE_i|^2(10 pm)`` over its ten modes (the long-exposure
    formula of app. ``long_exp_contrast``, |dE|^2 quadratic in the OPD). Series B: 5.0e-11,
    C: 5.5e-9."""
    return float(sum((opd / 10.0) ** 2 * de2 * 1e-10 for _, opd, _, de2 in table1_rows(series)))


# --------------------------------------------------------------------------- parameters
#: Allowed values of the string keys (default first where it matters).
WFS_NOISE_MODELS = ("zernike", "ideal")
PIXEL_NOISE_MODELS = ("flat", "reference_intensity")
PSD_EXTRAPOLATIONS = ("zero", "powerlaw")
CORE_DEFINITIONS = ("aperture", "halfmax")
DESIGN_OBJECTIVES = ("peak", "transmission")
DESIGN_SOLVERS = ("HIGHS", "CLARABEL")
SURVEY_MODELS = ("single-visit", "dynamic")
EXOZODI_DISTANCES = ("orbit", "projected")
NOISE_FLOOR_REFERENCES = ("planet-core", "stellar-leakage")
COUNT_RULES = ("detected", "characterisable")
TIME_AXES = ("auto", "first", "last")


@dataclass(frozen=True)
class TelescopeParams:
    """A segmented telescope: LUVOIR-A [L19] and the photometric assumptions of [P22]
    Table 2 by default; other apertures are :data:`TELESCOPE_PRESETS` (``yieldao
    telescopes`` lists them).

    The primary is a hexagonal lattice of flat-top hexagonal segments
    (``segment_flat_to_flat_m`` wide, ``segment_gap_m`` apart) out to ``segment_rings``
    rings around a centre position; ``central_segment`` keeps the centre position (an
    off-axis, unobscured primary) or leaves it out (on-axis: the secondary's shadow), and
    ``corner_segments`` keeps the six corners of the outer ring. ``circumscribed_diameter_m``
    is the width of the pupil array (the D of lambda/D).
    """

    circumscribed_diameter_m: float = LUVOIR_A_DIAMETER_M
    inscribed_diameter_m: float = LUVOIR_A_INSCRIBED_M
    #: Diameter used for WFS photometry in [P22] Table 2 (between inscribed and circumscribed).
    photometric_diameter_m: float = 14.0
    segment_flat_to_flat_m: float = 1.2225
    segment_gap_m: float = 0.006
    segment_rings: int = 6
    n_segments: int = 120
    #: Optical transmission from the primary to the WFS, QE included [P22] Table 2.
    throughput_to_wfs: float = 0.3
    #: Name of the aperture (the pupil's label) and the source of its geometry.
    name: str = "LUVOIR-A"
    central_segment: bool = False
    corner_segments: bool = False
    #: Off-axis (unobscured, no secondary supports in the beam) or on-axis.
    off_axis: bool = False
    source: str = "LUVOIR final report (2019), LUVOIR-A: 120 segments, 1.2225 m, 6 mm gaps"
    #: A user's pupil (``--telescope FILE``): the FITS file
    #: (:func:`yieldao.wavefront.pupil.read_pupil_fits`) and the SHA-256 of its bytes, so
    #: that a product keyed by the telescope changes when the file does. Empty: the
    #: hexagonal layout above. :func:`yieldao.wavefront.pupil.telescope_from_pupil_file`
    #: fills every other field from the file.
    pupil_file: str = ""
    pupil_sha256: str = ""


@dataclass(frozen=True)
class WFSParams:
    """Zernike wavefront sensor and its detector ([P22] Table 2, app. WFSphotonnoise)."""

    central_wavelength_m: float = 545e-9
    bandwidth_fraction: float = 0.20
    read_noise_e: float = 1.0
    #: Photon flux of a V = 0 (Vega) star [ph m^-2 s^-1 nm^-1] [P22] Table 2.
    vega_photon_flux_ph_m2_s_nm: float = VEGA_PHOTON_FLUX_PH_M2_S_NM
    pixels_across_pupil: int = 64
    pixels_sweep: tuple = (8, 16, 32, 64, 128)
    #: ZWFS sensitivity in Guyon's (2005) convention sigma_phi = beta / sqrt(N_ph);
    #: rounded to 1 in [P22] section 3.1.
    beta: float = 1.0
    #: Diameter of the Zernike dot in lambda/D (the classical choice ~1.06 lambda/D).
    zernike_dot_diameter_lod: float = 1.06
    zernike_phase_shift_rad: float = 1.5707963267948966
    #: WFS noise model of the AO and contrast stages: "zernike" (default: linear Zernike
    #: WFS of the modes behind the coronagraph's apodizer, the paper's Fig. 17 set-up,
    #: 7-16x the ideal noise variance for B) or "ideal" (beta / sqrt(N_ph) per mode, the
    #: sensitivity stated in section 3.2). Measured on the paper's AO claims (issue 11,
    #: no high-pass, no extrapolation): "zernike" gives B integrator halving at V = -2.0
    #: (paper -2.3), predictive helping for V < 7.5 (paper 8), C predictive 26.8 pm at
    #: V = 0 (paper 30); "ideal" gives +0.5, 10 and 17.3 pm. The paper's results therefore
    #: reflect a sensor noisier than beta = 1, and "zernike" is the default.
    noise_model: str = "zernike"
    #: Photon noise of the Zernike WFS pixels: "flat" (default, the paper's appendix
    #: assumption: "the incoming noise is assumed identical on all pixels", at the mean
    #: flux per pixel) or "reference_intensity" (our option: each pixel's photon noise
    #: follows the ZWFS reference intensity; read noise stays uniform). Measured with the
    #: per-pixel Monte-Carlo (tests/test_wfs_noise_montecarlo.py), photon-limited: 0.55x
    #: the flat variance without apodizer, 1.1-1.4x with the default apodizer.
    pixel_noise: str = "flat"


#: Telescope presets (``--telescope NAME``; ``yieldao telescopes`` lists them), each with
#: the source of its geometry. For the off-axis cases the array width (circumscribed
#: diameter) is the smallest centred circle holding every segment vertex, rounded up to
#: the mm, and the inscribed diameter the largest centred circle inside the segments
#: (gaps bridged), both computed from the segment layout -- ``tests/test_telescopes.py``
#: recomputes them, and the collecting areas, from the pupils. The photometric diameter
#: is the one of the segments' area (LUVOIR-A keeps the paper's 14 m, Table 2).
TELESCOPE_PRESETS = {
    "luvoir-a": TelescopeParams(),
    "luvoir-b": TelescopeParams(
        name="LUVOIR-B", circumscribed_diameter_m=8.0, inscribed_diameter_m=6.7,
        photometric_diameter_m=7.437, segment_flat_to_flat_m=0.955, segment_gap_m=0.006,
        segment_rings=4, n_segments=55, central_segment=True, corner_segments=False,
        off_axis=True,
        source="LUVOIR final report (2019), LUVOIR-B: 8 m off-axis, 55 hexagonal segments "
               "0.955 m flat to flat, 6 mm gaps, 6.7 m inscribed"),
    "hwo-eac1-like": TelescopeParams(
        name="HWO EAC1-like", circumscribed_diameter_m=7.870, inscribed_diameter_m=6.515,
        photometric_diameter_m=7.135, segment_flat_to_flat_m=1.5588, segment_gap_m=0.006,
        segment_rings=2, n_segments=19, central_segment=True, corner_segments=True,
        off_axis=True,
        source="parametric, after the HWO TAG's EAC1 (19 hexagonal segments of 1.8 m, "
               "off-axis; JPL dataverse doi:10.48577/jpl.PA69AT), 1.8 m read as corner to "
               "corner (1.5588 m flat to flat); 6 mm gaps assumed"),
    "hwo-37-hex": TelescopeParams(
        name="HWO 37-hex", circumscribed_diameter_m=7.306, inscribed_diameter_m=6.010,
        photometric_diameter_m=6.611, segment_flat_to_flat_m=1.035, segment_gap_m=0.006,
        segment_rings=3, n_segments=37, central_segment=True, corner_segments=True,
        off_axis=True,
        source="parametric: an off-axis HWO-class primary of 37 hexagonal segments, 1.035 m "
               "flat to flat, 6 mm gaps, 6.0 m inscribed"),
}


#: The package's stability margins (gain margin, phase margin [deg]): the named option
#: beside the paper's stability-only constraint, and the re-optimisation of the
#: controllers the exact sampled-data check rejects (``LoopParams``).
STABILITY_MARGINS = (2.5, 45.0)


@dataclass(frozen=True)
class LoopParams:
    """AO temporal model ([P22] section 3 and app. AO_loop_TF)."""

    rates_hz: tuple = (100.0, 1000.0)
    pure_delay_frames: float = 1.0
    predictive_p: int = 2
    predictive_q: int = 2
    magnitude_min: float = -4.0
    magnitude_max: float = 11.0
    magnitude_step: float = 0.5
    #: Search strategy of the predictive optimiser (yieldao.ao.optimize.optimize_predictive;
    #: our choice, beyond the paper; issue 11). ``predictive_coefficient_bound``: half-width
    #: of the coefficient box, ``a_0 in [0, bound]``, the other coefficients in
    #: ``[-bound, bound]`` (default 1: the paper's section 4.1.2 box; 2.5 admits two poles
    #: near z = 1, ``b_1 ~ 2, b_2 ~ -1``, which the paper's box excludes).
    #: ``predictive_pole_starts``: controllers drawn in pole-zero form (poles in
    #: [0.5, 1), zeros in (-1, 1)) added to the global sample (default 0: none).
    predictive_coefficient_bound: float = 1.0
    predictive_pole_starts: int = 0
    #: Minimum stability margins for any controller the optimisers return. Default: the
    #: paper's constraints, closed-loop stability only (section 4.1.2, eqs. 9, 27: the
    #: coefficient box and stability; gain margin >= 1 and phase margin >= 0 hold for
    #: every stable loop of these plants). The package's former margins, gain margin >=
    #: 2.5 and phase margin >= 45 deg, are a named option shown beside in the report
    #: (``STABILITY_MARGINS``) and the fallback of ``exact_check_tolerance``.
    min_gain_margin: float = 1.0
    min_phase_margin_deg: float = 0.0
    #: Every optimised controller is scored with the exact sampled-data model too
    #: (yieldao.ao.bound.sampled_data_residual_parts: aliasing and the DAC hold that the
    #: paper's hybrid model approximates). Where the exact variance exceeds the hybrid one
    #: by more than this fraction (or the sampled-data loop is unstable), the optimiser
    #: may have exploited the hybrid model's optimism near instability: for that
    #: (magnitude, mode) the exact cost decides between it and the optimum under
    #: ``STABILITY_MARGINS``, and its residual is the exact variance. None: no check.
    exact_check_tolerance: float | None = 0.05
    #: Treatment of the input PSD above the data's Nyquist frequency (200 Hz for the
    #: paper's 400 Hz series) when the loop Nyquist is higher: "zero" (default, the
    #: paper's data stop at 200 Hz and its residuals integrate them only) or "powerlaw"
    #: (option: continue the top octave's power law; ~1.6 pm more for C at V = -4, 1 kHz).
    psd_extrapolation: str = "zero"
    #: Relative width of the logarithmic frequency bins used by the AO optimisers (our
    #: choice, see yieldao.ao.optimize.evaluation_grid; 0 = full PSD grid).
    frequency_resolution: float = 0.01

    def magnitude_grid(self) -> np.ndarray:
        """Guide-star V magnitudes ``magnitude_min, +step, ..., magnitude_max`` (end
        inclusive): the one grid every stage and the demo evaluate on."""
        if not self.magnitude_step > 0 or self.magnitude_max < self.magnitude_min:
            raise InputError(
                f"loop.magnitude_step = {self.magnitude_step!r} must be > 0 and "
                f"loop.magnitude_max = {self.magnitude_max!r} >= loop.magnitude_min = "
                f"{self.magnitude_min!r}")
        return magnitude_range(self.magnitude_min, self.magnitude_max, self.magnitude_step)


def magnitude_range(start: float, stop: float, step: float) -> np.ndarray:
    """``start, start + step, ..., stop`` (end inclusive to 1e-9 of a step); the caller
    checks ``step > 0`` and ``stop >= start``."""
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    return start + step * np.arange(n)


def parse_magnitudes(text: str) -> np.ndarray:
    """``"-4:11:0.5"`` -> [-4, -3.5, ..., 11] (end inclusive, :func:`magnitude_range`);
    ``"0,3,5"`` -> [0, 3, 5]."""
    try:
        if ":" in text:
            lo, hi, step = (float(v) for v in text.split(":"))
            if step <= 0 or hi < lo:
                raise ValueError
            return magnitude_range(lo, hi, step)
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise InputError(f"magnitudes = {text!r} must be 'start:stop:step' (step > 0, stop >= "
                         "start) or a comma-separated list") from None


@dataclass(frozen=True)
class CoronagraphParams:
    """LUVOIR-A narrow-field APLC ([P22] section 2.3, Table 2)."""

    band_center_m: float = 550e-9
    #: Band of the contrast computation: the paper's 20 % (Table 2), with the shipped 20 %
    #: design ``aplc_apodizer_20pct_lit.fits`` (issue 25: designed on a 1024-px
    #: area-exact pupil and verified at 2048 px; static dark-hole mean 6.9e-11 at 1024 px
    #: and 7.4e-11 at 2048 px over 20 % at 9 wavelengths, core throughput 0.229 at 10
    #: lambda/D; record in ``yieldao/data/aplc_apodizer_20pct_lit.md``). Other shipped
    #: designs (``design_default.RECIPES``): ``aplc_apodizer_20pct_lyot80.fits`` (the
    #: paper's mask, Lyot stop 12 % / 80 %: 8.2e-11, core throughput 0.091) and
    #: ``aplc_apodizer_10pct.fits`` (the paper's geometry over 10 %: 3.4e-11, 0.079);
    #: ``yieldao.coronagraph.design_default.design_params(name)`` gives their settings.
    bandwidth_fraction: float = 0.20
    #: Wavelengths over the band (ends included): 2.5 % steps, as 5 over the 10 % band;
    #: 9 samples the 20 % band between the design's 7 wavelengths (an honest measure).
    n_wavelengths: int = 9
    #: Apodizer: a shipped design's package-data name (records in ``yieldao/data/*.md``)
    #: or a FITS path. A shipped design refuses a Lyot stop or mask other than its own.
    apodizer: str = "aplc_apodizer_20pct_lit.fits"
    #: Occulting-mask radius [mas]. Paper (Table 2, section 2.3): 26.5 mas = 3.50 lambda/D
    #: at 550 nm on 15 m, with a Lyot stop of 12 % / 98.2 %. That geometry does not reach
    #: the paper's dark hole over its 20 % band in the converged LP (issue 25, designs on
    #: 1024 px verified at 2048 px): bound 2.5e-10 per pixel -> zero transmission with 64
    #: x 64 apodizer cells, core throughput 1e-4 with 128 x 128; bound 1e-9 -> mean 4.7e-10
    #: at core throughput 0.003 -- the paper's statements "26.5 mas, 12 % / 98.2 %, 20 %
    #: band" and a ~1e-10 dark hole (its Figs. 10-13) cannot both hold for this family
    #: (STScI's finalized LUVOIR-A designs use that geometry for a 10 % band only; trial by
    #: trial: ``yieldao/data/aplc_design_search.md``). The
    #: default is the literature's 18-20 % geometry (STScI, aplc_optimization
    #: ``finalized_designs/LUVOIR``): mask 3.82 lambda/D = 28.92 mas, Lyot stop 19.5 % /
    #: 96.5 % (inner working angle 4.0 lambda/D at half the maximum core throughput).
    fpm_radius_mas: float = 28.92
    #: Lyot stop inner / outer diameter as fractions of ``lyot_reference_diameter_m``
    #: (paper: 12 % / 98.2 %; default 19.5 % / 96.5 %, see ``fpm_radius_mas``).
    lyot_inner_fraction: float = 0.195
    lyot_outer_fraction: float = 0.965
    #: Diameter the Lyot-stop fractions refer to [m]: the inscribed diameter, as in the
    #: STScI LUVOIR-A APLC designs (aplc-optimization, ``lyot_ref_diam = 13.5``).
    lyot_reference_diameter_m: float = 13.5
    dark_hole_inner_lod: float = DARK_HOLE_IWA_LOD
    dark_hole_outer_lod: float = DARK_HOLE_OWA_LOD
    # --- compact-model numerics (paper silent; choices documented in yieldao.coronagraph.aplc)
    #: Pixels across the pupil of the model of the static field E0 (the unaberrated dark
    #: hole, a cancellation to ~1e-5 in amplitude): the grid where the shipped design is
    #: converged (its dark-hole mean moves by 1.09x at twice the sampling, 1.12x with the
    #: image sampled twice as finely too; issue 25).
    pupil_npix: int = 1024
    #: Pixels across the pupil of the model of the mode field changes dE_i and of the
    #: off-axis photometry (throughput curves, yield-input packages): these are not
    #: cancellations and are converged on the series' own 128 px (default design: B's
    #: 10-mode open-loop dynamic term 2.375e-11 at 128 px, 2.361e-11 at 256, 2.356e-11 at
    #: 1024; core throughput at 10 lambda/D 0.22887 at every N from 128 to 2048;
    #: studies/coronagraph_convergence.py). Modes are resampled onto it by area weighting.
    sensitivity_pupil_npix: int = 128
    #: Science-image sampling [px per lambda0/D] and half-width [lambda0/D] (covers the 12
    #: lambda/D OWA with margin; 3 px per lambda/D > Nyquist for intensities).
    image_sampling_px_per_lod: float = 3.0
    image_half_width_lod: float = 13.0
    #: Sampling of the occulting-mask plane [px per lambda0/D] (Babinet/Soummer trick,
    #: Soummer et al. 2007); the mask's pixels hold their exact open-area fraction.
    fpm_sampling_px_per_lod: float = 12.0
    #: Photometric core for throughput: "aperture" (radius below, AYO habit, Stark et al.
    #: 2014 use 0.7 lambda/D) or "halfmax" (pixels above half the off-axis PSF peak).
    core_definition: str = "aperture"
    core_radius_lod: float = 0.7
    throughput_max_separation_lod: float = 16.0
    throughput_step_lod: float = 0.25
    # --- apodizer LP design (Zimmerman et al. 2016 formulation; sizes measured in
    # benchmarks/coronagraph.py). Recipe of the shipped default (design_default
    # RECIPES["20pct-lit"], compared in studies/apodizer_design_search.py): 20 % band, 7
    # wavelengths, per-pixel bound 1.8e-10 (the dark-hole mean lands at ~0.4 of the bound
    # over 9 wavelengths; 2.2e-10 gave 8.8e-11 at 3 px per lambda/D but 1.0e-10 at 12),
    # objective sum(P A L), 64 x 64 cells, constraints on 1024 px.
    design_bandwidth_fraction: float = 0.20
    design_n_wavelengths: int = 7
    #: Pixels across the pupil on which the LP's constraints are computed (exact
    #: propagation of each apodizer cell; the design is then verified at twice this).
    design_pupil_npix: int = 1024
    #: Apodizer cells across the pupil (the LP's variables; one quadrant with "xy"
    #: symmetry: 752 variables for 64 cells). The apodizer is piecewise constant on them.
    design_apodizer_npix: int = 64
    #: Segment-gap padding of the design pupil (:func:`yieldao.wavefront.make_luvoir_a_pupil`;
    #: 1 = the true 6 mm gaps). The model is always evaluated on the true pupil.
    design_gap_padding: float = 1.0
    #: Per-pixel bound c on |E / peak|^2 at the design wavelengths (STScI: 1e-10).
    design_contrast: float = 1.8e-10
    #: LP objective: "peak" (Lyot-transmitted peak amplitude) or "transmission" (sum P A).
    design_objective: str = "peak"
    design_image_sampling_px_per_lod: float = 2.0
    design_solver: str = "HIGHS"


@dataclass(frozen=True)
class SeriesParams:
    """Wavefront time series ([P22] section 2.1)."""

    n_pixels: int = 128
    n_frames: int = 8000
    sample_rate_hz: float = 400.0
    #: High-pass cut-off of the synthetic series [Hz]; 0 = none (default). [P22] section
    #: 2.1: "we ignore dynamic aberrations at temporal frequencies <~ 1 Hz because we
    #: expect those to be mitigated ..." -- but its Table 1 variances and AO results are
    #: those of its full series. A Butterworth high-pass applied *before* the Table 1
    #: calibration moves the power-law continuum above 1 Hz. Measured
    #: (studies/low_frequency_content.py, issue 27; B / C variance below 1 Hz 63 / 31 %
    #: without, 18 / 8 % at order 2, 10 / 3 % at order 8): the high-pass brings B's
    #: integrator claims near the paper's (halves sigma at V = -2 against -2.3; helps for
    #: V < 3.5 against 1) and C at V = 0 to 28.8 pm (paper 30), but doubles C at V = -4
    #: (20.7 pm against the paper's 10, on which its LGS yield claims rest) and moves B's
    #: predictive claim from 8.5 to 5.5 (paper 8). No low-frequency content gives all of
    #: them; the default keeps the series whole, the high-pass stays an option
    #: (:mod:`yieldao.wavefront.synthetic`).
    highpass_hz: float = 0.0
    highpass_order: int = 2
    #: PCA modes kept per series (section 2.2)
    n_modes: int = 50
    #: ... and of the random-segment series (section 4.4), whose 40 controlled modes need
    #: more: its spectrum is nearly flat (120 independent pistons), so the randomized PCA
    #: (:func:`yieldao.wavefront.pca.pca_decompose`) converges slowly on its 30th-50th
    #: modes. Measured on the seed-0 series against a converged PCA (80 extra vectors, 12
    #: power iterations): the first-40-mode subspace is off by sum(sin^2) = 0.10 with 60
    #: modes and 0.28 with 50 (mode 35: 1 - overlap = 0.020 against 0.070); the variance in
    #: 40 modes is 64.11 % and 64.09 % (converged 64.15 %).
    n_modes_random: int = 60
    #: Series given as a file: its frame rate [Hz] when the file does not carry it (FITS
    #: header, npz key), and the position of its time axis ("auto": the axis that is not
    #: one of two equal ones; "first", "last"). CLI: ``--frame-rate``, ``--time-axis``.
    file_frame_rate_hz: float | None = None
    file_time_axis: str = "auto"
    #: A file that states its own frame rate and a ``file_frame_rate_hz`` that differs from
    #: it: an error (false), or the given rate replaces the file's (true; e.g. a header
    #: known to be wrong). CLI: ``--override-frame-rate``.
    file_frame_rate_override: bool = False

    def pca_modes(self, name: str) -> int:
        """PCA modes of the series ``name``: ``n_modes_random`` for "random" (at least
        ``n_modes``), ``n_modes`` for the others and for files. Every stage decomposing a
        series asks this, so that a demo decomposes each series once."""
        if name == "random":
            return max(self.n_modes, self.n_modes_random)
        return self.n_modes


@dataclass(frozen=True)
class YieldParams:
    """AYO-style exoEarth yield assumptions ([P22] section 4.3; [S14], [S15], [S19])."""

    eta_earth: float = 0.24
    geometric_albedo: float = 0.2
    #: EEC inner/outer semi-major axis at 1 L_sun [AU] and radius range [R_earth] [S19].
    hz_inner_au: float = 0.95
    hz_outer_au: float = 1.67
    radius_min_coeff_rearth: float = 0.8   # R_min = 0.8 a^-1/2 (a in AU, Earth-equivalent)
    radius_max_rearth: float = 1.4
    detection_snr: float = 7.0
    detection_wavelength_m: float = 550e-9
    #: Detection band width / wavelength. None (default) = the contrast map's band (the
    #: photometry must belong to the coronagraph that made the map); the paper states
    #: 20 %. A value that differs from the map's is an error unless allow_map_mismatch.
    detection_bandwidth_fraction: float | None = None
    characterisation_wavelength_m: float = 950e-9
    characterisation_resolution: float = 70.0
    characterisation_snr: float = 10.0
    min_visits: int = 6
    mission_time_yr: float = 2.0
    max_single_observation_s: float = 2 * 30.4375 * 86400.0
    noise_floor_fractions: tuple = (0.5, 0.1)
    zodi_mag_arcsec2: float = 23.0
    exozodi_zodis: float = 3.0
    #: Monte-Carlo EECs drawn per star: 1000, the demo's, the stability study's and the
    #: command line's (the yield's Monte-Carlo error, ``mc_error_eecs``, is ~0.1 % of the
    #: demo's stable yield at this size, and the demo's 32.32 EECs of LUVOIR-B are 32.50
    #: at 10^4); 10^4, the paper's AYO size, with ``--planets 10000`` / ``demo --full``.
    n_planets_per_star: int = 1_000
    telescope_diameter_m: float = LUVOIR_A_DIAMETER_M
    iwa_lod: float = DARK_HOLE_IWA_LOD
    owa_lod: float = DARK_HOLE_OWA_LOD
    # --- yield engine (yieldao.yields); [S14] sec. 2-3, [S19] Table 3 unless stated
    #: Photon collecting area [m^2]. None (default) = the contrast map's, i.e. of the pupil
    #: its coronagraph model propagated (~153 m^2 for the strut-free LUVOIR-A pupil);
    #: LUVOIR-A's quoted area is 135 m^2 [L19]. A value that differs from the map's is an
    #: error unless allow_map_mismatch. (The stellar leakage uses the map's own
    #: unocculted coronagraphic peak, never A / D^2.)
    collecting_area_m2: float | None = None
    #: Accept detection band, collecting area or diameter that differ from the map's
    #: (an explicit override, e.g. for the AYO ladder study; CLI --allow-map-mismatch).
    allow_map_mismatch: bool = False
    #: Photon flux density of a V = 0 star at 550 nm [ph m^-2 s^-1 nm^-1] ([P22] Table 2).
    vega_photon_flux_ph_m2_s_nm: float = VEGA_PHOTON_FLUX_PH_M2_S_NM
    #: End-to-end optical throughput excluding the coronagraph core throughput and QE
    #: (LUVOIR-A ECLIPS-like coatings, [L19]).
    optics_throughput: float = 0.35
    #: Detector (EMCCD, photon counting) [S19]: QE, dark, clock-induced charge, read noise.
    quantum_efficiency: float = 0.9
    dark_current_e_pix_s: float = 3.0e-5
    cic_e_pix_frame: float = 1.3e-3
    read_noise_e_pix: float = 0.0
    frame_time_s: float = 1000.0
    #: Detector pixels per (lambda/D)^2 of photometric core: Nyquist imaging (0.5 lambda/D
    #: pixels) for detection; IFS with Nyquist lenslets and 2 pixels per spectral element
    #: per lenslet for characterisation (choice, after [S19] sec. 2).
    detection_pixels_per_lod2: float = 4.0
    characterisation_pixels_per_lod2: float = 8.0
    #: V surface brightness of 1 zodi of exozodi at the EEID of a solar twin [mag/arcsec^2]
    #: [S14] eq. 8; absolute V magnitude and Teff of the Sun.
    exozodi_mag_arcsec2_per_zodi: float = 22.0
    sun_abs_v_mag: float = 4.83
    sun_teff_k: float = 5778.0
    #: The noise-floor fractions are 5-sigma values ([P22] sec. 4.3): sigma = f C / 5.
    noise_floor_sigma: float = 5.0
    #: AYO conventions as named choices (issue 26; their yield effects are rungs of
    #: studies/yield_ladder.py). ``exozodi_distance``: the exozodi surface brightness at
    #: the planet scales as r^-2 with r its "orbit" radius ([S14] eq. 8, as EXOSIMS's
    #: Stark zodi model; default) or its "projected" separation (pyEDITH's convention).
    #: ``noise_floor_reference``: the 1-sigma floor f C / 5 is a flux ratio measured
    #: in the "planet-core" (f C / 5 x the planet's core counts per unit flux ratio;
    #: default, the paper's "minimally detectable planet-to-star flux ratio") or a
    #: fraction of the "stellar-leakage" counts in the aperture (f / 5 x CR_leak, as
    #: EXOSIMS's ppFact). ``count_rule``: the yield counts EECs "detected" at S/N 7 (the
    #: paper's definition, sec. 4.3; default) or only those also "characterisable" at
    #: their detection epoch (950 nm spectrum within the IWA-OWA, the floor and 2 months).
    exozodi_distance: str = "orbit"
    noise_floor_reference: str = "planet-core"
    count_rule: str = "detected"
    #: Dynamic contrast scales as (lambda_ref / lambda)^this at another wavelength (the
    #: phase of a fixed OPD goes as 1/lambda); the static part is kept in lambda/D.
    dynamic_contrast_lambda_power: float = 2.0
    #: Overheads per observation: fixed (slew, settle, dark-hole touch-up) and a
    #: multiplicative factor on the exposure (wavefront control) [S19] sec. 2.
    overhead_fixed_s: float = 3600.0
    overhead_multiplier: float = 1.1
    #: Per-visit exposure grid of the completeness curves [s] (log-spaced, up to the
    #: maximum single observation).
    time_grid_min_s: float = 10.0
    time_grid_points: int = 64
    #: Total time allowed on one star (detections + characterisation) [s]; inf = no cap.
    max_time_per_star_s: float = float("inf")
    #: Exclude stars with a known companion closer than this [arcsec] ([S19], [L19]).
    exclude_binaries_within_arcsec: float = 10.0
    #: Survey model of the completeness (issue 26): "dynamic" (default) -- cumulative
    #: completeness over revisits, each planet followed on its Keplerian orbit and
    #: counted at its first detection, the number of visits, their delay and the
    #: exposure per visit chosen per star by the optimiser (AYO with revisits, Stark et
    #: al. 2015; the paper, sec. 4.3: AYO "optimizes the target selection, exposure time,
    #: and cadence"; yieldao.yields.revisits) -- or "single-visit", the documented lower
    #: case: ``min_visits`` visits charged, only the first can detect
    #: (yieldao.yields.completeness.completeness_curves).
    survey_model: str = "dynamic"
    #: Single-visit model only: orbital phases at which each EEC may be detected, 1 =
    #: the first visit only; ``min_visits`` = any of the visits at independent uniform
    #: phases (an over-credit of revisits less than an orbit apart, kept for comparison).
    detection_epochs: int = 1
    #: Dynamic completeness: phases per orbit of the table each visit's phase is read
    #: from (nearest sample; 24 is within 0.2 % of 96 in stable yield), visits per star
    #: from ``min_visits`` to ``max_visits`` (8: within 0.05 % of 15), the delays between
    #: visits to choose from [yr] (eight: 0.7 % above five, 3.7 % above 0.2 yr alone), and
    #: the calendar span all visits of a star must fit in [yr] (LUVOIR's 5-year primary
    #: mission; the paper's 2 years are observing time, overheads included). Measured on
    #: the example map, 1000 EECs per star (CHANGELOG, issue 26).
    orbit_phase_samples: int = 24
    max_visits: int = 8
    revisit_delays_yr: tuple = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8)
    survey_span_yr: float = 5.0
    #: Dynamic completeness: exposure of the revisits over the first visit's, the values
    #: the optimiser may choose from (1,) = equal exposures (AYO optimises each visit's
    #: exposure; the ladder's side rows measure what more ratios gain).
    revisit_exposure_ratios: tuple = (1.0,)
    #: Seed of the Monte Carlo planet population.
    seed: int = 20220613


@dataclass(frozen=True)
class Config:
    """All parameter groups; ``Config()`` is the paper's configuration."""

    telescope: TelescopeParams = field(default_factory=TelescopeParams)
    wfs: WFSParams = field(default_factory=WFSParams)
    loop: LoopParams = field(default_factory=LoopParams)
    coronagraph: CoronagraphParams = field(default_factory=CoronagraphParams)
    series: SeriesParams = field(default_factory=SeriesParams)
    yields: YieldParams = field(default_factory=YieldParams)


# --------------------------------------------------------------------------- allowed ranges
@dataclass(frozen=True)
class Range:
    """Allowed values of a numeric configuration key: finite, between ``lo`` and ``hi``
    (open or closed ends; None = unbounded), or also +inf when ``inf_ok``. Lists are
    checked element by element. :func:`yieldao.config.validate_config` applies them."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    inf_ok: bool = False

    def __contains__(self, v) -> bool:
        if v is None or isinstance(v, bool):
            return False
        v = float(v)
        if np.isnan(v) or (np.isinf(v) and not (self.inf_ok and v > 0)):
            return False
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return False
        return self.hi is None or not (v > self.hi or (self.hi_open and v == self.hi))

    def __str__(self) -> str:
        if self.lo is not None and self.hi is not None:
            return (f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}"
                    f"{')' if self.hi_open else ']'}")
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}" + (
                " (inf allowed)" if self.inf_ok else "")
        if self.hi is not None:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return "finite"


#: The largest pupil array any stage renders or propagates [px]: 4096 is twice the
#: 2048-px check of the default design, the finest grid the coronagraph convergence was
#: measured on (one 4096^2 complex128 field is 256 MiB, a band of them several GiB).
MAX_PUPIL_NPIX = 4096
#: The allowed values of a pupil-size key; the apodizer design's is verified at twice
#: its own (:func:`yieldao.coronagraph.design_default.verify_design`), so half the largest.
PUPIL_NPIX = Range(8.0, float(MAX_PUPIL_NPIX))
DESIGN_PUPIL_NPIX = Range(8.0, float(MAX_PUPIL_NPIX // 2))
POSITIVE = Range(0.0, None, lo_open=True)
NON_NEGATIVE = Range(0.0, None)
AT_LEAST_ONE = Range(1.0, None)
FRACTION = Range(0.0, 1.0, lo_open=True)                        # (0, 1]
OPEN_FRACTION = Range(0.0, 1.0, lo_open=True, hi_open=True)     # (0, 1)
UNIT_INTERVAL = Range(0.0, 1.0)                                 # [0, 1]
FINITE = Range()

#: One validator per configuration group (:func:`yieldao.config.validate_config`, run
#: when a configuration is loaded, before any work): each key's allowed values (a
#: :class:`Range`, a tuple of strings, or None for free text); keys not listed must be
#: finite when numeric.
CONFIG_RULES = {
    "telescope": {
        "name": None, "source": None,
        "circumscribed_diameter_m": POSITIVE, "inscribed_diameter_m": POSITIVE,
        "photometric_diameter_m": POSITIVE, "segment_flat_to_flat_m": POSITIVE,
        "segment_gap_m": NON_NEGATIVE, "segment_rings": AT_LEAST_ONE,
        "n_segments": AT_LEAST_ONE, "throughput_to_wfs": FRACTION,
        "pupil_file": None, "pupil_sha256": None},
    "wfs": {
        "central_wavelength_m": POSITIVE, "bandwidth_fraction": OPEN_FRACTION,
        "read_noise_e": NON_NEGATIVE, "vega_photon_flux_ph_m2_s_nm": POSITIVE,
        "pixels_across_pupil": AT_LEAST_ONE, "pixels_sweep": AT_LEAST_ONE, "beta": POSITIVE,
        "zernike_dot_diameter_lod": POSITIVE, "noise_model": WFS_NOISE_MODELS,
        "pixel_noise": PIXEL_NOISE_MODELS},
    "loop": {
        "rates_hz": POSITIVE, "pure_delay_frames": NON_NEGATIVE,
        "predictive_p": NON_NEGATIVE, "predictive_q": NON_NEGATIVE,
        "magnitude_step": POSITIVE, "predictive_coefficient_bound": POSITIVE,
        "predictive_pole_starts": NON_NEGATIVE, "min_gain_margin": AT_LEAST_ONE,
        "min_phase_margin_deg": Range(0.0, 90.0, hi_open=True),
        "exact_check_tolerance": POSITIVE, "psd_extrapolation": PSD_EXTRAPOLATIONS,
        "frequency_resolution": Range(0.0, 1.0, hi_open=True)},
    "coronagraph": {
        "band_center_m": POSITIVE, "bandwidth_fraction": OPEN_FRACTION,
        "n_wavelengths": AT_LEAST_ONE, "apodizer": None, "fpm_radius_mas": POSITIVE,
        "lyot_inner_fraction": Range(0.0, 1.0, hi_open=True),
        "lyot_outer_fraction": FRACTION, "lyot_reference_diameter_m": POSITIVE,
        "dark_hole_inner_lod": NON_NEGATIVE, "dark_hole_outer_lod": POSITIVE,
        "pupil_npix": PUPIL_NPIX, "sensitivity_pupil_npix": PUPIL_NPIX,
        "image_sampling_px_per_lod": POSITIVE, "image_half_width_lod": POSITIVE,
        "fpm_sampling_px_per_lod": POSITIVE, "core_definition": CORE_DEFINITIONS,
        "core_radius_lod": POSITIVE, "throughput_max_separation_lod": POSITIVE,
        "throughput_step_lod": POSITIVE, "design_bandwidth_fraction": OPEN_FRACTION,
        "design_n_wavelengths": AT_LEAST_ONE, "design_pupil_npix": DESIGN_PUPIL_NPIX,
        "design_apodizer_npix": Range(2.0, None), "design_gap_padding": NON_NEGATIVE,
        "design_contrast": POSITIVE, "design_objective": DESIGN_OBJECTIVES,
        "design_image_sampling_px_per_lod": POSITIVE, "design_solver": DESIGN_SOLVERS},
    "series": {
        "n_pixels": PUPIL_NPIX, "n_frames": Range(2.0, None),
        "sample_rate_hz": POSITIVE, "highpass_hz": NON_NEGATIVE,
        "highpass_order": AT_LEAST_ONE, "n_modes": AT_LEAST_ONE,
        "n_modes_random": AT_LEAST_ONE, "file_frame_rate_hz": POSITIVE,
        "file_time_axis": TIME_AXES},
    "yields": {
        "eta_earth": FRACTION, "geometric_albedo": FRACTION, "hz_inner_au": POSITIVE,
        "hz_outer_au": POSITIVE, "radius_min_coeff_rearth": POSITIVE,
        "radius_max_rearth": POSITIVE, "detection_snr": POSITIVE,
        "detection_wavelength_m": POSITIVE, "detection_bandwidth_fraction": OPEN_FRACTION,
        "characterisation_wavelength_m": POSITIVE, "characterisation_resolution": POSITIVE,
        "characterisation_snr": POSITIVE, "min_visits": AT_LEAST_ONE,
        "mission_time_yr": POSITIVE, "max_single_observation_s": POSITIVE,
        "noise_floor_fractions": FRACTION, "zodi_mag_arcsec2": FINITE,
        "exozodi_zodis": NON_NEGATIVE, "n_planets_per_star": AT_LEAST_ONE,
        "telescope_diameter_m": POSITIVE, "iwa_lod": NON_NEGATIVE, "owa_lod": POSITIVE,
        "collecting_area_m2": POSITIVE, "vega_photon_flux_ph_m2_s_nm": POSITIVE,
        "optics_throughput": FRACTION, "quantum_efficiency": FRACTION,
        "dark_current_e_pix_s": NON_NEGATIVE, "cic_e_pix_frame": NON_NEGATIVE,
        "read_noise_e_pix": NON_NEGATIVE, "frame_time_s": POSITIVE,
        "detection_pixels_per_lod2": POSITIVE, "characterisation_pixels_per_lod2": POSITIVE,
        "sun_teff_k": POSITIVE, "noise_floor_sigma": POSITIVE,
        "exozodi_distance": EXOZODI_DISTANCES,
        "noise_floor_reference": NOISE_FLOOR_REFERENCES, "count_rule": COUNT_RULES,
        "overhead_fixed_s": NON_NEGATIVE, "overhead_multiplier": AT_LEAST_ONE,
        "time_grid_min_s": POSITIVE, "time_grid_points": Range(2.0, None),
        "max_time_per_star_s": Range(0.0, None, lo_open=True, inf_ok=True),
        "exclude_binaries_within_arcsec": NON_NEGATIVE, "survey_model": SURVEY_MODELS,
        "detection_epochs": AT_LEAST_ONE, "orbit_phase_samples": AT_LEAST_ONE,
        "max_visits": AT_LEAST_ONE, "revisit_delays_yr": POSITIVE,
        "survey_span_yr": POSITIVE, "revisit_exposure_ratios": POSITIVE},
}

#: Keys of a group that must be ordered: (smaller, larger, strict).
CONFIG_ORDER = {
    "telescope": (("inscribed_diameter_m", "circumscribed_diameter_m", False),),
    "loop": (("magnitude_min", "magnitude_max", False),),
    "coronagraph": (("lyot_inner_fraction", "lyot_outer_fraction", True),
                    ("dark_hole_inner_lod", "dark_hole_outer_lod", True)),
    "yields": (("hz_inner_au", "hz_outer_au", True), ("iwa_lod", "owa_lod", True)),
}

