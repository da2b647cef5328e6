"""Frame-by-frame closed-loop simulation of the modal AO loop (issue 12; checks paper
section 3.2 and app. ``sec:AO_loop_TF`` in the time domain).

The analytic model (:mod:`yieldao.ao.transfer`, :mod:`yieldao.ao.optimize`) predicts the
residual variance of each mode as ``int |H|^2 PSD + |H_N|^2 N df`` (eq. 3 (``PSDcorrection``)).
This module runs the same loop step by step, with nothing taken from the transfer
functions, so that it can catch the analytic model being wrong:

* **Disturbance**: a continuous modal coefficient ``w(t)`` sampled ``oversampling`` times
  per loop frame (``sub-samples``), synthesised from the one-sided PSD by spectral
  synthesis (:func:`synthesize_modal_series`); or a user's series resampled
  (:func:`resample_series`).
* **WFS integration**: the measurement of frame ``k`` (``[kT, (k+1)T)``) is the mean of the
  residual ``r = w - u`` over the frame's sub-samples, plus measurement noise ``n_k`` drawn
  from the WFS noise model at the guide-star magnitude (photon + read noise, eq.
  30 (``SNR-1``)): Gaussian, white, of variance ``sigma^2 = N_i / (2T)`` with ``N_i`` the flat
  one-sided noise PSD of :func:`yieldao.ao.wfs.modal_noise_psd` (the variance that PSD
  integrates to over ``0 ... 1/(2T)``).
* **Controller**: the recursion of app. ``sec:AO_loop_TF``,
  ``C_k = sum_n b_n C_{k-n} + sum_m a_m M_{k-m}`` with the ``(a, b)`` coefficients the
  optimisers return (integrator ``a = (g,)``, ``b = (1,)``; predictive; LQG of
  :mod:`yieldao.ao.lqg`) -- see :func:`controller_coefficients`.
* **Pure delay and DAC hold**: the command computed at the end of frame ``k`` (time
  ``(k+1)T``) reaches the mirror ``tau = delay_frames T`` later and is held until the next
  command (zero-order hold). ``delay_frames x oversampling`` must be an integer.
* **Residual**: ``r(t) = w(t) - u(t)`` on every sub-sample; its variance is the quantity the
  coronagraph sees (long exposure).

Recursion over time only (one Python step per frame), vectorised over modes: 20 modes x
40 000 frames take ~1 s (``benchmarks/simulate.py``).

Notes
-----
With the command held over whole frames, the exact sampled-data loop seen by the
controller is ``y_k = wbar_k - ubar_k + n_k`` with ``ubar = z^-(1+d) C`` (``wbar`` = frame
mean of ``w``); the paper's *hybrid* model multiplies the loop gain by
``|H_WFS H_DAC| = sinc^2(pi f T)`` instead. :func:`yieldao.ao.bound.sampled_data_residual_parts` gives the
residual of the exact sampled-data loop in closed form (used in the tests and by
``yieldao validate`` to attribute the differences between simulation and hybrid model).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..defaults import LoopParams
from ..errors import InputError, check_finite, check_integer, check_positive
from .bound import sampled_data_residual
from .optimize import evaluation_grid

__all__ = ["SimulationResult", "controller_coefficients", "synthesize_modal_series",
           "resample_series", "measurement_noise", "frame_statistics", "simulate_loop", "simulated_psd",
           "DEFAULT_OVERSAMPLING", "ResidualCheck",
           "oversampling_for", "simulate_residuals"]

#: Default sub-samples per loop frame of the simulated continuous signal (our choice: the
#: sub-sampled frame mean differs from the continuous integral by < 1 % at the loop
#: Nyquist frequency for 8; raised automatically when the PSD extends further).
DEFAULT_OVERSAMPLING = 8


@dataclass(frozen=True)
class SimulationResult:
    """Output of :func:`simulate_loop` for one magnitude.

    residual_variance_m2 : (n_modes,)  time-averaged ``<r^2>`` over the sub-samples [m^2]
        after the burn-in
    input_variance_m2 : (n_modes,)  ``<w^2>`` over the same samples
    residual_m : (n_modes, n_frames * oversampling) or None  r(t) on the sub-samples
        (with ``keep_series=True``)
    frame_residual_m : (n_modes, n_frames)  frame means of r (for PSDs at the loop rate)
    command_m : (n_modes, n_frames)  command applied during each frame (for ``delay x
        oversampling`` not a multiple of oversampling the command of the frame's end)
    rate_hz, oversampling, burn_in_frames
    """

    residual_variance_m2: np.ndarray
    input_variance_m2: np.ndarray
    residual_m: np.ndarray | None
    frame_residual_m: np.ndarray
    command_m: np.ndarray
    rate_hz: float
    oversampling: int
    burn_in_frames: int


# --------------------------------------------------------------------------- adapter
def controller_coefficients(controller, n_modes: int | None = None, i_mag: int | None = None):
    """``(a, b)`` arrays (n_modes, p + 1), (n_modes, q) for the simulator (adapter).

    Accepts what the optimisers produce, so the simulator does not depend on how a
    controller was obtained:

    * a :class:`~yieldao.ao.products.ModalResiduals` (``i_mag`` selects the magnitude row
      of its ``a``, ``b``: integrator, predictive, LQG and any later controller stored in
      the same ``(a, b)`` form of eq. 27 (``Predictive_controller``));
    * a tuple ``(a, b)`` of arrays (p + 1,) / (n_modes, p + 1) and (q,) / (n_modes, q);
    * an array of integrator gains (n_modes,) or a float (eq. 25 (``TF_integrator``)).
    """
    a = b = None
    if hasattr(controller, "a") and hasattr(controller, "b"):
        if i_mag is None:
            raise InputError("i_mag is required to take a controller from ModalResiduals")
        i = check_integer("i_mag", i_mag, 0, controller.a.shape[0] - 1)
        a, b = np.asarray(controller.a[i], float), np.asarray(controller.b[i], float)
    elif isinstance(controller, tuple) and len(controller) == 2:
        a, b = (np.asarray(v, float) for v in controller)
    else:
        g = np.atleast_1d(np.asarray(controller, float))
        a, b = g[:, None], np.ones((g.size, 1))
    a = check_finite("a", np.atleast_2d(a))
    b = check_finite("b", np.atleast_2d(b)) if b.size else np.zeros((a.shape[0], 0))
    n = n_modes if n_modes is not None else max(a.shape[0], b.shape[0])
    try:
        a = np.broadcast_to(a, (n, a.shape[-1])).copy()
        b = np.broadcast_to(b, (n, b.shape[-1])).copy()
    except ValueError:
        raise InputError(f"controller a {a.shape} / b {b.shape} do not match {n} modes") from None
    return a, b


# --------------------------------------------------------------------------- inputs
def synthesize_modal_series(freq_hz, psd_m2_per_hz, sample_rate_hz: float, n_samples: int,
                            seed: int = 0, amplitudes: str = "fixed") -> np.ndarray:
    """Stationary series with a given one-sided PSD by spectral synthesis (periodic).

    Parameters
    ----------
    freq_hz : (n_f,)  increasing frequencies of the PSD [Hz]
    psd_m2_per_hz : (n_modes, n_f)  one-sided PSDs [m^2/Hz]; linearly interpolated onto the
        FFT grid ``k fs / n`` and taken as 0 outside ``[freq_hz[0], freq_hz[-1]]``
    sample_rate_hz, n_samples : sampling of the output
    seed : int
    amplitudes : {"fixed", "gaussian"}
        ``"gaussian"``: complex Gaussian Fourier coefficients (a Gaussian process);
        ``"fixed"`` (default): amplitudes ``sqrt(PSD df)`` with random phases only, so the
        variance of every frequency bin is exact and the statistical error of a simulated
        residual variance comes from the measurement noise and the loop's transients
        alone (for line-dominated PSDs a Gaussian draw of 20 s has ~10 % scatter per mode).

    Returns
    -------
    (n_modes, n_samples) [m]; the mean over time is 0 and, for "fixed", the variance is
    ``sum_k PSD(f_k) df`` (the Riemann sum of the PSD on the FFT grid) exactly.
    """
    check_positive("sample_rate_hz", sample_rate_hz)
    n = check_integer("n_samples", n_samples, 4)
    f = check_finite("freq_hz", np.asarray(freq_hz, float))
    p = check_finite("psd_m2_per_hz", np.atleast_2d(np.asarray(psd_m2_per_hz, float)))
    if p.shape[-1] != f.size or np.any(p < 0):
        raise InputError(f"psd_m2_per_hz {p.shape} must be (n_modes, {f.size}) and >= 0")
    if amplitudes not in ("fixed", "gaussian"):
        raise InputError(f"amplitudes = {amplitudes!r} must be 'fixed' or 'gaussian'")
    fk = np.fft.rfftfreq(n, 1.0 / sample_rate_hz)
    df = sample_rate_hz / n
    pk = np.stack([np.interp(fk, f, row, left=0.0, right=0.0) for row in p])
    pk[:, 0] = 0.0
    rng = np.random.default_rng(seed)
    if amplitudes == "fixed":
        amp = np.sqrt(pk * df)
        ph = np.exp(2j * np.pi * rng.random(pk.shape))
        # one-sided bin k>0: x = sum 2|X_k|/n cos(...) -> variance |X_k|^2 2 / n^2 = PSD df
        spec = amp * ph * (n / np.sqrt(2.0))
        if n % 2 == 0:    # the Nyquist bin is real: variance PSD df needs amplitude n sqrt(PSD df)
            spec[:, -1] = amp[:, -1] * n * np.sign(np.cos(2 * np.pi * rng.random(pk.shape[0])))
    else:
        z = rng.normal(size=pk.shape) + 1j * rng.normal(size=pk.shape)
        spec = np.sqrt(pk * df) * z * (n / 2.0)
        if n % 2 == 0:
            spec[:, -1] = np.sqrt(pk[:, -1] * df) * n * rng.normal(size=pk.shape[0])
    return np.fft.irfft(spec, n=n, axis=-1)


def resample_series(coefficients_m, sample_rate_hz: float, rate_hz: float,
                    oversampling: int) -> np.ndarray:
    """A user's modal series (n_modes, n_t) at ``sample_rate_hz`` resampled to
    ``rate_hz x oversampling`` by Fourier interpolation (periodic).

    Limitation: the resampled series has no power above the data's Nyquist frequency
    (``sample_rate_hz / 2``) -- a loop faster than twice the data rate sees a quiet
    spectrum there, unlike the analytic model with ``psd_extrapolation="powerlaw"`` --
    and the wrap-around of the periodic interpolation adds a jump at the series' ends.
    """
    from scipy.signal import resample
    x = check_finite("coefficients_m", np.atleast_2d(np.asarray(coefficients_m, float)))
    check_positive("sample_rate_hz", sample_rate_hz)
    check_positive("rate_hz", rate_hz)
    n_out = int(round(x.shape[-1] * rate_hz * oversampling / sample_rate_hz))
    if n_out < 4 * oversampling:
        raise InputError(f"series too short: {x.shape[-1]} samples give {n_out} sub-samples")
    x = x - x.mean(axis=-1, keepdims=True)
    return resample(x, n_out, axis=-1)


def measurement_noise(noise_psd_m2_per_hz, rate_hz: float, n_frames: int,
                      seed: int = 0) -> np.ndarray:
    """White Gaussian measurement noise (n_modes, n_frames) of the WFS noise model.

    ``noise_psd_m2_per_hz`` (n_modes,) is the flat one-sided PSD ``N_i`` of
    :func:`yieldao.ao.wfs.modal_noise_psd` (photon + read noise at the magnitude, eqs.
    30 (``SNR-1``), 37 (``Mode_PSD_noise``)); the per-frame variance is ``N_i rate / 2``.
    """
    nz = check_finite("noise_psd_m2_per_hz", np.atleast_1d(np.asarray(noise_psd_m2_per_hz,
                                                                        float)))
    if np.any(nz < 0):
        raise InputError("noise_psd_m2_per_hz must be >= 0")
    check_positive("rate_hz", rate_hz)
    sigma = np.sqrt(nz * rate_hz / 2.0)
    rng = np.random.default_rng(seed)
    return sigma[:, None] * rng.standard_normal((nz.size, int(n_frames)))


# --------------------------------------------------------------------------- the loop
def _delay_split(delay_frames: float, m: int):
    """(shift, j): the command issued at the end of frame k holds from sub-sample j of
    frame k + shift on (``(1 + delay) m = shift m + j`` sub-samples later)."""
    dsub = float(delay_frames) * m
    if not np.isfinite(dsub) or dsub < 0 or abs(dsub - round(dsub)) > 1e-9:
        raise InputError(f"delay_frames x oversampling = {dsub:g} must be an integer >= 0")
    return divmod(m + int(round(dsub)), m)


def frame_statistics(disturbance_m, oversampling: int, delay_frames: float = 1.0):
    """Per-frame means the loop needs from the sub-sampled disturbance w (n_rows, n_sub).

    Returns ``(w_head, w_tail, w2)`` (each (n_rows, n_frames)): the means of w over the
    first ``j`` and the last ``m - j`` sub-samples of each frame (``j`` = sub-samples of a
    frame during which the previous command still holds, 0 for an integer delay: then
    ``w_head = w_tail`` = the frame mean) and the mean of ``w^2``.
    """
    m = check_integer("oversampling", oversampling, 1, 4096)
    w = check_finite("disturbance_m", np.atleast_2d(np.asarray(disturbance_m, float)))
    if w.shape[1] % m:
        raise InputError(f"disturbance_m has {w.shape[1]} samples, not a multiple of "
                         f"oversampling = {m}")
    _, j = _delay_split(delay_frames, m)
    wf = w.reshape(w.shape[0], -1, m)
    tail = wf[..., j:].mean(axis=-1)
    head = wf[..., :j].mean(axis=-1) if j else tail
    return head, tail, np.mean(wf ** 2, axis=-1)


def _commands_lfilter(x, a, b, shift, fh):
    """Commands C (n_rows, n_frames) of the closed loop ``(B + A P) C = A x`` per row."""
    from scipy.signal import lfilter
    plant = np.zeros(shift + 2)
    plant[shift] = 1.0 - fh
    plant[shift + 1] = fh
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        ap = np.convolve(a[i], plant)
        den = np.zeros(max(ap.size, b.shape[1] + 1))
        den[0] = 1.0
        den[1:b.shape[1] + 1] -= b[i]
        den[:ap.size] += ap
        out[i] = lfilter(a[i], den, x[i])
    return out


def simulate_loop(disturbance_m, rate_hz: float, a, b, noise_m=None, *,
                  oversampling: int = DEFAULT_OVERSAMPLING, delay_frames: float = 1.0,
                  burn_in_frames: int = 500, keep_series: bool = False,
                  frame_stats=None, method: str = "lfilter") -> SimulationResult:
    """Run the AO loop frame by frame on sub-sampled disturbances (module notes).

    Parameters
    ----------
    disturbance_m : (n_rows, n_frames * oversampling) or None
        w(t) on the sub-samples [m] (rows: modes, or any stack of independent loops).
        May be None when ``frame_stats`` is given.
    rate_hz : float
        Loop rate 1/T.
    a : (n_rows, p + 1), b : (n_rows, q)
        Controller coefficients (:func:`controller_coefficients`).
    noise_m : (n_rows, n_frames) or None
        Measurement noise added to each frame's WFS measurement.
    oversampling : int
        Sub-samples per frame.
    delay_frames : float
        Pure delay tau / T; ``delay_frames x oversampling`` must be an integer.
    burn_in_frames : int
        Frames discarded before the variances are taken (loop start from rest).
    keep_series : bool
        Also return r(t) on every sub-sample (memory n_rows x n_sub).
    frame_stats : tuple or None
        :func:`frame_statistics` of the disturbance, precomputed (e.g. shared by the
        rows of several magnitudes).
    method : {"lfilter", "step"}
        ``"step"``: the explicit frame-by-frame recursion (one Python step per frame:
        measure, update the controller, queue the command). ``"lfilter"`` (default, ~100x
        faster): the same difference equations solved per row by
        :func:`scipy.signal.lfilter`: with the mirror's frame mean
        ``ubar_k = (1 - f_h) C_{k-s} + f_h C_{k-s-1}`` (``P(z)``) the controller recursion
        ``B(z) C = A(z) (wbar - ubar + n)`` is ``(B + A P) C = A (wbar + n)``. Both start
        from rest and agree to rounding (tested).

    Returns
    -------
    SimulationResult
        The residual variance is ``<(w - u)^2>`` over all sub-samples after the burn-in,
        computed exactly from per-frame sums (``<w^2> - 2 u <w> + u^2`` on the two parts
        of each frame), so that the sub-sampled residual need not be stored.
    """
    check_positive("rate_hz", rate_hz)
    m = check_integer("oversampling", oversampling, 1, 4096)
    if method not in ("lfilter", "step"):
        raise InputError(f"method = {method!r} must be 'lfilter' or 'step'")
    if frame_stats is None:
        frame_stats = frame_statistics(disturbance_m, m, delay_frames)
    head, tail, w2 = (np.atleast_2d(np.asarray(v, float)) for v in frame_stats)
    n_rows, n_frames = tail.shape
    burn = check_integer("burn_in_frames", burn_in_frames, 0, n_frames - 2)
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[0] != n_rows or b.shape[0] != n_rows:
        raise InputError(f"a {a.shape} and b {b.shape} must be 2-D with {n_rows} rows")
    shift, j = _delay_split(delay_frames, m)
    if noise_m is None:
        noise = np.zeros((n_rows, n_frames))
    else:
        noise = check_finite("noise_m", np.asarray(noise_m, float))
        if noise.shape != (n_rows, n_frames):
            raise InputError(f"noise_m must be (n_rows, n_frames) = {(n_rows, n_frames)}, "
                             f"got {noise.shape}")
    fh = j / m                                   # fraction of a frame under the old command
    wbar = fh * head + (1 - fh) * tail if j else tail
    if method == "lfilter":
        c = _commands_lfilter(wbar + noise, a, b, shift, fh)     # C_k
        u_new = np.zeros_like(c)                                 # mirror: C_{k - shift}
        u_new[:, shift:] = c[:, :n_frames - shift]
    else:
        na, nb = a.shape[1], b.shape[1]
        # time-major histories (contiguous rows per step), padded with leading zeros (the
        # loop starts from rest); coefficients reversed so that
        # C_k = sum(a_rev * M[k-na+1 .. k]) + sum(b_rev * C[k-nb .. k-1])
        wbar_t = np.ascontiguousarray(wbar.T)
        noise_t = np.ascontiguousarray(noise.T)
        yp = np.zeros((n_frames + na, n_rows))
        cp = np.zeros((n_frames + nb, n_rows))
        a_rev = np.ascontiguousarray(a[:, ::-1].T)             # (na, n_rows)
        b_rev = np.ascontiguousarray(b[:, ::-1].T)             # (nb, n_rows)
        cmd = np.zeros((n_frames + shift + 1, n_rows))         # C_k stored at index k + shift
        for k in range(n_frames):
            # mirror during frame k: command C_{k-shift} (index k) from sub-sample j on and
            # C_{k-shift-1} (index k - 1) before it (DAC hold); WFS = frame mean of w - u
            if j:
                ubar_k = (1 - fh) * cmd[k] + (fh * cmd[k - 1] if k else 0.0)
            else:
                ubar_k = cmd[k]
            yp[k + na - 1] = wbar_t[k] - ubar_k + noise_t[k]       # WFS measurement M_k
            ck = (a_rev * yp[k:k + na]).sum(axis=0)
            if nb:
                ck += (b_rev * cp[k:k + nb]).sum(axis=0)
            cp[k + nb] = ck
            cmd[k + shift] = ck
        u_new = np.ascontiguousarray(cmd[:n_frames].T)       # (n_rows, n_frames)
    u_old = np.concatenate([np.zeros((n_rows, 1)), u_new[:, :-1]], axis=1)
    if j:
        r2 = (w2 - 2 * (fh * u_old * head + (1 - fh) * u_new * tail)
              + fh * u_old ** 2 + (1 - fh) * u_new ** 2)
        ubar = fh * u_old + (1 - fh) * u_new
    else:
        r2 = w2 - 2 * u_new * tail + u_new ** 2
        ubar = u_new
    r_sub = None
    if keep_series:
        if disturbance_m is None:
            raise InputError("keep_series needs disturbance_m")
        u_sub = np.empty((n_rows, n_frames, m))
        u_sub[:, :, :j] = u_old[:, :, None]
        u_sub[:, :, j:] = u_new[:, :, None]
        r_sub = np.asarray(disturbance_m, float) - u_sub.reshape(n_rows, n_frames * m)
    return SimulationResult(
        residual_variance_m2=np.mean(r2[:, burn:], axis=1),
        input_variance_m2=np.mean(w2[:, burn:], axis=1),
        residual_m=r_sub, frame_residual_m=wbar - ubar, command_m=u_new,
        rate_hz=float(rate_hz), oversampling=m, burn_in_frames=burn)


def simulated_psd(series_m, sample_rate_hz: float, nperseg: int = 4096):
    """One-sided Welch PSD (Hann) of simulated series (n_modes, n_t): ``(freq, psd)``."""
    from scipy.signal import welch
    x = np.atleast_2d(np.asarray(series_m, float))
    f, p = welch(x, fs=sample_rate_hz, nperseg=min(nperseg, x.shape[-1]), axis=-1,
                 detrend="constant")
    return f, p


# --------------------------------------------------------------------------- stage API
@dataclass(frozen=True)
class ResidualCheck:
    """Simulated vs analytic residual variances of one controller (``simulate_residuals``).

    magnitudes, rate_hz : (n_mag,)
    controller : str
    analytic_variance_m2 : (n_mag, n_modes)  the hybrid model of the paper
        (``ModalResiduals.residual_variance_m2``)
    sampled_variance_m2 : (n_mag, n_modes)  exact sampled-data closed form
        (:func:`yieldao.ao.bound.sampled_data_residual`)
    simulated_variance_m2 : (n_mag, n_modes)  mean over the realisations of the simulation
    simulated_stderr_m2 : (n_mag, n_modes)  standard error of that mean (std over the
        realisations / sqrt(n)); NaN for a single realisation
    input_variance_m2 : (n_modes,)  open-loop variance of the evaluation PSD
    psd_freq_hz : (n_f,), simulated_psd_m2_per_hz : (n_mag, n_modes, n_f)
        Welch PSD (one-sided) of the simulated continuous residual r(t) (first realisation)
    n_frames, oversampling, n_realisations, seed
    residual_samples_m : (n_mag, n_modes, n_samples) or None
        r(t) of the first realisation at evenly spaced times (``n_samples``)
    """

    magnitudes: np.ndarray
    rate_hz: np.ndarray
    controller: str
    analytic_variance_m2: np.ndarray
    sampled_variance_m2: np.ndarray
    simulated_variance_m2: np.ndarray
    simulated_stderr_m2: np.ndarray
    input_variance_m2: np.ndarray
    psd_freq_hz: np.ndarray
    simulated_psd_m2_per_hz: np.ndarray
    n_frames: int
    oversampling: int
    n_realisations: int
    seed: int
    residual_samples_m: np.ndarray | None = None

    @property
    def ratio(self) -> np.ndarray:
        """Simulated over analytic residual RMS, (n_mag, n_modes)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.sqrt(self.simulated_variance_m2 / self.analytic_variance_m2)

    @property
    def relative_rms_error(self) -> np.ndarray:
        """1-sigma statistical error of the simulated RMS, relative (n_mag, n_modes)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 0.5 * self.simulated_stderr_m2 / self.simulated_variance_m2

    def total_ratio(self) -> np.ndarray:
        """Simulated over analytic total residual RMS (sum over modes), (n_mag,)."""
        return np.sqrt(self.simulated_variance_m2.sum(-1) / self.analytic_variance_m2.sum(-1))


def oversampling_for(rate_hz: float, f_max_hz: float, minimum: int = DEFAULT_OVERSAMPLING) -> int:
    """Sub-samples per frame: at least ``minimum`` and enough for the sub-sample Nyquist
    frequency to reach the PSD's highest frequency ``f_max_hz``."""
    return int(max(minimum, np.ceil(2.0 * f_max_hz / rate_hz - 1e-9)))


def simulate_residuals(psd, res, loop=None, *, n_frames: int = 40_000,
                       n_realisations: int = 4, oversampling: int | None = None,
                       seed: int = 0, amplitudes: str = "fixed", burn_in_frames: int = 500,
                       psd_nperseg: int = 1 << 14, n_samples: int = 0,
                       drive_m=None, drive_rate_hz: float | None = None) -> ResidualCheck:
    """Simulate the loop of every magnitude of ``res`` on synthetic series of ``psd``, or
    on a given modal series (``drive_m``).

    Parameters
    ----------
    psd : yieldao.wavefront.products.ModalPSD
        The modal PSDs ``res`` was optimised on (one-sided).
    res : yieldao.ao.products.ModalResiduals
        Controllers (``a``, ``b`` per magnitude and mode), loop rates, delay and noise PSDs
        of the analytic model (any controller of :func:`yieldao.ao.model.modal_residuals`).
    loop : LoopParams
        Its ``psd_extrapolation`` builds the same evaluation PSD as the analytic model
        (default ``LoopParams()``).
    n_frames : int
        Loop frames per realisation (40 000 = 40 s at 1 kHz, 20 s at 2 kHz).
    n_realisations : int
        Independent disturbance and noise draws (the spread gives the statistical error).
    oversampling : int or None
        Sub-samples per frame (default :func:`oversampling_for` the PSD's band).
    seed : int
        Seeds every draw (bit-for-bit repeatable).
    amplitudes : {"fixed", "gaussian"}
        Spectral synthesis (:func:`synthesize_modal_series`).
    n_samples : int
        Also return ``r(t)`` of the first realisation at this many sub-samples evenly
        spaced over the run after the burn-in (``residual_samples_m``), e.g. the times of
        the OPD frames of a pupil-plane check.
    drive_m : (n_modes, n_t) or None
        Drive the loop with this modal series at ``drive_rate_hz`` (e.g. the cube's own
        PCA coefficients, ``ModalBasis.coefficients_m``), resampled to the loop's
        sub-samples (:func:`resample_series`), instead of Gaussian series synthesised from
        ``psd``: a check that does not share the PSD estimate it checks (issue 27). The
        run then lasts the series (``n_frames`` is ignored); every realisation sees the
        same disturbance and its own measurement noise.

    Notes
    -----
    The disturbance is synthesised directly at ``rate x oversampling`` from the same
    evaluation PSD as the analytic model (data PSD plus the extrapolation above the data
    Nyquist frequency, if any; zero above the evaluation band), on the FFT grid of the
    series (resolution ``rate / n_frames``); the same disturbance realisations serve every
    magnitude (common random numbers), the measurement noise is drawn per magnitude.
    """
    loop = LoopParams() if loop is None else loop
    n_frames = check_integer("n_frames", n_frames, 1000)
    n_real = check_integer("n_realisations", n_realisations, 1, 1000)
    mags = np.asarray(res.magnitudes, float)
    rates = np.asarray(res.rate_hz, float)
    n_modes = psd.n_modes
    if res.residual_variance_m2.shape[1] != n_modes:
        raise InputError(f"res has {res.residual_variance_m2.shape[1]} modes, psd {n_modes}")
    if drive_m is not None:
        drive_m = check_finite("drive_m", np.atleast_2d(np.asarray(drive_m, float)))
        if drive_m.shape[0] != n_modes:
            raise InputError(f"drive_m has {drive_m.shape[0]} modes, psd {n_modes}")
        if drive_rate_hz is None:
            raise InputError("drive_m needs drive_rate_hz, its sample rate [Hz]")
        check_positive("drive_rate_hz", drive_rate_hz)
    ss = np.random.SeedSequence(seed)
    sim = np.zeros((n_real, mags.size, n_modes))
    exact = np.zeros((mags.size, n_modes))
    psd_sim = None
    freq_out = None
    n_samples = check_integer("n_samples", n_samples, 0, 10_000_000)
    samples = np.zeros((mags.size, n_modes, n_samples)) if n_samples else None
    ol = np.zeros(n_modes)
    for rate in np.unique(rates):
        idx = np.flatnonzero(rates == rate)
        grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, float(rate),
                               loop.psd_extrapolation, relative_resolution=0.0)
        ol = grid.open_loop_variance_m2
        m = oversampling or oversampling_for(rate, grid.freq_hz[-1])
        ab = [controller_coefficients(res, n_modes, int(i)) for i in idx]
        kb = max(x[1].shape[1] for x in ab)
        b = np.concatenate([np.pad(x[1], ((0, 0), (0, kb - x[1].shape[1]))) for x in ab])
        ka = max(x[0].shape[1] for x in ab)
        a = np.concatenate([np.pad(x[0], ((0, 0), (0, ka - x[0].shape[1]))) for x in ab])
        for i in idx:
            ai, bi = controller_coefficients(res, n_modes, int(i))
            exact[i] = sampled_data_residual(grid.freq_hz, grid.psd_m2_per_hz, rate, ai[None],
                                             bi[None], res.noise_psd_m2_per_hz[i][None],
                                             res.delay_frames)[0]
        if drive_m is not None:
            w_drive = resample_series(drive_m, drive_rate_hz, float(rate), m)
            n_frames = w_drive.shape[1] // m
            w_drive = w_drive[:, :n_frames * m]
            if n_frames <= burn_in_frames + 100:
                raise InputError(f"the drive series lasts {n_frames} loop frames at "
                                 f"{rate:g} Hz: need more than the {burn_in_frames} burn-in "
                                 "frames + 100")
        for r, child in enumerate(ss.spawn(n_real)):
            s_dist, s_noise = child.spawn(2)
            w = (w_drive if drive_m is not None else
                 synthesize_modal_series(grid.freq_hz, grid.psd_m2_per_hz, rate * m,
                                         n_frames * m, seed=s_dist, amplitudes=amplitudes))
            stats = frame_statistics(w, m, res.delay_frames)
            tiled = tuple(np.tile(x, (idx.size, 1)) for x in stats)
            nz = np.concatenate([measurement_noise(res.noise_psd_m2_per_hz[i], rate,
                                                   n_frames, seed=sn)
                                 for i, sn in zip(idx, s_noise.spawn(idx.size))])
            out = simulate_loop(None, rate, a, b, nz, oversampling=m,
                                delay_frames=res.delay_frames, burn_in_frames=burn_in_frames,
                                frame_stats=tiled)
            sim[r, idx] = out.residual_variance_m2.reshape(idx.size, n_modes)
            if r == 0:   # PSD of the continuous residual r(t) of the first realisation
                for k, i in enumerate(idx):
                    sl = slice(k * n_modes, (k + 1) * n_modes)
                    o = simulate_loop(w, rate, a[sl], b[sl], nz[sl], oversampling=m,
                                      delay_frames=res.delay_frames,
                                      burn_in_frames=burn_in_frames, keep_series=True)
                    rr = o.residual_m[:, burn_in_frames * m:]
                    f, p = simulated_psd(rr, rate * m, psd_nperseg)
                    if n_samples:
                        t_idx = np.linspace(0, rr.shape[1] - 1, n_samples).round().astype(int)
                        samples[i] = rr[:, t_idx]
                    if psd_sim is None:
                        freq_out = f
                        psd_sim = np.full((mags.size, n_modes, f.size), np.nan)
                    if f.size == freq_out.size:
                        psd_sim[i] = p
                    else:                      # another rate: onto the first rate's grid
                        psd_sim[i] = np.array([np.interp(freq_out, f, row) for row in p])
    mean = sim.mean(axis=0)
    se = sim.std(axis=0, ddof=1) / np.sqrt(n_real) if n_real > 1 else np.full_like(mean, np.nan)
    return ResidualCheck(mags, rates, str(res.controller), np.asarray(res.residual_variance_m2),
                         exact, mean, se, ol, freq_out, psd_sim, n_frames, int(m), n_real,
                         int(seed), samples)
