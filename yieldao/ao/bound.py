"""Minimum-variance bound of any linear controller per mode, exact sampled-data model.

Beyond the paper (issue 11): the paper optimises a 1- or 5-parameter controller (eqs.
8 (``optimize_SI``), 9 (``optimize_PC``)); how far those are from the *best possible* linear
controller on the same PSDs, sensor noise and loop timing is measured here.

Sampled-data model (the one of :mod:`yieldao.ao.stability`, integer pure delay ``n``):

* the WFS integrates over frame k and returns the frame average ``y_k`` of the modal
  coefficient (minus the correction) plus white noise of variance
  ``sigma_n^2 = N rate / 2`` (``N`` the flat one-sided noise PSD of
  :func:`yieldao.ao.wfs.modal_noise_psd`, paper eq. 32 (``Pixel_PSD_noise``));
* the command computed from frames ``<= k - d`` (``d = 1 + n``; one frame of delay ->
  ``d = 2``) is held over frame k by the DAC (zero-order hold), on the WFS frame grid.

The time-averaged variance of the continuous residual then splits exactly into

    sigma^2 = [var(phi) - var(y)]  +  E[(y_k - u_k)^2]

(the cross term vanishes because ``u_k`` is constant over a frame and ``phi - y_k``
averages to zero over it). The first term, the *intra-frame* variance
``int PSD(f) (1 - sinc^2(f T)) df``, no piecewise-constant command can remove. The second
is a d-step prediction of the sampled process ``y`` from noisy samples, whose minimum over
*all* causal linear controllers (Youla: any stabilising controller of the stable plant
``z^-d`` is ``C = Q / (1 - z^-d Q)`` with ``u = z^-d Q (m + u)``, the pseudo-open-loop
measurement) is the Wiener-Kolmogorov prediction error, computed by spectral
factorisation of the observation spectrum (cepstrum; Kolmogorov-Szego formula for the
innovation variance):

    s = y + n = G eps,  G monic minimum phase,  var(eps) = exp(mean log Phi_s)
    min E[(y_k - u_k)^2] = var(eps) (1 + g_1^2 + ... + g_{d-1}^2) - var(n)

(:func:`prediction_error`; the g_j follow from the first d cepstral coefficients of
``Phi_s``, i.e. integrals of ``log Phi_s``). ``Phi_y`` is the folded
(aliased) spectrum of the frame averages, ``sum_m PSD2(f + m/T) sinc^2((f + m/T) T)``
(two-sided). Margins are not imposed: the bound is the reference every realizable
controller (integrator, predictive, LQG, with or without margins) must stay above --
evaluated in the same sampled-data model by :func:`sampled_data_residual` (tests). The
paper's *hybrid* model (:mod:`yieldao.ao.transfer`) ignores aliasing and DAC imaging, so
its residuals can differ from the exact ones by a few per cent at 1 kHz (more at 100 Hz
where the data band reaches 4 loop Nyquists).

The bound is a number, not a finite-order controller: the Wiener controller of a PSD with
a steep low-frequency end and narrow lines has an impulse response far longer than any
controller the package optimises, so :func:`yieldao.ao.model.modal_residuals` with
``controller="bound"`` returns NaN coefficients.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError, check_integer, check_positive
from .optimize import _trapezoid_weights as _weights
from .optimize import evaluation_grid
from .stability import is_stable

__all__ = ["folded_spectrum", "intra_frame_variance", "prediction_error",
           "sampled_data_residual", "sampled_data_residual_parts", "minimum_variance_bound",
           "BoundResult"]



def _full_grid(freq_hz, psd_m2_per_hz, rate_hz, extrapolation):
    g = evaluation_grid(freq_hz, psd_m2_per_hz, rate_hz, extrapolation, relative_resolution=0.0)
    return g.freq_hz, g.psd_m2_per_hz


def folded_spectrum(freq_hz, psd_m2_per_hz, rate_hz: float):
    """Discrete spectrum of the frame averages ``y_k`` on normalised frequencies ``[0, 1/2]``.

    The grid is the data frequencies folded into the loop's baseband (``nu = f T`` mod 1,
    mirrored into ``[0, 1/2]``), so it keeps the data's resolution -- the low-frequency
    end of a steep PSD is what sets the predictability of a fast loop, and a uniform FFT
    grid would need ~1e6 points to resolve it.

    Parameters
    ----------
    freq_hz : (n_f,)  0 ... f_max, increasing
    psd_m2_per_hz : (n_modes, n_f)  one-sided PSD of the modal coefficient
    rate_hz : float  loop (frame) rate 1/T

    Returns
    -------
    nu : (n_nu,)  normalised frequency on [0, 1/2]
    weight : (n_nu,)  trapezoid weights, sum 1/2
    p_y : (n_modes, n_nu)  two-sided spectral density of y in normalised frequency:
        ``2 p_y @ weight = var(y) = int PSD sinc^2(f T) df`` (trapezoid of the data,
        up to the linear interpolation of the folded images).
    """
    f = np.asarray(freq_hz, float)
    p = np.atleast_2d(np.asarray(psd_m2_per_hz, float))
    T = 1.0 / rate_hz
    s2 = p * np.sinc(f * T) ** 2                    # one-sided PSD of the frame average
    x = np.mod(f * T, 1.0)
    x = np.minimum(x, 1.0 - x)
    nu = np.unique(np.concatenate([[0.0, 0.5], np.round(x, 12)]))
    fmax = f[-1]
    m_hi = int(np.ceil(fmax * T)) + 1
    out = np.zeros((p.shape[0], nu.size))
    for m in range(-m_hi, m_hi + 1):
        fa = np.abs(nu + m) * rate_hz             # |f| of the image, two-sided -> one-sided
        sel = fa <= fmax * (1 + 1e-12)
        if not sel.any():
            continue
        for i in range(p.shape[0]):
            out[i, sel] += 0.5 * rate_hz * np.interp(fa[sel], f, s2[i])
    return nu, _weights(nu), out


def intra_frame_variance(freq_hz, psd_m2_per_hz, rate_hz: float) -> np.ndarray:
    """``int PSD(f) (1 - sinc^2(f T)) df`` (n_modes,): variance inside one frame that no
    command held over the frame can remove (module notes)."""
    f = np.asarray(freq_hz, float)
    p = np.atleast_2d(np.asarray(psd_m2_per_hz, float))
    return (p * (1.0 - np.sinc(f / rate_hz) ** 2)) @ _weights(f)


def prediction_error(nu, weight, p_y, noise_var, d: int):
    """Minimum d-step prediction error of ``y`` from ``s = y + n`` (``n`` white, variance
    ``noise_var``), exact for any spectrum (module notes).

    With ``s = G eps`` (``G = 1 + g_1 z^-1 + ...`` monic minimum phase, ``var(eps) =
    exp(c_0)``, ``log G = sum_{k >= 1} c_k z^-k``, ``c_k`` the cepstrum of ``s``), the
    innovations give ``E[y_k eps_{k-j}] = g_j var(eps)`` for ``j >= 1`` (the noise is white),
    so the error of the best estimate from ``eps_{<= k-d}`` is::

        var(y) - var(eps) sum_{j >= d} g_j^2 = var(eps) (1 + g_1^2 + ... + g_{d-1}^2) - noise_var

    (``d = 1``: the one-step prediction error ``var(eps) - noise_var``, Kolmogorov-Szego).
    Only the integrals ``c_k = 2 int_0^{1/2} log(p_s) cos(2 pi k nu) dnu``, ``k < d``, are
    needed, evaluated on the (non-uniform) grid of :func:`folded_spectrum`.

    Parameters
    ----------
    nu, weight : (n_nu,)  from :func:`folded_spectrum`
    p_y : (..., n_nu)  two-sided density of y
    noise_var : (...)  per-sample noise variance (> 0; a tiny floor is applied)
    d : int >= 1

    Returns
    -------
    (...) minimum error variance, clipped to ``[0, var(y)]``.
    """
    d = check_integer("d", d, 1)
    p_y = np.asarray(p_y, float)
    var_y = 2.0 * p_y @ weight
    nv = np.asarray(noise_var, float)
    floor = 1e-14 * np.maximum(var_y, np.finfo(float).tiny)
    nv = np.maximum(nv, floor)
    ls = np.log(p_y + nv[..., None])
    c = np.stack([2.0 * (ls * np.cos(2 * np.pi * k * nu)) @ weight for k in range(d)], -1)
    g = [np.ones_like(c[..., 0])]
    for j in range(1, d):
        g.append(sum(k * c[..., k] * g[j - k] for k in range(1, j + 1)) / j)
    var_eps = np.exp(c[..., 0])
    err = var_eps * sum(gj ** 2 for gj in g) - nv
    return np.clip(err, 0.0, var_y)


def _sampled_inputs(freq_hz, psd_m2_per_hz, rate_hz, noise_psd_m2_per_hz, delay_frames,
                    extrapolation):
    """Shared set-up of the sampled-data model: prediction distance ``d``, noise levels
    (n_mag, n_modes), folded spectrum of the frame averages and intra-frame variance."""
    d = 1 + _integer_delay(delay_frames)
    noise = np.atleast_2d(np.asarray(noise_psd_m2_per_hz, float))
    f, p = _full_grid(freq_hz, psd_m2_per_hz, rate_hz, extrapolation)
    if p.shape[0] != noise.shape[1]:
        raise InputError(f"noise has {noise.shape[1]} modes, the PSD has {p.shape[0]}")
    nu, w, p_y = folded_spectrum(f, p, rate_hz)
    return d, noise, nu, w, p_y, intra_frame_variance(f, p, rate_hz)


def sampled_data_residual_parts(freq_hz, psd_m2_per_hz, rate_hz: float, a, b,
                                noise_psd_m2_per_hz, delay_frames: float = 1.0,
                                extrapolation: str = "zero") -> dict:
    """Residual variance of controllers ``(a, b)`` in the exact sampled-data model [m^2],
    split into its three parts -- the one home of this formula (the bound's reference
    and the closed form the time-domain simulator of :mod:`yieldao.ao.simulate` must
    reproduce).

    For an integer delay the command is held over each frame and the loop seen by the
    controller is discrete, ``ubar = z^-d C (ybar - ubar + n)`` (``d = 1 + delay``). With
    ``w = wbar + (w - wbar)`` inside each frame::

        <r^2> = [<w^2> - <wbar^2>]                 intra-frame (never seen by the WFS)
                + int |S|^2 S_wbar                  sampled rejection, with aliasing
                + N int |T|^2                       noise

    ``S = B / (B + z^-d A)``, ``T = z^-d A / (B + z^-d A)`` on the folded spectrum of the
    frame averages (:func:`folded_spectrum`). It keeps the aliasing and the DAC hold that
    the paper's hybrid model (:func:`yieldao.ao.optimize.residual_variance`) approximates.

    Parameters
    ----------
    freq_hz, psd_m2_per_hz : (n_f,), (n_modes, n_f)  one-sided input PSDs
    a, b : (n_mag, n_modes, k_a), (n_mag, n_modes, k_b)  (or broadcastable)
    noise_psd_m2_per_hz : (n_mag, n_modes)  flat one-sided noise level on 0 ... rate/2
    delay_frames : integer pure delay (d = 1 + delay_frames)

    Returns
    -------
    dict of (n_mag, n_modes) arrays ``total`` (inf where the sampled-data loop is
    unstable), ``disturbance``, ``noise`` and ``intra_frame``.
    """
    d, noise, nu, w, p_y, intra = _sampled_inputs(freq_hz, psd_m2_per_hz, rate_hz,
                                                  noise_psd_m2_per_hz, delay_frames,
                                                  extrapolation)
    n_mag, n_modes = noise.shape
    a = np.broadcast_to(np.asarray(a, float), (n_mag, n_modes) + np.shape(a)[-1:])
    b = np.broadcast_to(np.asarray(b, float), (n_mag, n_modes) + np.shape(b)[-1:])
    za = np.exp(-2j * np.pi * np.outer(np.arange(a.shape[-1]), nu))
    zb = np.exp(-2j * np.pi * np.outer(np.arange(1, b.shape[-1] + 1), nu))
    A = a @ za
    B = 1.0 - b @ zb if b.shape[-1] else np.ones_like(A)
    P = np.exp(-2j * np.pi * nu * d)
    char = B + P * A
    open_ = np.all(a == 0, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s2 = np.abs(B / char) ** 2
        t2 = np.abs(P * A / char) ** 2
    s2 = np.where(open_[..., None], 1.0, s2)
    t2 = np.where(open_[..., None], 0.0, t2)
    s2 = np.where(np.isfinite(s2), s2, 0.0)     # integrator pole at nu = 0: S(0) = 0
    sig_n = noise * rate_hz / 2.0
    dist = 2.0 * ((s2 * p_y[None]) @ w)
    noise_part = 2.0 * (t2 @ w) * sig_n
    intra = np.broadcast_to(intra[None], dist.shape)
    var = dist + noise_part + intra
    stable = is_stable(a.reshape(-1, a.shape[-1]), b.reshape(-1, b.shape[-1]),
                       delay_frames).reshape(n_mag, n_modes) | open_
    return {"total": np.where(stable & np.isfinite(var), var, np.inf),
            "disturbance": dist, "noise": noise_part, "intra_frame": intra.copy()}


def sampled_data_residual(freq_hz, psd_m2_per_hz, rate_hz: float, a, b, noise_psd_m2_per_hz,
                          delay_frames: float = 1.0, extrapolation: str = "zero"):
    """(n_mag, n_modes) total of :func:`sampled_data_residual_parts` (inf where unstable)."""
    return sampled_data_residual_parts(freq_hz, psd_m2_per_hz, rate_hz, a, b,
                                       noise_psd_m2_per_hz, delay_frames,
                                       extrapolation)["total"]


def _integer_delay(delay_frames):
    if not np.isfinite(delay_frames) or delay_frames < 0 or \
            abs(delay_frames - round(delay_frames)) > 1e-9:
        raise InputError(f"the sampled-data bound needs an integer pure delay >= 0, got "
                         f"delay_frames = {delay_frames!r}")
    return int(round(delay_frames))


class BoundResult:
    """Minimum-variance bound per (magnitude, mode) and its parts [m^2].

    variance_m2 : (n_mag, n_modes)  total bound
    prediction_m2 : (n_mag, n_modes)  minimum ``E[(y_k - u_k)^2]`` (servo + noise)
    intra_frame_m2 : (n_modes,)  unavoidable intra-frame variance
    """

    def __init__(self, variance_m2, prediction_m2, intra_frame_m2):
        self.variance_m2 = variance_m2
        self.prediction_m2 = prediction_m2
        self.intra_frame_m2 = intra_frame_m2


def minimum_variance_bound(freq_hz, psd_m2_per_hz, rate_hz: float, noise_psd_m2_per_hz,
                           delay_frames: float = 1.0, extrapolation: str = "zero") -> BoundResult:
    """Minimum residual variance of any causal linear controller (module notes).

    Parameters
    ----------
    freq_hz, psd_m2_per_hz : (n_f,), (n_modes, n_f)  one-sided modal PSDs (data band)
    rate_hz : float  loop rate
    noise_psd_m2_per_hz : (n_mag, n_modes)  flat one-sided noise level on 0 ... rate/2
    delay_frames : integer pure delay (``d = 1 + delay_frames`` frames of prediction)
    extrapolation : as :func:`yieldao.ao.optimize.evaluation_grid` (same PSD as the
        controllers are evaluated on)
    """
    check_positive("rate_hz", rate_hz)
    d, noise, nu, w, p_y, intra = _sampled_inputs(freq_hz, psd_m2_per_hz, rate_hz,
                                                  noise_psd_m2_per_hz, delay_frames,
                                                  extrapolation)
    n_mag, n_modes = noise.shape
    sig_n = noise * rate_hz / 2.0
    err = prediction_error(nu, w, p_y[None], sig_n, d)
    return BoundResult(err + intra[None], err, intra)
