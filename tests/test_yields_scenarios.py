"""Scenarios of paper section 4.3 on a reduced ExoCat-1 and a synthetic paper-shaped map."""
import dataclasses

import numpy as np
import pytest

from yieldao import InputError
from yieldao.defaults import SECONDS_PER_DAY, YieldParams
from yieldao.yields.catalog import load_catalog
from yieldao.yields.completeness import (completeness_curves, contrast_profiles,
                                         planet_photometry)
from yieldao.yields.examples import example_contrast_map, example_open_loop_map
from yieldao.yields.optimizer import allocate
from yieldao.yields.population import draw_eec_population
from yieldao.yields.scenarios import (allocation_table, ngs_weights, prepare, run_scenarios,
                                      summary_table)

# The single-visit survey model (the lower case, whose photometry these tests check
# path by path); the default dynamic model is tested beside (test_dynamic_* below and
# tests/test_yields_dynamic.py).
P = YieldParams(n_planets_per_star=1000, mission_time_yr=0.25, survey_model="single-visit")
PD = dataclasses.replace(P, survey_model="dynamic")
MAGS = (-4.0, 0.0, 3.0, 6.0, 9.0)


@pytest.fixture(scope="module")
def nearby():
    cat = load_catalog()
    return cat.subset(cat.distance_pc < 9.0, "reduced test catalogue: d >= 9 pc")


@pytest.fixture(scope="module")
def setup(nearby):
    return prepare(example_contrast_map(), catalog=nearby, no_ao_map=example_open_loop_map(),
                   params=P)


@pytest.fixture(scope="module")
def results(setup):
    return run_scenarios(setup, scenarios=("stable", "lgs", "no-ao", "ngs-weighted", "ngs"),
                         lgs_magnitudes=MAGS)


def _get(results, name, f, mag=None):
    return [r for r in results if r.scenario == name and r.floor_fraction == f
            and (mag is None or r.lgs_magnitude == mag)][0]


def test_paper_pattern_stable_lgs_noao(results):
    for f in (0.5, 0.1):
        stable = _get(results, "stable", f)
        assert stable.relative_yield == 1.0 and stable.yield_eecs > 1.0
        rel = [_get(results, "lgs", f, m).relative_yield for m in MAGS]
        # bright LGS recovers the stable yield ([P22]: >= 92.4 % at -4); fainter, less
        assert rel[0] > 0.95
        assert np.all(np.diff(rel) <= 1e-3)
        noao = _get(results, "no-ao", f).relative_yield
        # without AO much of the yield is lost; with the coronagraph's own leakage
        # normalisation (issue 10: leakage ~7x below the bare-telescope-peak estimate) the
        # synthetic map keeps 0.60 at floor 1/10 in this 3-month mission (was < 0.6 at
        # both floors with the inconsistent photometry)
        assert noao < rel[-1] + 1e-3 and noao < 0.7
    # a tighter floor loses less
    assert _get(results, "no-ao", 0.1).relative_yield > _get(results, "no-ao", 0.5).relative_yield
    assert _get(results, "stable", 0.1).yield_eecs >= _get(results, "stable", 0.5).yield_eecs


def test_every_scenario_respects_the_budget_with_a_small_gap(results):
    for r in results:
        if r.allocation is None:
            continue
        assert r.allocation.used_s <= r.allocation.budget_s * (1 + 1e-9)
        assert 0 <= r.gap_eecs <= 0.02 * r.upper_bound_eecs + 1e-9
        assert np.isfinite(r.yield_eecs)


def test_ngs_weighted_is_the_weighted_mean_of_lgs_yields(setup):
    grid = setup.contrast_map.magnitudes[::6]  # -4, -1, 2, 5, 8, 11
    sub = dataclasses.replace(setup.contrast_map, magnitudes=grid,
                              raw_contrast=setup.contrast_map.raw_contrast[::6])
    s2 = dataclasses.replace(setup, contrast_map=sub)
    res = run_scenarios(s2, (0.5,), ("stable", "lgs", "ngs-weighted"))
    stable = _get(res, "stable", 0.5)
    w = ngs_weights(setup.catalog.v_mag[stable.allocation.observed], grid)
    expect = sum(wi * _get(res, "lgs", 0.5, m).relative_yield for wi, m in zip(w, grid))
    assert _get(res, "ngs-weighted", 0.5).relative_yield == pytest.approx(expect)
    assert w.sum() == pytest.approx(1.0)
    # the paper's stated sample (section 4.3): ten V = 3 stars (nearest node 2) and
    # ninety V = 5 stars
    paper = (0.1 * _get(res, "lgs", 0.5, 2.0).relative_yield
             + 0.9 * _get(res, "lgs", 0.5, 5.0).relative_yield)
    assert _get(res, "ngs-paper-sample", 0.5).relative_yield == pytest.approx(paper)


