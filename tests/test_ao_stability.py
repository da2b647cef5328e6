"""The fast acceptability mask (yieldao.ao.stability.acceptable, a compiled loop) is the
full stability report's (check_controller(...).acceptable, numpy arrays): identical on random
controllers, and next to the margins except within rounding of a threshold; the -180 deg
touch at the loop's Nyquist frequency is a phase crossing in both."""
import numpy as np
import pytest

from yieldao.defaults import STABILITY_MARGINS as M  # the package's margins

from yieldao.ao.stability import (_POLE_TOLERANCE, _margin_factors, _schur_cohn_kernel, acceptable,
                                  characteristic_coefficients, check_controller, is_stable,
                                  margin_grid)
from yieldao.ao.transfer import integrator_coefficients, open_loop
from yieldao.errors import InputError


def _random_pq22(rng, n):
    """p = q = 2 controllers as the predictive optimiser draws them (box + perturbed
    integrators), plus the open loop."""
    half = n // 2
    box = rng.uniform([0, -1, -1, -1, -1], 1, (half, 5))
    pert = np.zeros((n - half, 5))
    pert[:, 0] = rng.uniform(0, 0.6, n - half)
    pert[:, 3] = 1.0
    pert += rng.normal(0, 0.1, pert.shape) * rng.uniform(0, 1, (pert.shape[0], 1))
    th = np.clip(np.concatenate([box, pert, np.zeros((1, 5))]), [0, -1, -1, -1, -1], 1)
    return th[:, :3], th[:, 3:]


def _near_margin(period, a, b, delay, n_bisect=44):
    """Scale ``a`` of each controller to both sides of its acceptability boundary
    (bisection on the full report): pairs of controllers ~1e-14 apart, one in, one out."""
    acting = np.any(a != 0, axis=1)
    a, b = a[acting], b[acting]
    lo = np.zeros(a.shape[0])
    hi = np.full(a.shape[0], 8.0)
    keep = ~check_controller(period, a * hi[:, None], b, delay, *M).acceptable
    a, b, lo, hi = a[keep], b[keep], lo[keep], hi[keep]
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        ok = check_controller(period, a * mid[:, None], b, delay, *M).acceptable
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    s = np.concatenate([lo, hi, np.nextafter(lo, hi), np.nextafter(hi, lo)])
    return np.tile(a, (4, 1)) * s[:, None], np.tile(b, (4, 1))


def _assert_same_mask_but_at_the_thresholds(period, a, b, delay, fast, gm=2.5, pm=45.0):
    """``fast`` equals the full report's mask, except where a margin lies within 1e-9
    (relative) of its threshold: there the two implementations' rounding may differ."""
    rep = check_controller(period, a, b, delay, gm, pm)
    diff = fast != rep.acceptable
    near = (np.abs(rep.gain_margin / gm - 1) < 1e-9) | \
        (np.abs(rep.phase_margin_deg / pm - 1) < 1e-9)
    assert not np.any(diff & ~near), np.flatnonzero(diff & ~near)
    return diff.sum()


@pytest.mark.parametrize("period, delay", [(1e-3, 1.0), (1e-2, 1.0), (1e-2, 0.4)])
def test_fast_mask_equals_full_report_on_random_and_near_margin_controllers(period, delay):
    rng = np.random.default_rng(7)
    a, b = _random_pq22(rng, 3000)
    box = rng.uniform([0, -1, -1, -1, -1], 1, (3000, 5))     # the box draws alone
    an, bn = _near_margin(period, a[:200], b[:200], delay)
    ai, bi = integrator_coefficients(np.concatenate([rng.uniform(0, 1.5, 1000), [0.0]]))
    ain, bin_ = _near_margin(period, ai[:100], bi[:100], delay)
    for aa, bb in ((a, b), (box[:, :3], box[:, 3:]), (ai, bi)):
        full = check_controller(period, aa, bb, delay, *M).acceptable
        fast = acceptable(period, aa, bb, delay, *M)
        assert fast.dtype == bool and fast.shape == full.shape
        np.testing.assert_array_equal(fast, full)
        assert full.any() and not full.all()        # both outcomes are exercised
    # pairs 1e-14 apart on either side of the boundary: rounding may split a few
    for aa, bb in ((an, bn), (ain, bin_)):
        fast = acceptable(period, aa, bb, delay, *M)
        n_diff = _assert_same_mask_but_at_the_thresholds(period, aa, bb, delay, fast)
        assert n_diff <= 0.02 * aa.shape[0]
        assert fast.any() and not fast.all()
    # other margin requirements
    for gm, pm in ((1.5, 30.0), (4.0, 60.0), (1.0, 0.0)):   # (1, 0): the paper's default
        np.testing.assert_array_equal(acceptable(period, a, b, delay, gm, pm),
                                      check_controller(period, a, b, delay, gm, pm).acceptable)


