"""Dynamic completeness (issue 26): planets on their orbits between visits, counted at their
first detection, against a brute-force revisit simulation written here."""
import dataclasses

import numpy as np
import pytest

from yieldao.defaults import ARCSEC_PER_RAD, AU_M, EARTH_RADIUS_M, PARSEC_M, YieldParams
from yieldao.errors import InputError
from yieldao.yields.completeness import (completeness_curves, contrast_profiles,
                                         field_of_view_arcsec, planet_photometry,
                                         planet_times_s, time_grid_s)
from yieldao.yields.examples import example_contrast_map
from yieldao.yields.optimizer import allocate
from yieldao.yields.population import (EECPopulation, draw_eec_population,
                                       lambert_of_cos_one, orbit_geometry)
from yieldao.yields.revisits import (_grid_buckets, dynamic_completeness_curves,
                                     orbit_photometry, orbit_times_s, revisit_histograms)

from yields_helpers import small_catalog

N_PLANETS = 20_000
DELAY_YR = 0.2
P = YieldParams(n_planets_per_star=N_PLANETS, survey_model="dynamic", orbit_phase_samples=48,
                min_visits=6, max_visits=6, revisit_delays_yr=(DELAY_YR,))


@pytest.fixture(scope="module")
def setting():
    cat = small_catalog(distance_pc=(6.0, 10.0, 14.0), lbol=(1.0, 1.0, 2.0))
    cmap = example_contrast_map()
    return cat, cmap, contrast_profiles(cmap, len(cat), -4.0, p=P)


def _brute_force(cat, cmap, prof, p, seed, n_visits, delay_yr, ratio=1.0):
    """Revisit simulation of the test's own: planets drawn here, propagated on exact
    circular Keplerian orbits to each visit (no phase table), each visit's detection time
    from the package's exposure-time calculator; completeness at each time-grid exposure
    (detected at some visit; the visits after the first with ``ratio`` times the first's
    exposure) and the expected characterisation charge at the visit of the first
    detection."""
    rng = np.random.default_rng(seed)
    n = p.n_planets_per_star
    rows = []
    for s in range(len(cat)):
        sqrt_l = np.sqrt(cat.lbol_lsun[s])
        a = np.exp(rng.uniform(np.log(0.95), np.log(1.67), n)) * sqrt_l
        r_min = 0.8 / np.sqrt(a / sqrt_l)
        radius = np.exp(rng.uniform(np.log(r_min), np.log(1.4)))
        inc = np.arccos(rng.uniform(0.0, 1.0, n))
        theta0 = rng.uniform(0.0, 2 * np.pi, n)
        period = np.sqrt(a ** 3 / cat.mass_msun[s])
        t = np.arange(n_visits) * delay_yr
        theta = theta0[:, None] + 2 * np.pi * t[None, :] / period[:, None]
        # position on the orbit, the orbit inclined by inc about the x axis; the observer
        # looks along -z, so the planet is at full phase when it is behind the star (z > 0)
        x = a[:, None] * np.cos(theta)
        y = a[:, None] * np.sin(theta) * np.cos(inc)[:, None]
        z = a[:, None] * np.sin(theta) * np.sin(inc)[:, None]
        sep = np.hypot(x, y) * AU_M / (cat.distance_pc[s] * PARSEC_M) * ARCSEC_PER_RAD
        beta = np.arccos(np.clip(z / a[:, None], -1.0, 1.0))
        phi = (np.sin(beta) + (np.pi - beta) * np.cos(beta)) / np.pi
        flux = p.geometric_albedo * phi * (radius[:, None] * EARTH_RADIUS_M
                                           / (a[:, None] * AU_M)) ** 2
        rows.append((np.full(n * n_visits, s), np.repeat(a, n_visits),
                     np.repeat(radius, n_visits), beta.ravel(), sep.ravel(), flux.ravel()))
    cols = [np.concatenate(c) for c in zip(*rows)]
    pop = EECPopulation(n_per_star=n, n_stars=len(cat), star_index=cols[0].astype(np.int64),
                        semi_major_axis_au=cols[1], radius_rearth=cols[2],
                        phase_angle_rad=cols[3], separation_arcsec=cols[4],
                        flux_ratio=cols[5], seed=seed, n_epochs=n_visits)
    phot = planet_photometry(cat, cmap, p, population=pop)
    tg = time_grid_s(p)
    t_det, t_char = planet_times_s(phot, prof, 0.5, tg[-1])
    t_det = t_det.reshape(len(cat), n, n_visits)
    t_char = t_char.reshape(len(cat), n, n_visits)
    compl = np.empty((len(cat), tg.size))
    char = np.empty((len(cat), tg.size))
    char_err = np.empty((len(cat), tg.size))
    exposure = np.r_[1.0, np.full(n_visits - 1, ratio)]
    for k, tau in enumerate(tg):
        seen = t_det <= tau * exposure
        compl[:, k] = seen.any(axis=2).mean(axis=1)
        first = np.argmax(seen, axis=2)                       # the first detecting visit
        tc = np.take_along_axis(t_char, first[..., None], axis=2)[..., 0]
        ok = seen.any(axis=2) & np.isfinite(tc) & (tc <= p.max_single_observation_s)
        charge = np.where(ok, p.overhead_multiplier * np.where(ok, tc, 0.0)
                          + p.overhead_fixed_s, 0.0)
        char[:, k] = p.eta_earth * charge.mean(axis=1)
        char_err[:, k] = p.eta_earth * charge.std(axis=1) / np.sqrt(n)
    return compl, char, char_err