def test_ngs_with_all_stars_at_one_magnitude_equals_lgs(setup):
    cat = setup.catalog
    v5 = dataclasses.replace(cat, v_mag=np.full(len(cat), 5.0))
    s2 = dataclasses.replace(setup, catalog=v5)
    n = len(cat)
    cm = setup.contrast_map
    a = allocate(completeness_curves(s2.photometry, contrast_profiles(cm, n, 5.0, p=P),
                                     0.5, P), P)
    b = allocate(completeness_curves(s2.photometry, contrast_profiles(
        cm, n, np.clip(v5.v_mag, -4, 11), p=P), 0.5, P), P)
    assert a.yield_eecs == pytest.approx(b.yield_eecs, rel=1e-12)


def _assert_pruning_is_exact(setup, full, curves, p):
    """The yields of the unpruned photometry ``full`` equal those of the setup's pruned
    one, for a bright and a faint guide star at both floors' extremes."""
    cm, cat = setup.contrast_map, setup.catalog
    for mag, f in ((-4.0, 0.1), (6.0, 0.5)):
        prof = contrast_profiles(cm, len(cat), mag, p=p)
        a = allocate(curves(full, prof, f, p), p)
        b = allocate(curves(setup.photometry, prof, f, p), p)
        assert a.yield_eecs == pytest.approx(b.yield_eecs, rel=1e-12)
    assert setup.n_planets_pruned > 0


def test_pruning_undetectable_planets_is_exact(setup, nearby):
    full_pop = draw_eec_population(setup.catalog, P, field_arcsec=(0.0, np.inf))
    full = planet_photometry(setup.catalog, setup.contrast_map, P, population=full_pop)
    _assert_pruning_is_exact(setup, full, completeness_curves, P)


def test_prepared_photometry_equals_a_fresh_computation_on_the_kept_planets(setup):
    """``prepare`` computes the detection terms once for every drawn planet and keeps the
    kept planets' rows (``_BandTerms.take``); they must equal the terms computed from
    scratch for the kept population, bit for bit, as must the characterisation terms."""
    from yieldao.yields.completeness import field_of_view_arcsec
    from yieldao.yields.scenarios import _prune
    cat, cm = setup.catalog, setup.contrast_map
    pop = draw_eec_population(cat, P, field_arcsec=field_of_view_arcsec(P))
    found = planet_photometry(cat, cm, P, population=pop, characterisation=False)
    assert found.characterisation is None
    keep = _prune(cat, found, [cm, setup.no_ao_map], min(P.noise_floor_fractions), P)
    fresh = planet_photometry(cat, cm, P, population=pop.take(keep))
    got = setup.photometry
    np.testing.assert_array_equal(got.star_index, fresh.star_index)
    for band in ("detection", "characterisation"):
        for name in ("cr_p", "b0", "leak", "nf", "usable", "i0", "w"):
            np.testing.assert_array_equal(getattr(getattr(got, band), name),
                                          getattr(getattr(fresh, band), name))
    assert setup.n_planets_pruned == int((~keep).sum()) > 0
    with pytest.raises(InputError, match="detection terms hold"):
        planet_photometry(cat, cm, P, population=pop.take(keep), detection=found.detection)


def test_tables_have_the_issue_columns(results, setup):
    s = summary_table(results)
    assert {"scenario", "floor_fraction", "yield_eecs", "relative_yield", "n_targets",
            "bound_gap_eecs"} <= set(s.columns)
    assert not s["yield_eecs"].isna().any()
    t = allocation_table(results, setup.catalog)
    assert {"star", "v_mag", "distance_pc", "visits", "total_time_s", "completeness",
            "expected_eecs"} <= set(t.columns)
    assert (t["visits"] == P.min_visits).all()


def test_scenario_errors_are_clear(setup):
    no_map = dataclasses.replace(setup, no_ao_map=None)
    with pytest.raises(InputError, match="no-ao"):
        run_scenarios(no_map, (0.5,), ("stable", "no-ao"))
    with pytest.raises(InputError, match="scenario"):
        run_scenarios(setup, (0.5,), ("stable", "nonsense"))
    with pytest.raises(InputError, match="cannot pay"):
        run_scenarios(setup, (0.5,), ("stable",), budget_s=0.1 * SECONDS_PER_DAY)
    with pytest.raises(InputError, match="floor"):
        prepare(setup.contrast_map, catalog=setup.catalog, params=P, floor_fractions=(-1,))


