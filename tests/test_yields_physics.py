"""Yield-engine physics: EEC flux ratios, exposure times and the noise floor, completeness."""
import dataclasses

import numpy as np
import pytest

from yieldao import InputError
from yieldao.defaults import AU_M, EARTH_RADIUS_M, YieldParams
from yieldao.yields.completeness import (completeness_curves, contrast_profiles,
                                         field_of_view_arcsec,
                                         planet_photometry, planet_times_s)
from yieldao.yields.examples import example_contrast_map
from yieldao.yields.photometry import (exozodi_factor, exposure_time_s, photon_color_factor)
from yieldao.yields.population import draw_eec_population, lambert_phase, planet_flux_ratio

from yields_helpers import assert_times_match, small_catalog

P = YieldParams(n_planets_per_star=3000)


def test_lambert_phase_values():
    assert lambert_phase(0.0) == pytest.approx(1.0)
    assert lambert_phase(np.pi / 2) == pytest.approx(1 / np.pi)
    assert lambert_phase(np.pi) == pytest.approx(0.0, abs=1e-15)


def test_earth_twin_flux_ratio_at_quadrature_is_1p2e10():
    # A_g = 0.2, R_earth at 1 AU, Phi(90 deg) = 1/pi: 0.2/pi (R/AU)^2 = 1.155e-10.
    fr = planet_flux_ratio(0.2, EARTH_RADIUS_M, AU_M, np.pi / 2)
    assert fr == pytest.approx(1.2e-10, rel=0.05)


def test_population_follows_eec_definition_and_seed():
    cat = small_catalog(distance_pc=(10.0, 10.0), lbol=(1.0, 4.0))
    pop = draw_eec_population(cat, P, seed=3)
    a = pop.semi_major_axis_au
    s = pop.star_index
    sqrt_l = np.sqrt(cat.lbol_lsun)[s]
    assert np.all(a >= 0.95 * sqrt_l - 1e-12) and np.all(a <= 1.67 * sqrt_l + 1e-12)
    r_min = 0.8 / np.sqrt(a / sqrt_l)
    assert np.all(pop.radius_rearth >= r_min - 1e-12) and np.all(pop.radius_rearth <= 1.4)
    assert len(pop) == 2 * P.n_planets_per_star  # no field cut: all kept
    # projected separation <= a / d, with equality for face-on phases
    sep_max = a / cat.distance_pc[s]
    assert np.all(pop.separation_arcsec <= sep_max * (1 + 1e-12))
    # isotropic orbits: the mean of cos(beta) = sin(theta) sin(i) vanishes
    assert abs(np.mean(np.cos(pop.phase_angle_rad))) < 0.03
    again = draw_eec_population(cat, P, seed=3)
    np.testing.assert_array_equal(pop.flux_ratio, again.flux_ratio)
    other = draw_eec_population(cat, P, seed=4)
    assert not np.array_equal(pop.flux_ratio, other.flux_ratio)


def test_exposure_time_closed_form_and_infinite_below_floor():
    cp, cb, snr = 2.0, 30.0, 7.0
    assert exposure_time_s(cp, cb, 0.0, snr) == pytest.approx(snr ** 2 * (cp + 2 * cb) / cp ** 2)
    floor_at_limit = cp / snr
    assert np.isinf(exposure_time_s(cp, cb, floor_at_limit, snr))
    assert np.isinf(exposure_time_s(cp, cb, 1.01 * floor_at_limit, snr))
    assert np.isfinite(exposure_time_s(cp, cb, 0.99 * floor_at_limit, snr))
    # longer near the floor than without it
    assert exposure_time_s(cp, cb, 0.5 * floor_at_limit, snr) > exposure_time_s(cp, cb, 0, snr)


def test_planets_below_the_contrast_proportional_floor_are_never_detected():
    # The 5-sigma floor is f C: a planet needs flux ratio > S/N x f C / 5 at its separation.
    cmap = example_contrast_map()
    cat = small_catalog()
    pop = draw_eec_population(cat, P, field_arcsec=field_of_view_arcsec(P))
    phot = planet_photometry(cat, cmap, P, population=pop)
    for f in (0.5, 0.1):
        prof = contrast_profiles(cmap, len(cat), 5.0, p=P)
        t_det, _ = planet_times_s(phot, prof, f)
        det = phot.detection
        c = np.exp((1 - det.w) * prof.log_detection[0, det.i0]
                   + det.w * prof.log_detection[0, det.i0 + 1])
        above = pop.flux_ratio > P.detection_snr * f * c / P.noise_floor_sigma
        np.testing.assert_array_equal(np.isfinite(t_det), above & det.usable)
        assert (~above).any() and above.any()


