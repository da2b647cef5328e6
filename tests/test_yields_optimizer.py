"""Convex allocation: envelope, budget and caps, AYO's equal-marginal condition, vs SLSQP."""
import dataclasses

import numpy as np
import pytest

from yieldao import InputError
from yieldao.defaults import SECONDS_PER_DAY, YieldParams
from yieldao.yields.optimizer import (allocate, allocate_slsqp, concave_envelope,
                                      interpolated_yield)

from yields_helpers import smooth_curves


def test_concave_envelope_is_above_points_with_decreasing_slopes():
    rng = np.random.default_rng(0)
    cost = np.cumsum(rng.uniform(0.1, 1.0, 60)) + 5.0  # fixed cost before the first point
    val = np.maximum.accumulate(rng.uniform(0, 1, 60) ** 3)
    v = concave_envelope(cost, val)
    cx = np.r_[0.0, cost[v]]
    vx = np.r_[0.0, val[v]]
    slopes = np.diff(vx) / np.diff(cx)
    assert np.all(np.diff(slopes) < 0)
    assert np.all(np.interp(cost, cx, vx, right=vx[-1]) >= val - 1e-12)
    assert val[v[-1]] == val.max()


def _envelope_python(c, v):
    """Reference: the monotone chain as a plain Python loop (concave_envelope before it
    was compiled)."""
    hull, pc, pv = [], [0.0], [0.0]
    for k in range(c.size):
        if v[k] <= (pv[-1] if hull else 0.0):
            continue
        while hull and (pv[-1] - pv[-2]) * (c[k] - pc[-2]) <= (v[k] - pv[-2]) * (pc[-1] - pc[-2]):
            hull.pop()
            pc.pop()
            pv.pop()
        hull.append(k)
        pc.append(c[k])
        pv.append(v[k])
    return np.asarray(hull, dtype=np.int64)


def test_compiled_envelope_equals_the_python_monotone_chain():
    """Same vertices as the Python loop on random, collinear, tied and all-zero curves."""
    rng = np.random.default_rng(4)
    cases = []
    for n in (1, 2, 3, 17, 200):
        cost = np.cumsum(rng.uniform(0.1, 1.0, n)) + 5.0
        cases.append((cost, np.maximum.accumulate(rng.uniform(0, 1, n) ** 3)))
        cases.append((cost, np.round(np.maximum.accumulate(rng.uniform(0, 1, n)), 1)))  # ties
    line = np.arange(1.0, 11.0)
    cases += [(line, 0.5 * line), (line, np.zeros(10)), (line, np.minimum(line, 4.0))]
    for cost, val in cases:
        got = concave_envelope(cost, val)
        assert got.dtype == np.int64
        np.testing.assert_array_equal(got, _envelope_python(cost, val))


def test_allocation_respects_budget_and_per_star_caps():
    cc = smooth_curves(40, points=120)
    budget = 60 * SECONDS_PER_DAY
    cap = 4 * SECONDS_PER_DAY
    p = dataclasses.replace(YieldParams(), max_time_per_star_s=cap)
    a = allocate(cc, p, budget_s=budget)
    assert a.used_s <= budget * (1 + 1e-9)
    assert np.all(a.total_time_s <= cap)
    assert a.n_targets > 0
    assert a.upper_bound_eecs >= a.yield_eecs > 0
    assert a.gap_eecs / a.upper_bound_eecs < 0.02
    uncapped = allocate(cc, YieldParams(), budget_s=budget)
    assert uncapped.yield_eecs >= a.yield_eecs - 1e-12
    assert np.isfinite(a.expected_eecs).all()


def test_ayo_condition_equal_marginal_benefit_at_the_optimum():
    cc = smooth_curves(30, points=400)
    a = allocate(cc, YieldParams(), budget_s=80 * SECONDS_PER_DAY)
    lam = a.marginal_eecs_per_s
    assert lam > 0
    obs = np.flatnonzero(a.observed)
    assert obs.size >= 5
    j = a.grid_index[obs]
    inner = (j > 0) & (j < cc.time_grid_s.size - 1)
    s, j = obs[inner], j[inner]
    c, y = cc.cost_s, cc.expected_eecs
    slope = (y[s, j + 1] - y[s, j - 1]) / (c[s, j + 1] - c[s, j - 1])
    # every observed star sits where dC/dt equals the budget's shadow price
    np.testing.assert_allclose(slope, lam, rtol=0.08)
    # an unobserved star's best average rate from the origin is below the shadow price
    unobs = np.flatnonzero(~a.observed)
    if unobs.size:
        assert np.max(y[unobs] / c[unobs]) <= lam * (1 + 1e-6)


def test_convex_allocation_beats_or_matches_slsqp():
    cc = smooth_curves(25, points=80, seed=5)
    budget = 40 * SECONDS_PER_DAY
    a = allocate(cc, YieldParams(), budget_s=budget)
    res = allocate_slsqp(cc, budget)
    t_sq, y_sq = res.time_s, res.yield_eecs
    assert res.n_iterations >= 1 and isinstance(res.converged, bool)
    assert t_sq.sum() <= budget * (1 + 1e-6)
    assert a.yield_eecs >= y_sq - 1e-9
    assert a.upper_bound_eecs >= y_sq - 1e-9
    assert interpolated_yield(cc, a.total_time_s).sum() == pytest.approx(a.yield_eecs)


