"""LQG (Kalman) controller per mode, evaluated in the paper's frequency-domain framework.

Beyond the paper: section 4.1.2 suggests Kalman estimators (Le Roux 2004, Kulcsar 2006,
Poyneer 2010) whose gains solve a Riccati equation. Here, per mode and per loop rate:

1. **Disturbance model** fitted to the mode's one-sided PSD: vibration lines (local maxima
   well above the line-free continuum, up to ``max_lines``; the detector of Table 1's
   peaks, :func:`yieldao._spectral.vibration_lines`) become AR(2) resonators with
   poles ``r e^{+-i 2 pi f0 T}``, ``r = e^{-2 pi gamma T}`` (gamma = half width at half
   maximum) and the line's variance; the continuum becomes an AR(1) with
   ``rho = e^{-2 pi f_c T}`` (f_c = frequency where the continuum falls to half its
   low-frequency level) and the continuum's variance. The state ``x`` stacks these blocks
   and the modal coefficient is ``C x``.
2. **Kalman filter** on the pseudo-open-loop measurement ``s_k = y_k + P(z) u_k``
   (``P`` = the sampled-data plant of :mod:`yieldao.ao.stability`, ``z^-2`` for one frame of
   delay) with measurement-noise variance ``R = N x rate/2`` (the flat one-sided noise PSD
   integrated over the noise band); steady-state gain from
   :func:`scipy.linalg.solve_discrete_are`.
3. **Command** ``u_k = C A^(d) x_hat_{k|k}`` with ``d = 1 + delay`` frames of prediction
   (minimum-variance control of the frame-averaged residual under the sampled-data model).
   The resulting rational controller ``K(z)`` from ``s`` to ``u`` closes the loop as
   ``H_con = K / (1 - P K) = A(z^-1) / (1 - sum b_n z^-n)``, i.e. the same ``(a, b)`` form as
   the predictive controller, so the rejection, noise transfer, margins and residuals are
   computed by exactly the same code as for the integrator and predictive controllers.

LQG carries no guaranteed margins and the design model is an approximation of the PSD,
so each (magnitude, mode) tries the nominal ``R`` and inflated ``R`` (detuning factors
``r_factors``) and keeps the best controller that passes the stability test and minimum
margins; the candidates designed at all magnitudes for a mode are then evaluated at every
magnitude and the best is kept (monotone in magnitude). Where none beats the optimised
integrator, the integrator is kept, and the returned mask says where.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import ss2tf

from .._spectral import line_free_continuum, vibration_lines
from ..defaults import LoopParams
from ..errors import InputError
from .optimize import (EvaluationGrid, FittedController, _acceptable, _check_noise,
                       transfer_integrals)

__all__ = ["fit_disturbance_model", "kalman_controller", "optimize_lqg"]


def _ar2_variance(r, theta):
    """Stationary variance of x_k = 2 r cos(theta) x_{k-1} - r^2 x_{k-2} + e_k per unit var(e)."""
    a1, a2 = 2 * r * np.cos(theta), -r ** 2
    return (1 - a2) / ((1 + a2) * ((1 - a2) ** 2 - a1 ** 2))


def fit_disturbance_model(freq_hz, psd_m2_per_hz, period_s, max_lines: int = 3,
                          line_threshold: float = 10.0):
    """State-space disturbance model ``x_{k+1} = A x_k + w``, ``a_k = C x_k``, ``cov(w) = Q``.

    Parameters
    ----------
    freq_hz, psd_m2_per_hz : (n_freq,)
        One mode's one-sided PSD (full resolution, 0 ... data Nyquist or more).
    period_s : float
        Loop period T; lines above the loop Nyquist are ignored (left to the continuum).
    max_lines : int
        Vibration lines modelled as AR(2) resonators.
    line_threshold : float
        A line's peak must exceed the line-free continuum by this factor.

    Returns
    -------
    A, C, Q : arrays (n_x, n_x), (1, n_x), (n_x, n_x); ``None`` if the PSD is zero.
    """
    f = np.asarray(freq_hz, float)
    p = np.asarray(psd_m2_per_hz, float)
    df = f[1] - f[0]
    total = np.trapezoid(p, f)
    if not total > 0:
        return None
    # continuum opened over 5 Hz (at least 9 bins): a resonator's Lorentzian wings are
    # broader than the Welch lines the table reports, and must not lift the continuum
    base = line_free_continuum(f, p, width=max(9, int(round(5.0 / df)) | 1))
    fnq = 0.5 / period_s
    lines = vibration_lines(f, p, min_excess=line_threshold, max_freq_hz=fnq,
                            continuum=base)[:max_lines]
    blocks_a, blocks_q, c = [], [], []
    line_var = 0.0
    for line in lines:
        var, f0, hwhm = line.variance, line.freq_hz, line.hwhm_hz
        r = np.exp(-2 * np.pi * hwhm * period_s)
        th = 2 * np.pi * f0 * period_s
        blocks_a.append(np.array([[2 * r * np.cos(th), -r ** 2], [1.0, 0.0]]))
        blocks_q.append(np.diag([var / _ar2_variance(r, th), 0.0]))
        c += [1.0, 0.0]
        line_var += var
    cont_var = max(total - line_var, 0.0)
    if cont_var > 0:
        level = base[f > 0][:max(3, int(round(0.5 / df)))].mean()
        below = np.flatnonzero((base < level / 2) & (f > 0))
        fc = f[below[0]] if below.size else fnq
        rho = np.exp(-2 * np.pi * max(fc, df) * period_s)
        blocks_a.append(np.array([[rho]]))
        blocks_q.append(np.array([[cont_var * (1 - rho ** 2)]]))
        c.append(1.0)
    n = sum(b.shape[0] for b in blocks_a)
    A = np.zeros((n, n))
    Q = np.zeros((n, n))
    k = 0
    for a_, q_ in zip(blocks_a, blocks_q):
        m = a_.shape[0]
        A[k:k + m, k:k + m] = a_
        Q[k:k + m, k:k + m] = q_
        k += m
    return A, np.array([c]), Q


def _riccati_doubling(A, C, Q, R, n_iter: int = 64, tol: float = 1e-13):
    """Prior covariance ``P = A P A^T - A P C^T (C P C^T + R)^-1 C P A^T + Q`` by the
    structure-preserving doubling algorithm (SDA; Chu, Fan & Lin 2005), the fallback when
    the QZ-based solver reports an ill-conditioned pencil (e.g. for very lightly damped
    lines).

    Written for the control-form equation in ``F = A^T``, ``G = C^T R^-1 C``, ``H = Q``:
    ``F_{k+1} = F_k W^-1 F_k``, ``G_{k+1} = G_k + F_k W^-1 G_k F_k^T``,
    ``H_{k+1} = H_k + F_k^T H_k W^-1 F_k`` with ``W = I + G_k H_k``. ``H_k`` is the
    Riccati recursion's iterate ``2^k`` (started from 0), so it converges quadratically
    where the recursion converges linearly (a line of damping ``r`` needs ~1 / (1 - r)
    recursion steps, 20000 or more: the recursion it replaces cost ~0.6 s per mode).
    Returns None if it does not converge to a finite matrix.
    """
    F = np.array(A.T, dtype=float)
    G = C.T @ np.linalg.solve(R, C)
    H = np.array(Q, dtype=float)
    eye = np.eye(F.shape[0])
    for _ in range(n_iter):
        W = eye + G @ H
        WF = np.linalg.solve(W, F)                       # W^-1 F
        WG = np.linalg.solve(W, G)                       # W^-1 G
        Hn = H + F.T @ H @ WF
        G = G + F @ WG @ F.T
        F = F @ WF
        if not np.all(np.isfinite(Hn)):
            return None
        if np.max(np.abs(Hn - H)) <= tol * max(np.max(np.abs(Hn)), 1e-300):
            return Hn
        H = Hn
    return None


def kalman_controller(A, C, Q, r_var: float, delay_frames: float = 1.0):
    """``(a, b)`` of the LQG controller ``H_con`` (see module notes) for one mode.

    ``delay_frames`` must be an integer number of frames (the sampled-data plant is then
    ``z^-(1 + delay)``). Returns None if the Riccati equation has no usable solution.
    """
    n_d = int(round(delay_frames))
    d = 1 + n_d
    scale = np.trace(Q) if np.trace(Q) > 0 else 1.0      # the gain is scale-invariant
    qs = Q / scale + 1e-12 * np.eye(A.shape[0])
    rr = np.array([[max(r_var / scale, 1e-12)]])
    try:
        P = solve_discrete_are(A.T, C.T, qs, rr)
    except (ValueError, np.linalg.LinAlgError):
        P = _riccati_doubling(A, C, qs, rr)
    if P is None or not np.all(np.isfinite(P)):
        return None
    L = P @ C.T @ np.linalg.inv(C @ P @ C.T + rr)
    M = (np.eye(A.shape[0]) - L @ C) @ A
    G = C @ np.linalg.matrix_power(A, d)
    num, den = ss2tf(M, L, G @ M, G @ L)
    num = np.atleast_2d(num)[0]
    # K(w) = num(w) / den(w) in w = z^-1 (ss2tf gives equal-degree polynomials in z)
    plant = np.zeros(d + 1)
    plant[d] = 1.0                                   # P(w) = w^d
    pk = np.convolve(plant, num)
    denom = np.zeros(max(den.size, pk.size))
    denom[:den.size] += den
    denom[:pk.size] -= pk
    denom = denom / den[0]
    a = num / den[0]
    b = -denom[1:]
    return a, b


def optimize_lqg(grid: EvaluationGrid, noise_psd_m2_per_hz, freq_hz, psd_m2_per_hz,
                 loop: LoopParams = LoopParams(), integrator=None,
                 r_factors=(1.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e4), max_lines: int = 3):
    """LQG controllers per (magnitude, mode), evaluated on ``grid`` (module notes).

    Parameters
    ----------
    grid : EvaluationGrid  of the loop rate
    noise_psd_m2_per_hz : (n_mag, n_modes)
    freq_hz, psd_m2_per_hz : the full-resolution input PSDs (for the model fit)
    integrator : FittedController of :func:`~yieldao.ao.optimize.optimize_integrator`, the
        fallback.

    Returns
    -------
    FittedController  (a : (n_mag, n_modes, k_a), b : (n_mag, n_modes, k_b); ``model_based``
    True where the Kalman controller is used)
    """
    n_modes = grid.psd_m2_per_hz.shape[0]
    noise = _check_noise(noise_psd_m2_per_hz, n_modes)
    n_mag = noise.shape[0]
    T = grid.period_s
    if abs(loop.pure_delay_frames - round(loop.pure_delay_frames)) > 1e-9:
        raise InputError(f"LQG needs an integer pure delay, got {loop.pure_delay_frames}")
    gain, var_int = integrator.gain, integrator.residual_variance_m2
    cands = {}   # (mag, mode) -> list of (a, b)
    for m in range(n_modes):
        model = fit_disturbance_model(freq_hz, psd_m2_per_hz[m], T, max_lines)
        if model is None:
            continue
        A, C, Q = model
        for i in range(n_mag):
            r0 = noise[i, m] * 0.5 / T
            ctrls = [kalman_controller(A, C, Q, r0 * f, loop.pure_delay_frames)
                     for f in r_factors]
            ctrls = [c for c in ctrls if c is not None]
            if ctrls:
                cands[(i, m)] = ctrls
    ka = max([len(a) for v in cands.values() for a, _ in v] + [1])
    kb = max([len(b) for v in cands.values() for _, b in v] + [1])
    a_out = np.zeros((n_mag, n_modes, ka))
    b_out = np.zeros((n_mag, n_modes, kb))
    a_out[..., 0] = gain
    b_out[..., 0] = 1.0
    var = np.array(var_int, dtype=float, copy=True)
    is_lqg = np.zeros((n_mag, n_modes), bool)
    if not cands:
        return FittedController(a_out, b_out, var, "lqg", is_lqg)
    keys = list(cands)
    flat_a = np.array([np.pad(a, (0, ka - len(a))) for k in keys for a, _ in cands[k]])
    flat_b = np.array([np.pad(b, (0, kb - len(b))) for k in keys for _, b in cands[k]])
    rows = np.array([k[1] for k in keys for _ in cands[k]])
    ok = _acceptable(T, flat_a, flat_b, loop)
    ep, en = transfer_integrals(grid, flat_a, flat_b, loop.pure_delay_frames, psd_rows=rows)
    # every acceptable candidate designed for a mode (at any magnitude and R inflation) is
    # evaluated at every magnitude: keeps the result monotone in magnitude
    for m in range(n_modes):
        sel = np.flatnonzero((rows == m) & ok)
        if sel.size == 0:
            continue
        jj = ep[sel][None, :] + noise[:, m, None] * en[sel][None, :]      # (mag, cand)
        best = np.argmin(jj, axis=1)
        jb = jj[np.arange(n_mag), best]
        better = jb < var[:, m]
        var[better, m] = jb[better]
        a_out[better, m] = flat_a[sel[best[better]]]
        b_out[better, m] = flat_b[sel[best[better]]]
        is_lqg[better, m] = True
    return FittedController(a_out, b_out, var, "lqg", is_lqg)
