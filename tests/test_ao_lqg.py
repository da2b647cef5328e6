"""LQG/Kalman controller in the frequency-domain framework (beyond the paper, section 4.1.2)."""
import numpy as np

from yieldao.ao.lqg import fit_disturbance_model, kalman_controller, optimize_lqg
from yieldao.ao.model import modal_residuals
from yieldao.ao.optimize import evaluation_grid, optimize_integrator
from yieldao.ao.stability import check_controller

from test_ao_optimize import MAGS, analytic_psd, lorentzian, noise_for  # noqa: E402


def test_random_walk_kalman_without_delay_is_an_integrator():
    """A = C = 1 (random walk), no delay: u = x_hat, H_con = L / (1 - z^-1) with the
    scalar Riccati gain L = P / (P + R), P = (Q + sqrt(Q^2 + 4 Q R)) / 2."""
    q, r = 1.0, 4.0
    a, b = kalman_controller(np.eye(1), np.eye(1), q * np.eye(1), r, delay_frames=0)
    p = (q + np.sqrt(q * q + 4 * q * r)) / 2
    gain = p / (p + r)
    np.testing.assert_allclose(a[0], gain, rtol=1e-6)
    np.testing.assert_allclose(a[1:], 0, atol=1e-9)
    np.testing.assert_allclose(b, np.r_[1.0, np.zeros(b.size - 1)], atol=1e-9)


def test_disturbance_model_finds_the_line_and_keeps_the_variance():
    f = np.linspace(0, 200, 1001)
    psd = lorentzian(f, 16.5, 0.3, 4e-24) + 1e-24 * np.exp(-f / 2) / 2
    A, C, Q = fit_disturbance_model(f, psd, 1e-2)
    lam = np.linalg.eigvals(A)
    freqs = np.abs(np.angle(lam)) / (2 * np.pi * 1e-2)
    assert np.any(np.abs(freqs - 16.5) < 0.3)
    # stationary variance of C x equals the PSD's variance
    from scipy.linalg import solve_discrete_lyapunov
    sig = solve_discrete_lyapunov(A, Q)
    np.testing.assert_allclose((C @ sig @ C.T)[0, 0], np.trapezoid(psd, f), rtol=0.05)


def test_lqg_acceptable_never_worse_than_integrator_and_catches_line():
    psd = analytic_psd()
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 100.0)
    noise = noise_for(100.0)
    integ = optimize_integrator(grid, noise)
    vi = integ.residual_variance_m2
    fit = optimize_lqg(grid, noise, psd.freq_hz, psd.psd_m2_per_hz, integrator=integ)
    a, b, v, is_lqg = fit.a, fit.b, fit.residual_variance_m2, fit.model_based
    assert np.all(v <= vi * (1 + 1e-12))
    assert np.all(check_controller(1e-2, a, b).acceptable)
    assert is_lqg[1, 2] and v[1, 2] < 0.75 * vi[1, 2]        # 16.5 Hz line at V = 0
    assert not is_lqg[:, 3].any()                            # zero-signal mode


def test_lqg_through_the_api():
    res = modal_residuals(analytic_psd(), MAGS[:2], 1000.0, "lqg")
    assert res.controller == "lqg" and np.all(res.gain_margin >= 2.5)


def _riccati_recursion(A, C, Q, R, n_iter=400000, tol=1e-15):
    """Reference: the plain Riccati recursion from P = Q, run to its fixed point."""
    P = Q.copy()
    for _ in range(n_iter):
        S = C @ P @ C.T + R
        Pn = A @ P @ A.T - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) + Q
        if np.max(np.abs(Pn - P)) <= tol * np.max(np.abs(Pn)):
            return Pn
        P = Pn
    return P


def test_riccati_doubling_solves_the_filter_riccati_equation():
    """The doubling fallback equals scipy's QZ solver on a well-conditioned model and the
    plain recursion's fixed point on a lightly damped line (where the recursion needs
    ~10^4 steps), and its residual in the Riccati equation is ~0."""
    from scipy.linalg import solve_discrete_are

    from yieldao.ao.lqg import _riccati_doubling
    T = 1e-3
    for r_line, r_var in ((0.95, 0.5), (0.9995, 1e-3)):
        w = 2 * np.pi * 40.0 * T
        A = np.zeros((3, 3))
        A[:2, :2] = [[2 * r_line * np.cos(w), -r_line ** 2], [1.0, 0.0]]
        A[2, 2] = 0.8
        C = np.array([[1.0, 0.0, 1.0]])
        Q = np.diag([1.0, 0.0, 0.3]) + 1e-12 * np.eye(3)
        R = np.array([[r_var]])
        P = _riccati_doubling(A, C, Q, R)
        S = C @ P @ C.T + R
        resid = A @ P @ A.T - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) + Q - P
        assert np.max(np.abs(resid)) < 1e-10 * np.max(np.abs(P))
        np.testing.assert_allclose(P, solve_discrete_are(A.T, C.T, Q, R), rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(P, _riccati_recursion(A, C, Q, R), rtol=1e-8, atol=1e-12)