def test_regression_reduced_catalogue_yields(results):
    # Pinned from a run of this engine (after the example maps took the series-C open-loop
    # level from Table 1; seed 20220613, 1000 EECs/star, ExoCat-1 within 9 pc minus close
    # binaries = 123 stars, 0.25 yr). Changes in physics or defaults move these on purpose.
    # Re-pinned (issue 10): photometry now from the map -- its 10 % band (was 20 %),
    # its pupil's 152.8 m^2 (was 135), sky throughput ~0.31 (was T_core / 0.68) and
    # leakage normalised to the unocculted coronagraphic peak 0.083 (was A / D^2).
    pinned = {("stable", 0.5): 7.75512, ("no-ao", 0.5): 1.46328,
              ("stable", 0.1): 7.88496, ("no-ao", 0.1): 4.74192}
    for (name, f), value in pinned.items():
        assert _get(results, name, f).yield_eecs == pytest.approx(value, rel=1e-4)


def test_ayo_condition_on_real_curves(setup):
    # Discrete AYO condition: at the optimum each observed star sits on an envelope vertex
    # whose left slope >= the shadow price >= its right slope.
    from yieldao.yields.optimizer import concave_envelope

    cc = completeness_curves(setup.photometry, contrast_profiles(
        setup.contrast_map, len(setup.catalog), 2.0, p=P), 0.5, P)
    a = allocate(cc, P)
    lam = a.marginal_eecs_per_s
    ok = checked = 0
    for s in np.flatnonzero(a.observed):
        v = concave_envelope(cc.cost_s[s], cc.expected_eecs[s])
        where = np.flatnonzero(v == a.grid_index[s])
        if where.size == 0:
            continue  # moved off the envelope by the greedy top-up
        cx = np.r_[0.0, cc.cost_s[s, v]]
        vx = np.r_[0.0, cc.expected_eecs[s, v]]
        sl = np.diff(vx) / np.diff(cx)
        j = where[0]
        left = sl[j]
        right = sl[j + 1] if j + 1 < sl.size else 0.0
        checked += 1
        ok += (left >= lam * (1 - 1e-6)) and (right <= lam * (1 + 1e-6))
    assert checked >= 0.9 * a.n_targets
    assert ok >= checked - a.n_restored - 1


def test_pruning_is_exact_with_several_epochs(nearby):
    p3 = dataclasses.replace(P, detection_epochs=3, n_planets_per_star=300)
    cm = example_contrast_map()
    s = prepare(cm, catalog=nearby, params=p3)
    full = planet_photometry(s.catalog, cm, p3, population=draw_eec_population(
        s.catalog, p3, field_arcsec=(0.0, np.inf), n_epochs=3))
    prof = contrast_profiles(cm, len(s.catalog), 4.0, p=p3)
    a = allocate(completeness_curves(full, prof, 0.5, p3), p3)
    b = allocate(completeness_curves(s.photometry, prof, 0.5, p3), p3)
    assert a.yield_eecs == pytest.approx(b.yield_eecs, rel=1e-12)
    assert s.n_planets_pruned > 0


def test_maps_with_dark_hole_means_are_accepted(nearby):
    cm = example_contrast_map()
    cm = dataclasses.replace(cm, dark_hole_mean=cm.raw_contrast.mean(axis=1),
                             static_dark_hole_mean=float(cm.static_contrast.mean()))
    s = prepare(cm, catalog=nearby.subset(nearby.distance_pc < 5, "x"),
                params=dataclasses.replace(P, n_planets_per_star=200))
    assert run_scenarios(s, (0.5,), ("stable", "ngs"))[0].yield_eecs > 0


def test_time_grid_refinement_reports_the_discretisation_error(setup):
    from yieldao.yields.scenarios import grid_convergence
    prof = contrast_profiles(setup.contrast_map, len(setup.catalog), static=True, p=P)
    steps = grid_convergence(setup, prof, 0.5, max_doublings=2)
    assert steps[0][0] == P.time_grid_points and steps[0][2] is None
    assert [s[0] for s in steps] == [P.time_grid_points * 2 ** i for i in range(len(steps))]
    # a finer grid can only add feasible allocations: the yield does not drop by more
    # than the LP restoration noise, and the refinement converges to < 1 %
    assert all(s[2] > -0.01 for s in steps[1:])
    assert abs(steps[-1][2]) < 0.01