def _orbit_phot(cat, cmap, p):
    pop = draw_eec_population(cat, p, field_arcsec=field_of_view_arcsec(p), n_epochs=1,
                              whole_orbits=True)
    return orbit_photometry(cat, cmap, p, population=pop), pop


def _dynamic(cat, cmap, prof, p):
    phot, _ = _orbit_phot(cat, cmap, p)
    cc = dynamic_completeness_curves(phot, prof, 0.5, p)
    # one delay and one number of visits: the options are the time grid, sorted by cost
    order = np.argsort(cc.option_exposure_s, axis=1)
    return (np.take_along_axis(cc.completeness, order, axis=1),
            np.take_along_axis(cc.char_time_s, order, axis=1), cc)


def test_dynamic_completeness_agrees_with_a_brute_force_revisit_simulation(setting):
    cat, cmap, prof = setting
    compl, char, cc = _dynamic(cat, cmap, prof, P)
    assert np.all(cc.option_visits == 6) and np.all(cc.option_delay_yr == DELAY_YR)
    ref, ref_char, char_err = _brute_force(cat, cmap, prof, P, seed=99, n_visits=6,
                                           delay_yr=DELAY_YR)
    # two independent samples of N planets: binomial noise of the difference, plus the
    # phase table's +-3.75 deg rounding of each visit's phase (48 samples per orbit)
    sigma = np.sqrt(2 * ref * (1 - ref) / N_PLANETS)
    assert np.all(np.abs(compl - ref) <= 4 * sigma + 0.005)
    assert ref[:, -1].min() > 0.2                      # the test has planets to detect
    # the revisits matter: six visits detect far more than the first one alone
    single = completeness_curves(planet_photometry(
        cat, cmap, P, population=draw_eec_population(cat, P, field_arcsec=field_of_view_arcsec(P))),
        prof, 0.5, P).completeness
    assert np.all(ref[:, -1] > single[:, -1] + 0.05)
    # characterisation charged at the first detection: the same expected time, within
    # the Monte Carlo noise of two samples (heavy-tailed: a few long characterisations;
    # the per-bin standard error of the brute force's mean, times sqrt 2 for the two)
    assert np.all(np.abs(char - ref_char) <= 4 * np.sqrt(2) * char_err + 1.0)
    assert ref_char[:, -1].min() > 100.0


CONVENTIONS = ({}, {"exozodi_distance": "projected"},
               {"noise_floor_reference": "stellar-leakage"}, {"count_rule": "characterisable"})