def test_impossible_budgets_are_clear_errors_and_no_target_gives_zero():
    cc = smooth_curves(5, points=40)
    with pytest.raises(InputError, match="cannot pay for a single target"):
        allocate(cc, YieldParams(), budget_s=3600.0)
    with pytest.raises(InputError, match="budget"):
        allocate(cc, YieldParams(), budget_s=0.0)
    with pytest.raises(InputError, match="budget"):
        allocate(cc, YieldParams(), budget_s=float("nan"))
    dark = dataclasses.replace(cc, expected_eecs=np.zeros_like(cc.expected_eecs),
                               completeness=np.zeros_like(cc.completeness))
    a = allocate(dark, YieldParams())
    assert a.yield_eecs == 0.0 and a.n_targets == 0 and a.upper_bound_eecs == 0.0


def test_closed_form_lp_optimum_equals_highs_and_clarabel():
    """The default closed-form optimum of the envelope LP against two LP solvers: same
    bound, same shadow price, and (HiGHS's vertex solution) the same restored allocation."""
    for seed, budget_days in ((2, 30), (5, 8), (11, 400)):
        cc = smooth_curves(20, points=60, seed=seed)
        a = allocate(cc, YieldParams(), budget_s=budget_days * SECONDS_PER_DAY)
        assert a.solver == "exact"
        h = allocate(cc, YieldParams(), budget_s=budget_days * SECONDS_PER_DAY, solver="HIGHS")
        b = allocate(cc, YieldParams(), budget_s=budget_days * SECONDS_PER_DAY,
                     solver="CLARABEL")
        assert h.solver == "HIGHS" and b.solver == "CLARABEL"
        assert a.upper_bound_eecs == pytest.approx(h.upper_bound_eecs, rel=1e-9)
        assert b.upper_bound_eecs == pytest.approx(a.upper_bound_eecs, rel=1e-5)
        assert a.marginal_eecs_per_s == pytest.approx(h.marginal_eecs_per_s, rel=1e-6, abs=1e-18)
        np.testing.assert_array_equal(a.grid_index, h.grid_index)
        assert a.yield_eecs == pytest.approx(h.yield_eecs, rel=1e-12)
        assert b.yield_eecs == pytest.approx(a.yield_eecs, rel=1e-3)
    with pytest.raises(InputError, match="solver"):
        allocate(cc, YieldParams(), solver="GUROBI")


def test_lp_bound_equals_fractional_knapsack_closed_form():
    # The envelope LP has one budget row: its optimum fills segments by decreasing slope.
    cc = smooth_curves(30, points=50, seed=7)
    budget = 25 * SECONDS_PER_DAY
    a = allocate(cc, YieldParams(), budget_s=budget, solver="HIGHS")
    dc, dv = [], []
    for s in range(cc.n_stars):
        v = concave_envelope(cc.cost_s[s], cc.expected_eecs[s])
        dc.append(np.diff(np.r_[0.0, cc.cost_s[s, v]]))
        dv.append(np.diff(np.r_[0.0, cc.expected_eecs[s, v]]))
    dc, dv = np.concatenate(dc), np.concatenate(dv)
    order = np.argsort(-dv / dc)
    filled = np.minimum(np.cumsum(dc[order]), budget)
    take = np.diff(np.r_[0.0, filled])
    bound = float(np.sum(take * (dv / dc)[order]))
    assert a.upper_bound_eecs == pytest.approx(bound, rel=1e-6)
    # the shadow price is the slope of the segment the budget ends in
    last = order[np.searchsorted(np.cumsum(dc[order]), budget)]
    assert a.marginal_eecs_per_s == pytest.approx(dv[last] / dc[last], rel=1e-6)


def test_envelope_properties_hypothesis():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=60, deadline=None)
    @given(st.lists(st.tuples(st.floats(0.01, 10.0), st.floats(0.0, 1.0)), min_size=1,
                    max_size=30))
    def check(steps):
        cost = np.cumsum([s[0] for s in steps])
        val = np.maximum.accumulate([s[1] for s in steps])
        v = concave_envelope(cost, val)
        if val.max() == 0:
            assert v.size == 0
            return
        cx, vx = np.r_[0.0, cost[v]], np.r_[0.0, val[v]]
        assert np.all(np.diff(np.diff(vx) / np.diff(cx)) < 1e-12)
        assert np.all(np.interp(cost, cx, vx, right=vx[-1]) >= val - 1e-9)

    check()


def test_vectorised_interpolation_matches_np_interp_per_star():
    cc = smooth_curves(12, points=30, seed=3)
    rng = np.random.default_rng(0)
    t = rng.uniform(0, 1.2 * cc.cost_s[:, -1].max(), cc.n_stars)
    t[0] = 0.0
    t[1] = cc.cost_s[1, 5]                 # on a node
    ref = [np.interp(t[s], np.r_[0.0, cc.cost_s[s]], np.r_[0.0, cc.expected_eecs[s]],
                     right=cc.expected_eecs[s, -1]) for s in range(cc.n_stars)]
    # y0 + slope (t - c0) against np.interp's own evaluation: a few roundings (the value at
    # t = 0 is 0, hence the atol); house floor 1e-10
    np.testing.assert_allclose(interpolated_yield(cc, t), ref, rtol=1e-10, atol=1e-15)