@pytest.fixture(scope="module")
def dyn_setup(nearby):
    return prepare(example_contrast_map(), catalog=nearby, no_ao_map=example_open_loop_map(),
                   params=PD)


def test_dynamic_pruning_of_whole_orbits_is_exact(dyn_setup):
    from yieldao.yields.revisits import dynamic_completeness_curves, orbit_photometry
    cm, cat = dyn_setup.contrast_map, dyn_setup.catalog
    full = orbit_photometry(cat, cm, PD, population=draw_eec_population(
        cat, PD, field_arcsec=(0.0, np.inf), n_epochs=1, whole_orbits=True))
    assert len(full) == PD.n_planets_per_star * len(cat)
    _assert_pruning_is_exact(dyn_setup, full, dynamic_completeness_curves, PD)


def test_dynamic_ngs_with_all_stars_at_one_magnitude_equals_lgs(dyn_setup):
    from yieldao.yields.scenarios import curves_for
    n, cm = len(dyn_setup.catalog), dyn_setup.contrast_map
    a = allocate(curves_for(dyn_setup, contrast_profiles(cm, n, 5.0, p=PD), 0.5), PD)
    b = allocate(curves_for(dyn_setup, contrast_profiles(cm, n, np.full(n, 5.0), p=PD), 0.5),
                 PD)
    assert a.yield_eecs == pytest.approx(b.yield_eecs, rel=1e-12)


def test_dynamic_scenarios_and_their_regression_values(dyn_setup, results):
    res = run_scenarios(dyn_setup, scenarios=("stable", "lgs", "no-ao"), lgs_magnitudes=(-4.0,))
    t = allocation_table(res, dyn_setup.catalog)
    assert t["visits"].between(PD.min_visits, PD.max_visits).all()
    assert set(t["delay_yr"].unique()) <= set(PD.revisit_delays_yr)
    for f in (0.5, 0.1):
        # revisits on the orbits detect more than the first visit alone, for the same time
        assert _get(res, "stable", f).yield_eecs > 1.3 * _get(results, "stable", f).yield_eecs
        assert _get(res, "lgs", f, -4.0).relative_yield > 0.95
    # Pinned from this engine (issue 26, dynamic completeness: 24 phase samples, 6-8 visits,
    # eight delays; seed 20220613, 1000 EECs/star, the 123 stars within 9 pc, 0.25 yr).
    pinned = {("stable", 0.5): 15.1728, ("no-ao", 0.5): 4.14984,
              ("stable", 0.1): 15.3578, ("no-ao", 0.1): 10.5646}
    for (name, f), value in pinned.items():
        assert _get(res, name, f).yield_eecs == pytest.approx(value, rel=1e-4)


def test_a_thread_pool_gives_the_same_results(setup):
    """run_scenarios evaluates its optimisations through ``mapper``: each is the same pure
    computation whichever thread runs it, so the results are identical bit for bit."""
    from concurrent.futures import ThreadPoolExecutor
    scen = ("stable", "lgs", "no-ao", "ngs-weighted", "ngs")
    serial = summary_table(run_scenarios(setup, (0.5, 0.1), scen, lgs_magnitudes=MAGS))
    with ThreadPoolExecutor(2) as pool:
        threaded = summary_table(run_scenarios(setup, (0.5, 0.1), scen, lgs_magnitudes=MAGS,
                                               mapper=pool.map))
    assert serial.equals(threaded)


def test_the_monte_carlo_error_is_the_spread_over_population_seeds(nearby):
    """The reported Monte-Carlo error (binomial, at the allocation) against the standard
    deviation of the stable yield over 24 independent populations (its own draws; the
    allocation re-optimised each time). Measured ratio 0.92 over 16 seeds; the sample
    standard deviation of 24 draws is within +-15 % (1 sigma) of the truth, so
    0.6-1.45 is a 3-sigma band."""
    cat = nearby.subset(nearby.distance_pc < 8.0, "d < 8 pc")
    ys, errs = [], []
    for seed in range(24):
        p = dataclasses.replace(P, n_planets_per_star=100, seed=seed)
        r = run_scenarios(prepare(example_contrast_map(), catalog=cat, params=p,
                                  floor_fractions=(0.1,)), (0.1,), ("stable",))[0]
        ys.append(r.yield_eecs)
        errs.append(r.mc_error_eecs)
    assert 0.6 < np.std(ys, ddof=1) / np.mean(errs) < 1.45
    assert np.all(np.asarray(errs) > 0)