def test_unequal_revisit_exposures_agree_with_the_brute_force(setting):
    # revisits at half the first visit's exposure: the kernel's rescaled bins against the
    # brute force's own detection rule (t_det <= 0.5 tau after the first visit)
    cat, cmap, prof = setting
    p = dataclasses.replace(P, n_planets_per_star=8000, revisit_exposure_ratios=(0.5,))
    compl, char, cc = _dynamic(cat, cmap, prof, p)
    assert np.all(cc.option_revisit_ratio == 0.5)
    ref, _, _ = _brute_force(cat, cmap, prof, p, seed=7, n_visits=6, delay_yr=DELAY_YR,
                             ratio=0.5)
    sigma = np.sqrt(2 * ref * (1 - ref) / p.n_planets_per_star)
    assert np.all(np.abs(compl - ref) <= 4 * sigma + 0.005)
    equal, _, _ = _dynamic(cat, cmap, prof, P)
    assert np.all(compl <= equal + 4 * sigma + 0.005)        # shorter revisits see less
    tg = time_grid_s(p)
    np.testing.assert_allclose(
        np.take_along_axis(cc.cost_s, np.argsort(cc.option_exposure_s, axis=1), axis=1)
        - char, np.broadcast_to(p.overhead_multiplier * tg * (1 + 5 * 0.5)
                                + 6 * p.overhead_fixed_s, char.shape), rtol=1e-9)


@pytest.mark.parametrize("convention", CONVENTIONS, ids=lambda c: "-".join(c.values()) or
                         "defaults")
def test_one_visit_is_the_single_visit_completeness_of_the_same_planets(setting, convention):
    # with one visit, the dynamic curves are the single-visit curves: the whole-orbit draw
    # holds the single-visit planets (the same random stream) plus those outside the
    # field at their first phase; the two photometries differ only in rounding, so at
    # most a planet per star may fall on the other side of a time-grid node. The two
    # paths implement each AYO convention separately (array terms vs the kernel's).
    cat, cmap, prof = setting
    p = dataclasses.replace(P, n_planets_per_star=2000, min_visits=1, max_visits=1,
                            **convention)
    phot, _ = _orbit_phot(cat, cmap, p)
    dyn = dynamic_completeness_curves(phot, prof, 0.5, p)
    pop = draw_eec_population(cat, p, field_arcsec=field_of_view_arcsec(p))
    single = completeness_curves(planet_photometry(cat, cmap, p, population=pop), prof,
                                 0.5, p)
    order = np.argsort(dyn.option_exposure_s, axis=1)
    got = np.take_along_axis(dyn.completeness, order, axis=1)
    assert single.completeness[:, -1].min() > 0.03
    np.testing.assert_allclose(got, single.completeness, rtol=0, atol=1.01 / 2000)
    np.testing.assert_allclose(np.take_along_axis(dyn.char_time_s, order, axis=1),
                               single.char_time_s, rtol=2e-3, atol=1.0)


@pytest.mark.parametrize("convention", CONVENTIONS[:3], ids=lambda c: "-".join(c.values())
                         or "defaults")