def test_compiled_planet_times_equal_the_array_expressions():
    """The compiled pass of planet_times_s equals the ETC written as numpy arrays (Stark
    et al. 2014 eq. 3 with the floor) for both bands, LGS and per-star (NGS) profiles and
    with the characterisation subset, to rounding: numpy's and libm's exp may differ in
    the last bit, which the floor's subtraction amplifies near the floor
    (:func:`yields_helpers.assert_times_match`)."""
    cmap = example_contrast_map()
    cat = small_catalog()
    pop = draw_eec_population(cat, P, field_arcsec=field_of_view_arcsec(P))
    phot = planet_photometry(cat, cmap, P, population=pop)

    def array_times(terms, logc, prof, f):
        s2 = terms.snr ** 2
        c = np.exp((1 - terms.w) * logc[prof, terms.i0] + terms.w * logc[prof, terms.i0 + 1])
        cp, cb, cf = terms.cr_p, terms.b0 + terms.leak * c, terms.nf * f * c
        den = cp * cp - s2 * cf * cf
        with np.errstate(divide="ignore", invalid="ignore"):
            t = s2 * (cp + 2 * cb) / den
        return np.where((den > 0) & (cp > 0) & terms.usable, t, np.inf), cp, cf

    v_star = np.linspace(cmap.magnitudes[0], cmap.magnitudes[-1], len(cat))
    for prof in (contrast_profiles(cmap, len(cat), 5.0, p=P),
                 contrast_profiles(cmap, len(cat), v_star, p=P)):
        star_prof = prof.profile_of_star[phot.star_index]
        for f in (0.5, 0.1, 0.0):
            t_det, t_char = planet_times_s(phot, prof, f, max_detection_s=1e6)
            ref_det, cp_det, cf_det = array_times(phot.detection, prof.log_detection,
                                                  star_prof, f)
            ref_char, cp_char, cf_char = array_times(phot.characterisation,
                                                     prof.log_characterisation, star_prof, f)
            ref_char = np.where(ref_det <= 1e6, ref_char, np.inf)
            for got, ref, cp, cf, band in (
                    (t_det, ref_det, cp_det, cf_det, phot.detection),
                    (t_char, ref_char, cp_char, cf_char, phot.characterisation)):
                assert np.isfinite(ref).sum() > 10
                assert_times_match(got, ref, cp, cf, band.snr)


def test_completeness_rises_with_time_and_saturates_at_geometric():
    p = dataclasses.replace(P, max_single_observation_s=1e16, time_grid_points=120)
    cmap = example_contrast_map()
    cat = small_catalog()
    phot = planet_photometry(cat, cmap, p)
    for f in (0.1, 0.5):
        cc = completeness_curves(phot, contrast_profiles(cmap, len(cat), static=True, p=p),
                                 f, p)
        assert np.all(np.diff(cc.completeness, axis=1) >= 0)
        assert cc.completeness[:, 0] == pytest.approx(0.0, abs=1e-3)
        np.testing.assert_allclose(cc.completeness[:, -1], cc.geometric_completeness,
                                   atol=2e-3)
        assert np.all(cc.geometric_completeness > 0.02)
        assert np.all(np.diff(cc.cost_s, axis=1) > 0)


def test_completeness_falls_with_floor_and_with_guide_star_magnitude():
    cmap = example_contrast_map()
    cat = small_catalog()
    phot = planet_photometry(cat, cmap, P)
    geo = [completeness_curves(phot, contrast_profiles(cmap, len(cat), m, p=P), f, P)
           .completeness[:, -1].sum() for f in (0.1, 0.5) for m in (-4.0, 2.0, 5.0)]
    assert geo[0] >= geo[1] >= geo[2] and geo[3] >= geo[4] >= geo[5]
    assert geo[0] > geo[3] and geo[2] > geo[5]


def test_exozodi_of_solar_twin_at_eeid_is_one_zodi_and_colours():
    assert exozodi_factor(4.83, 1.0, 1.0, P) == pytest.approx(1.0)
    assert exozodi_factor(4.83 + 2.5, 1.0, 1.0, P) == pytest.approx(0.1)
    assert photon_color_factor(550e-9, 5778.0) == pytest.approx(1.0)
    # a cool star is relatively brighter at 950 nm than a hot one
    assert photon_color_factor(950e-9, 3500.0) > photon_color_factor(950e-9, 9000.0)


def test_exozodi_per_star_inputs_equal_per_planet_inputs_bit_for_bit():
    rng = np.random.default_rng(5)
    abs_v, color = rng.uniform(0, 10, 40), rng.uniform(0.5, 2, 40)
    star = np.sort(rng.integers(0, 40, 5000))
    r = rng.uniform(0.3, 3, 5000)
    np.testing.assert_array_equal(exozodi_factor(abs_v, r, color, P, star_index=star),
                                  exozodi_factor(abs_v[star], r, color[star], P))


def test_bad_contrast_map_and_params_are_input_errors():
    cat = small_catalog()
    narrow = example_contrast_map(separation_lod=np.linspace(4.5, 10.0, 12))
    with pytest.raises(InputError, match="working angles"):
        planet_photometry(cat, narrow, P)
    with pytest.raises(InputError, match="overhead_multiplier"):
        planet_photometry(cat, example_contrast_map(),
                          dataclasses.replace(P, overhead_multiplier=0.5))
    with pytest.raises(InputError, match="floor_fraction"):
        cmap = example_contrast_map()
        phot = planet_photometry(cat, cmap, P)
        planet_times_s(phot, contrast_profiles(cmap, 4, static=True, p=P), -0.1)