def test_near_margin_pairs_straddle_the_boundary():
    a, b = _random_pq22(np.random.default_rng(3), 200)
    an, bn = _near_margin(1e-3, a, b, 1.0)
    n = an.shape[0] // 4
    ok = acceptable(1e-3, an, bn, 1.0, *M)
    assert n > 20 and ok[:n].mean() > 0.95 and ok[n:2 * n].mean() < 0.05
    rel = np.abs(an[n:2 * n] - an[:n]).max() / np.abs(an[:n]).max()
    assert rel < 1e-12


def test_minus_180_at_nyquist_is_a_phase_crossing_whatever_the_rounding():
    """With one frame of delay a real controller's L(1/2T) is real: when it is negative the
    Nyquist contour meets the negative real axis at the band's end, and the gain margin is
    1 / |L(1/2T)| there. (Found by the compiled margin test: the numpy arrays had counted
    it only when rounding put the phase a hair below -180 deg, 2 of 3 such controllers.)"""
    period = 1e-3
    f = margin_grid(period)
    a = np.array([[0.53524765, -0.26584178, -0.16631465], [0.77254301, 0.3277947, 0.48330911],
                  [0.3822737, -0.61161688, -0.17893118]])
    b = np.array([[-0.90141609, 0.41806781], [-0.94625613, 0.56266971],
                  [-0.87483911, 0.85189434]])
    L = open_loop(f, period, a, b, 1.0)
    # real up to rounding: sin(k pi) of libm's exp and the products leave ~4 eps of |L|
    # (3.5e-16 measured against the former absolute 1e-15); house floor 1e-10 of |L|
    assert np.all(L[:, -1].real < 0) and np.all(np.abs(L[:, -1].imag) < 1e-10 * np.abs(L[:, -1]))
    rep = check_controller(period, a, b, 1.0, *M)
    # the report's margin (its own evaluation of L on the grid) against open_loop's: other
    # roundings of the same products, a few eps; house floor 1e-10
    np.testing.assert_allclose(rep.gain_margin, 1 / np.abs(L[:, -1]), rtol=1e-10)
    np.testing.assert_allclose(rep.f_phase_crossing_hz, f[-1])
    assert np.all(rep.gain_margin < 2.5) and np.all(rep.stable)
    assert not acceptable(period, a, b, 1.0, *M).any()
    assert not rep.acceptable.any()
    # a phase a hair either side of -180 deg at the last point gives the same margin
    from yieldao.ao.stability import margins_from_response
    for eps in (-1e-14, 0.0, 1e-14):
        Le = L.copy()
        Le[:, -1] = np.abs(L[:, -1]) * np.exp(1j * (np.pi + eps))
        np.testing.assert_allclose(margins_from_response(f, Le)[0], rep.gain_margin,
                                   rtol=1e-9)
    zr, _, _ = _margin_factors(1e-3, 1.0, 256, 3)
    assert not zr.flags.writeable


@pytest.mark.parametrize("delay, orders", [(1.0, (2, 2)), (0.4, (2, 2)), (2.3, (3, 1)),
                                           (1.0, (0, 1))])
def test_schur_cohn_pole_test_equals_the_companion_eigenvalues(delay, orders):
    """The compiled Schur-Cohn test of acceptable() gives is_stable's answer (eigenvalues of
    the companion matrix, modulus < 1 - 1e-9) on random controllers of several orders and
    delays; and on integrators with one frame of delay (poles sqrt(g): the boundary is
    g = (1 - 1e-9)^2) on both sides of the boundary, 1e-7 away from it."""
    p, q = orders
    rng = np.random.default_rng(11)
    th = rng.uniform(np.r_[0.0, -np.ones(p + q)] * 1.5, 1.5, (4000, p + 1 + q))
    a, b = th[:, :p + 1], th[:, p + 1:]
    c = characteristic_coefficients(a, b, delay)
    got = np.empty(a.shape[0], dtype=bool)
    _schur_cohn_kernel(np.ascontiguousarray(c), _POLE_TOLERANCE, got)
    ref = is_stable(a, b, delay)
    np.testing.assert_array_equal(got, ref)
    assert 0.05 < ref.mean() < 0.95
    g = _POLE_TOLERANCE ** 2 * np.array([1 - 1e-7, 1 + 1e-7])
    ai, bi = integrator_coefficients(g)
    ok = np.empty(2, dtype=bool)
    _schur_cohn_kernel(np.ascontiguousarray(characteristic_coefficients(ai, bi, 1.0)),
                       _POLE_TOLERANCE, ok)
    assert ok.tolist() == [True, False] == is_stable(ai, bi, 1.0).tolist()


def test_fast_mask_rejects_bad_input():
    with pytest.raises(InputError):
        acceptable(1e-3, [[np.nan, 0.0]], [[1.0]])
    with pytest.raises(InputError):
        acceptable(-1e-3, [[0.5]], [[1.0]])
    with pytest.raises(InputError):
        acceptable(1e-3, [[0.5]], [[1.0]], delay_frames=-1.0)