def test_orbit_photometry_is_the_array_photometry_at_the_phase_samples(setting, convention):
    # the kernel's factorised count rates and geometry (rotated phases, Lambert from
    # cos beta, bucketed node search) against planet_photometry's array terms of a
    # population built here at the same phases
    cat, cmap, prof = setting
    p = dataclasses.replace(P, n_planets_per_star=300, **convention)
    phot, pop = _orbit_phot(cat, cmap, p)
    m = 12
    theta = pop.orbit_phase_rad[:, None] + 2 * np.pi * np.arange(m) / m
    ci = pop.cos_inclination[:, None]
    a = pop.semi_major_axis_au[:, None]
    proj = np.sqrt(np.cos(theta) ** 2 + (np.sin(theta) * ci) ** 2)
    beta = np.arccos(np.clip(np.sin(theta) * np.sqrt(1 - ci ** 2), -1, 1))
    sep = (a * proj * AU_M / (cat.distance_pc[pop.star_index][:, None] * PARSEC_M)
           * ARCSEC_PER_RAD)
    phi = (np.sin(beta) + (np.pi - beta) * np.cos(beta)) / np.pi
    flux = p.geometric_albedo * phi * (pop.radius_rearth[:, None] * EARTH_RADIUS_M
                                       / (a * AU_M)) ** 2
    rep = np.repeat
    table = EECPopulation(n_per_star=pop.n_per_star, n_stars=len(cat),
                          star_index=rep(pop.star_index, m),
                          semi_major_axis_au=rep(pop.semi_major_axis_au, m),
                          radius_rearth=rep(pop.radius_rearth, m),
                          phase_angle_rad=beta.ravel(), separation_arcsec=sep.ravel(),
                          flux_ratio=flux.ravel(), seed=0, n_epochs=m)
    ref_det, ref_char = planet_times_s(planet_photometry(cat, cmap, p, population=table),
                                       prof, 0.5)
    for band, ref in (("detection", ref_det), ("characterisation", ref_char)):
        got = orbit_times_s(phot, prof, 0.5, m, band=band, p=p).ravel()
        fin = np.isfinite(ref)
        assert fin.mean() > 0.1
        np.testing.assert_array_equal(np.isfinite(got), fin)
        np.testing.assert_allclose(got[fin], ref[fin], rtol=1e-9)
    shortest = orbit_times_s(phot, prof, 0.5, m, shortest=True, p=p)
    np.testing.assert_array_equal(shortest, orbit_times_s(phot, prof, 0.5, m, p=p).min(axis=1))


def test_revisit_histograms_match_a_numpy_transcription(setting):
    # the compiled revisit loop against numpy on the kernel's own phase tables: nearest
    # phase sample of each visit, running minimum, first-detection charge
    cat, cmap, prof = setting
    p = dataclasses.replace(P, n_planets_per_star=400, max_visits=7, min_visits=3,
                            orbit_phase_samples=16)
    phot, _ = _orbit_phot(cat, cmap, p)
    delays = np.array([0.07, 0.3])
    counts, charge = revisit_histograms(phot, prof, 0.5, p, delays)
    m = p.orbit_phase_samples
    td = orbit_times_s(phot, prof, 0.5, m)
    tc = orbit_times_s(phot, prof, 0.5, m, band="characterisation")
    ch = np.where(tc <= p.max_single_observation_s,
                  p.overhead_multiplier * tc + p.overhead_fixed_s, 0.0)
    tg = time_grid_s(p)
    star = phot.star_index
    for d, delay in enumerate(delays):
        j = np.arange(p.max_visits)
        idx = np.rint(j[None, :] * delay / phot.period_yr[:, None] * m).astype(int) % m
        t_vis = np.take_along_axis(td, idx, axis=1)
        first_ok = np.minimum.accumulate(t_vis, axis=1)
        for jj in range(p.max_visits):
            for b in (5, 20, 40, tg.size - 1):
                seen = first_ok[:, jj] <= tg[b]
                ref = np.bincount(star[seen], minlength=len(cat))
                np.testing.assert_array_equal(counts[:, d, 0, jj, b], ref)
                first = np.argmax(t_vis[:, :jj + 1] <= tg[b], axis=1)
                c = np.where(seen, np.take_along_axis(ch, idx[np.arange(len(idx)), first][:, None],
                                                      axis=1)[:, 0], 0.0)
                np.testing.assert_allclose(charge[:, d, 0, jj, b],
                                           np.bincount(star, weights=c, minlength=len(cat)),
                                           rtol=1e-9, atol=1e-6)


def test_grid_buckets_find_the_searchsorted_node():
    rng = np.random.default_rng(3)
    grid = np.sort(np.r_[0.5, 40.0, rng.uniform(0.5, 40.0, 60)])
    bucket, scale = _grid_buckets(grid)
    x = np.r_[grid, rng.uniform(0.5, 40.0, 5000)]
    lo = bucket[np.minimum(((x - grid[0]) * scale).astype(int), bucket.size - 1)]
    for i in range(x.size):
        while grid[lo[i]] < x[i]:
            lo[i] += 1
    np.testing.assert_array_equal(lo, np.searchsorted(grid, x, side="left"))