def test_map_sampled_at_annulus_centres_is_accepted():
    # Annuli of 0.5 lambda/D from 3.5 to 12: centres 3.75 ... 11.75 (edge values used).
    cat = small_catalog()
    full = example_contrast_map()
    centres = example_contrast_map(separation_lod=np.arange(3.75, 11.8, 0.5))
    res = []
    for cmap in (full, centres):
        phot = planet_photometry(cat, cmap, P)
        res.append(completeness_curves(phot, contrast_profiles(cmap, 4, static=True, p=P),
                                       0.5, P).completeness[:, -1])
    np.testing.assert_allclose(res[0], res[1], atol=0.03)


def test_any_visit_completeness_is_at_least_single_visit_completeness():
    # Exact: the best of 6 epochs is detected no later than epoch 0 alone.
    cmap = example_contrast_map()
    cat = small_catalog(distance_pc=(6.0, 10.0, 14.0, 18.0))
    pop6 = draw_eec_population(cat, P, field_arcsec=field_of_view_arcsec(P), n_epochs=6)
    first = dataclasses.replace(pop6, n_epochs=1, **{
        f: getattr(pop6, f)[::6] for f in ("star_index", "semi_major_axis_au",
                                           "radius_rearth", "phase_angle_rad",
                                           "separation_arcsec", "flux_ratio")})
    prof = contrast_profiles(cmap, len(cat), -4.0, p=P)
    c6 = completeness_curves(planet_photometry(cat, cmap, P, population=pop6), prof, 0.5, P)
    c1 = completeness_curves(planet_photometry(cat, cmap, P, population=first), prof, 0.5, P)
    assert np.all(c6.completeness >= c1.completeness)
    # the IWA/OWA hide a planet at some phases only: revisits help (Stark et al. 2015)
    assert np.all(c6.completeness[:, -1] > c1.completeness[:, -1] + 0.02)
    assert np.all(np.diff(c6.completeness, axis=1) >= 0)


def test_the_ayo_conventions_change_the_terms_they_name():
    """Closed forms of the named conventions (issue 26): the leakage-referenced floor is
    f/5 of the stellar leakage counts; the projected-separation exozodi is the orbit one
    times (a / r_proj)^2; the characterisable count rule never counts more."""
    from yieldao.yields.photometry import count_rate_terms, detection_band
    band = detection_band(P, 0.2)
    kw = dict(star_flux=np.array([3e3]), flux_ratio=np.array([1e-10]),
              raw_contrast=np.array([2e-10]), core_throughput=np.array([0.2]),
              core_area_lod2=np.array([0.5]), sky_throughput=np.array([0.3]),
              peak_per_lod2=0.15, collecting_area_m2=150.0, exozodi_factor=np.array([1.0]),
              zodi_color=1.0, floor_fraction=0.5, band=band)
    core = count_rate_terms(p=P, **kw)
    leak = count_rate_terms(p=dataclasses.replace(P, noise_floor_reference="stellar-leakage"),
                            **kw)
    # the closed forms multiply the same factors in another order: a few roundings;
    # house floor 1e-10
    assert leak.noise_floor[0] == pytest.approx(0.5 / P.noise_floor_sigma * leak.leak[0],
                                                rel=1e-10)
    assert core.noise_floor[0] == pytest.approx(0.5 * 2e-10 / 5 * core.planet[0] / 1e-10,
                                                rel=1e-10)
    np.testing.assert_array_equal(core.leak, leak.leak)
    cmap = example_contrast_map()
    cat = small_catalog()
    pop = draw_eec_population(cat, P, field_arcsec=field_of_view_arcsec(P))
    orbit = planet_photometry(cat, cmap, P, population=pop)
    proj = planet_photometry(cat, cmap, dataclasses.replace(P, exozodi_distance="projected"),
                             population=pop)
    no_ez = planet_photometry(cat, cmap, dataclasses.replace(P, exozodi_zodis=0.0),
                              population=pop)
    r_proj = pop.separation_arcsec * cat.distance_pc[pop.star_index]   # [AU]
    ratio = (pop.semi_major_axis_au / r_proj) ** 2
    ez_orbit = orbit.detection.b0 - no_ez.detection.b0
    ez_proj = proj.detection.b0 - no_ez.detection.b0
    assert ez_orbit.min() > 0
    np.testing.assert_allclose(ez_proj / ez_orbit, ratio, rtol=1e-6)
    assert np.all(ratio >= 1 - 1e-12) and ratio.max() > 2
    prof = contrast_profiles(cmap, len(cat), 0.0, p=P)
    det = completeness_curves(orbit, prof, 0.5, P).completeness
    char = completeness_curves(orbit, prof, 0.5, dataclasses.replace(
        P, count_rule="characterisable")).completeness
    assert np.all(char <= det + 1e-15) and (char < det - 1e-3).any()
    with pytest.raises(InputError, match="count_rule"):
        completeness_curves(planet_photometry(cat, cmap, dataclasses.replace(
            P, count_rule="all")), prof, 0.5, P)