def test_lambert_from_cos_and_the_orbit_geometry_are_the_closed_forms():
    beta = np.linspace(0.0, np.pi, 1001)
    # other libm routes (arccos of cos beta, sin from the cosine; sqrt against hypot): a
    # few ulp of O(1) values (measured 2e-15); house floor 1e-10
    np.testing.assert_allclose([lambert_of_cos_one(c) for c in np.cos(beta)],
                               (np.sin(beta) + (np.pi - beta) * np.cos(beta)) / np.pi,
                               atol=1e-10)
    th, ci = np.meshgrid(np.linspace(0, 2 * np.pi, 37), np.linspace(0, 1, 11))
    proj, b = orbit_geometry(th, ci)
    np.testing.assert_allclose(proj, np.hypot(np.cos(th), np.sin(th) * ci), rtol=1e-10)
    np.testing.assert_allclose(np.cos(b), np.sin(th) * np.sqrt(1 - ci ** 2), atol=1e-10)


def test_more_visits_never_detect_fewer_planets(setting):
    cat, cmap, prof = setting
    p = dataclasses.replace(P, n_planets_per_star=2000, max_visits=10)
    cc = dynamic_completeness_curves(_orbit_phot(cat, cmap, p)[0], prof, 0.5, p)
    k = time_grid_s(p).size
    for s in range(len(cat)):
        v, t = cc.option_visits[s], cc.option_exposure_s[s]
        grid = np.zeros((5, k))
        grid[v - 6, np.searchsorted(time_grid_s(p), t)] = cc.completeness[s]
        assert np.all(np.diff(grid, axis=0) >= -1e-15)        # more visits: no fewer
        assert np.all(np.diff(grid, axis=1) >= -1e-15)        # longer exposures: no fewer
    assert np.all(np.diff(cc.cost_s, axis=1) >= 0)            # options sorted by cost


def test_allocation_of_dynamic_curves_respects_the_budget_and_the_six_visits(setting):
    cat, cmap, prof = setting
    p = dataclasses.replace(P, n_planets_per_star=2000, max_visits=8,
                            revisit_delays_yr=(0.1, 0.2, 0.4))
    cc = dynamic_completeness_curves(_orbit_phot(cat, cmap, p)[0], prof, 0.5, p)
    budget = 20 * 86400.0
    a = allocate(cc, p, budget_s=budget)
    assert a.used_s <= budget * (1 + 1e-9) and a.n_targets >= 1
    obs = a.observed
    assert np.all(a.visits[obs] >= 6) and np.all(a.visits[obs] <= 8)
    assert set(np.unique(a.delay_yr[obs])) <= {0.1, 0.2, 0.4}
    expected = a.visits * (p.overhead_multiplier * a.exposure_per_visit_s
                           + p.overhead_fixed_s) + a.char_time_s
    # the curves' m t_obs + n t_fixed + t_char against n (m t + t_fixed) + t_char: a few
    # roundings of positive terms; house floor 1e-10
    np.testing.assert_allclose(a.total_time_s[obs], expected[obs], rtol=1e-10)


def test_dynamic_needs_planets_on_whole_orbits(setting):
    cat, cmap, prof = setting
    pop = draw_eec_population(cat, dataclasses.replace(P, n_planets_per_star=100))
    with pytest.raises(InputError, match="whole orbits"):
        dynamic_completeness_curves(planet_photometry(cat, cmap, P, population=pop), prof,
                                    0.5, P)
    with pytest.raises(InputError, match="whole orbits"):
        orbit_photometry(cat, cmap, P, population=pop)
    with pytest.raises(InputError, match="n_epochs"):
        draw_eec_population(cat, P, n_epochs=3, whole_orbits=True)
    with pytest.raises(InputError, match="survey_model"):
        planet_photometry(cat, cmap, dataclasses.replace(P, survey_model="any"),
                          population=pop)
