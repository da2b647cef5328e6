"""Time-domain closed-loop simulation vs the analytic AO model (issue 12).

Independent checks: the explicit frame-by-frame recursion against the lfilter solution,
the spectral synthesis against its PSD, the simulation against the exact sampled-data
closed form and against the paper's hybrid model (``ModalResiduals``). The default run
uses a reduced series B; the full grid (B and C, three controllers, V = -4, 0, 5, 8000
frames) is the slow test.
"""
import numpy as np
import pytest

from yieldao.ao import modal_residuals
from yieldao.ao import simulate as S
from yieldao.ao.bound import sampled_data_residual_parts
from yieldao.defaults import STABILITY_MARGINS, LoopParams
from yieldao.errors import InputError
from yieldao.wavefront import generate_series, modal_psd, pca_decompose


def _psd(case, n_modes, n_frames, n_pixels=64):
    basis = pca_decompose(generate_series(case, seed=0, n_frames=n_frames, n_pixels=n_pixels),
                          n_modes=n_modes)
    return modal_psd(basis)


@pytest.fixture(scope="module")
def psd_b():
    return _psd("B", 6, 2000)


def test_step_recursion_equals_lfilter_and_subsample_residual():
    """The explicit recursion and the lfilter solution of the same difference equations
    agree to rounding for integer and fractional delays; the per-frame variance formula
    equals the mean of r^2 over the stored sub-samples."""
    rng = np.random.default_rng(3)
    n, m, nf = 4, 8, 1500
    w = np.cumsum(rng.normal(size=(n, nf * m)), axis=1) * 1e-3
    nz = 0.05 * rng.normal(size=(n, nf))
    ctrls = [(np.array([[0.4], [0.2], [0.0], [0.6]]), np.ones((n, 1))),
             (np.tile([0.3, -0.1, 0.05], (n, 1)), np.tile([0.9, 0.05], (n, 1)))]
    for a, b in ctrls:
        for d in (0.0, 0.5, 1.0, 1.25, 2.0):
            r1 = S.simulate_loop(w, 1000.0, a, b, nz, delay_frames=d, method="step",
                                 keep_series=True)
            r2 = S.simulate_loop(w, 1000.0, a, b, nz, delay_frames=d)
            np.testing.assert_allclose(r1.residual_variance_m2, r2.residual_variance_m2,
                                       rtol=1e-10)
            direct = np.mean(r1.residual_m[:, r1.burn_in_frames * m:] ** 2, axis=1)
            np.testing.assert_allclose(direct, r1.residual_variance_m2, rtol=1e-10)
    # open loop (a = 0): the residual is the input
    r = S.simulate_loop(w, 1000.0, np.zeros((n, 1)), np.ones((n, 1)), nz)
    np.testing.assert_allclose(r.residual_variance_m2, r.input_variance_m2, rtol=1e-12)


def test_step_timing_matches_the_block_diagram():
    """A unit step of the disturbance at frame 10, integrator of gain 0.5. One frame of
    delay: measured over frame 10, commanded at its end, on the mirror T later, i.e. from
    frame 12 -> residual 1, 1, 0.5 for frames 10-12. Half a frame of delay: C_10 = 0.5 holds
    from mid-frame 11 -> frame 11 sees 1 - 0.25; C_11 = 0.875 from mid-frame 12 -> frame 12
    sees 1 - (0.5 + 0.875) / 2."""
    m, nf = 4, 40
    w = np.zeros((1, nf * m))
    w[0, 10 * m:] = 1.0
    kw = dict(oversampling=m, burn_in_frames=0)
    for method in ("step", "lfilter"):
        r = S.simulate_loop(w, 1000.0, [[0.5]], [[1.0]], method=method, **kw)
        np.testing.assert_allclose(r.frame_residual_m[0, 8:13], [0, 0, 1, 1, 0.5], atol=1e-12)
        r = S.simulate_loop(w, 1000.0, [[0.5]], [[1.0]], delay_frames=0.5, method=method, **kw)
        np.testing.assert_allclose(r.frame_residual_m[0, 9:13], [0, 1, 0.75, 0.3125],
                                   atol=1e-12)


def test_spectral_synthesis_variance_and_psd():
    f = np.linspace(0, 500, 5001)
    p = np.vstack([1e-20 / (1 + (f / 20) ** 2), 1e-21 * np.exp(-0.5 * ((f - 60) / 2) ** 2)])
    var = np.trapezoid(p, f, axis=1)
    x = S.synthesize_modal_series(f, p, 2000.0, 80_000, seed=1)
    np.testing.assert_allclose(np.var(x, axis=1), var, rtol=2e-3)
    assert np.array_equal(x, S.synthesize_modal_series(f, p, 2000.0, 80_000, seed=1))
    g = S.synthesize_modal_series(f, p, 2000.0, 80_000, seed=2, amplitudes="gaussian")
    np.testing.assert_allclose(np.var(g, axis=1), var, rtol=0.1)
    fw, pw = S.simulated_psd(x, 2000.0, 4000)
    for lo, hi in ((2.0, 10.0), (10.0, 50.0), (50.0, 70.0)):    # band powers
        sel, ref = (fw >= lo) & (fw < hi), (f >= lo) & (f < hi)
        np.testing.assert_allclose(pw[:, sel].sum(1) * (fw[1] - fw[0]),
                                   p[:, ref].sum(1) * (f[1] - f[0]), rtol=0.05,
                                   atol=1e-3 * var.min())
    with pytest.raises(InputError):
        S.synthesize_modal_series(f, p, 2000.0, 1000, amplitudes="uniform")


def test_noise_only_loop_matches_discrete_closed_form():
    """White WFS noise through an integrator with one frame of delay: the residual
    variance is sigma^2 sum_k h_k^2 with h the impulse response of z^-2 g / (1 - z^-1 +
    g z^-2) -- computed here by direct recursion, independent of both the simulator and
    the frequency-domain closed form."""
    g, sigma2, nf = np.array([0.1, 0.4, 0.8]), 1.0, 200_000
    h = np.zeros((3, 4000))
    c = np.zeros((3, 4002))
    for k in range(4000):    # c_k = c_{k-1} + g (delta_k - c_{k-2})
        c[:, k + 2] = c[:, k + 1] + g * ((k == 0) - c[:, k])
    h = c[:, 2:]
    expected = sigma2 * np.sum(h ** 2, axis=1)
    nz = S.measurement_noise(np.full(3, 2 * sigma2 / 1000.0), 1000.0, nf, seed=5)
    assert abs(np.var(nz) / sigma2 - 1) < 0.01      # per-frame variance N rate / 2
    r = S.simulate_loop(np.zeros((3, nf * 2)), 1000.0, g[:, None], np.ones((3, 1)), nz,
                        oversampling=2)
    np.testing.assert_allclose(r.residual_variance_m2, expected, rtol=0.02)
    # the folded-spectrum quadrature integrates |T|^2 on the given grid: a fine one here
    # (the pipeline's evaluation grid has >= 600 points up to the loop Nyquist)
    f = np.linspace(0, 500, 20001)
    closed = sampled_data_residual_parts(f, np.zeros((3, f.size)), 1000.0, g[None, :, None],
                                         np.ones((1, 3, 1)),
                                         np.full((1, 3), 2 * sigma2 / 1000.0))
    np.testing.assert_allclose(closed["noise"][0], expected, rtol=1e-3)


def test_simulation_matches_exact_sampled_closed_form(psd_b):
    """Simulation and the exact sampled-data closed form agree within 4 % (RMS) per
    mode for a disturbance-dominated and a noise-dominated magnitude (reduced run).

    Tolerance: 1.5 % on the branch that wrote this test (1 Hz high-pass on the series).
    With the paper configuration (issue 11: no high-pass) far more of B's variance sits
    below 1 Hz, where a 16-s simulation holds only a few cycles and the lowest Welch bin
    (0.2 Hz) is coarse: measured on the merged main, worst mode 4 at V = 4, ratio 1.035,
    all others within 1 %. The full-length slow grid states the statistical error."""
    res = modal_residuals(psd_b, [-4.0, 4.0], 1000.0, "integrator")
    chk = S.simulate_residuals(psd_b, res, n_frames=16_000, n_realisations=2, seed=3)
    ratio = np.sqrt(chk.simulated_variance_m2 / chk.sampled_variance_m2)
    assert np.all(np.abs(ratio - 1) < 0.04), ratio
    assert np.median(np.abs(ratio - 1)) < 0.01, ratio


def test_hybrid_model_bias_is_the_held_command(psd_b):
    """Cause of the systematic difference between simulation and the paper's model: the
    hybrid loop treats the frame-held DM command as a continuous filter (sinc^2 of
    H_WFS H_DAC inside the loop gain). In the real loop (i) the WFS sees only frame means,
    so the intra-frame fluctuation of the disturbance is never corrected, and (ii) the
    controller sees the exact discrete plant z^-(1+d). For an optimised predictive
    controller at V = -4 (1 kHz) the exact sampled-data model is 0.5-5 % (RMS) above the
    hybrid one for every mode, and the simulation follows the exact model (1.5 %)."""
    # with the package's margins (the exact check is off there): its premise is the
    # hybrid model's variance, which the default replaces by the exact one where they
    # differ by > 5 %
    margins = LoopParams(min_gain_margin=STABILITY_MARGINS[0],
                         min_phase_margin_deg=STABILITY_MARGINS[1])
    res = modal_residuals(psd_b, [-4.0], 1000.0, "predictive", loop=margins)
    chk = S.simulate_residuals(psd_b, res, n_frames=12_000, n_realisations=2, seed=2)
    exact_over_hybrid = np.sqrt(chk.sampled_variance_m2 / chk.analytic_variance_m2)
    assert np.all((exact_over_hybrid > 1.005) & (exact_over_hybrid < 1.05)), exact_over_hybrid
    sim_over_exact = np.sqrt(chk.simulated_variance_m2 / chk.sampled_variance_m2)
    assert np.all(np.abs(sim_over_exact - 1) < 0.015), sim_over_exact
    assert chk.total_ratio()[0] > 1.005
    # the intra-frame term alone: a disturbance far below the loop rate is not affected
    f = np.linspace(0, 500, 20001)
    p = 1e-20 * np.exp(-0.5 * ((f - 1.0) / 0.2) ** 2)[None]
    parts = sampled_data_residual_parts(f, p, 1000.0, [[[0.4]]], [[[1.0]]], [[0.0]])
    var = np.trapezoid(p[0], f)
    # (1 - sinc^2(pi f T)) ~ (pi f T)^2 / 3 of the variance is intra-frame
    assert parts["intra_frame"][0, 0] == pytest.approx(var * (np.pi * 1e-3) ** 2 / 3 * 1.04,
                                                    rel=0.05)


def _check_against_analytic(chk, per_mode=0.10, total=0.05, stat=0.03):
    assert np.all(np.abs(chk.ratio - 1) < per_mode), chk.ratio
    assert np.all(np.abs(chk.total_ratio() - 1) < total), chk.total_ratio()
    assert np.all(chk.relative_rms_error < stat), chk.relative_rms_error


@pytest.mark.parametrize("controller", ["integrator", "predictive", "lqg"])
def test_simulation_matches_analytic_reduced(psd_b, controller):
    """Reduced issue-12 criterion on B (6 modes, 5 s of data): every mode within 10 % and
    the total within 5 % of the analytic RMS; statistical error < 3 %."""
    mags = [-4.0, 0.0, 5.0] if controller == "integrator" else [0.0]
    res = modal_residuals(psd_b, mags, 1000.0, controller)
    chk = S.simulate_residuals(psd_b, res, n_frames=12_000, n_realisations=3, seed=1)
    _check_against_analytic(chk)


def test_simulate_residuals_is_seeded(psd_b):
    res = modal_residuals(psd_b, [2.0], 1000.0, "integrator")
    kw = dict(n_frames=2000, n_realisations=2, seed=9, burn_in_frames=100)
    a, b = S.simulate_residuals(psd_b, res, **kw), S.simulate_residuals(psd_b, res, **kw)
    assert np.array_equal(a.simulated_variance_m2, b.simulated_variance_m2)
    c = S.simulate_residuals(psd_b, res, **{**kw, "seed": 10})
    assert not np.array_equal(a.simulated_variance_m2, c.simulated_variance_m2)


def test_controller_adapter_and_errors():
    a, b = S.controller_coefficients(np.array([0.1, 0.2]))
    assert a.shape == (2, 1) and np.all(b == 1)
    a, b = S.controller_coefficients(([0.1, 0.0, 0.02], [0.5, 0.4]), 3)
    assert a.shape == (3, 3) and b.shape == (3, 2)
    with pytest.raises(InputError):
        S.simulate_loop(np.zeros((1, 30)), 1000.0, [[0.1]], [[1.0]], oversampling=8)
    with pytest.raises(InputError):
        S.simulate_loop(np.zeros((1, 800)), 1000.0, [[0.1]], [[1.0]], delay_frames=0.3)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["B", "C"])
@pytest.mark.parametrize("controller", ["integrator", "predictive", "lqg"])
def test_simulation_matches_analytic_full(case, controller):
    """Issue-12 criterion on the paper's series (8000 frames, controlled modes of the
    paper: 8 for B, 20 for C), V = -4, 0, 5, 1 kHz loop, 40 000 frames x 4 realisations."""
    from yieldao.defaults import CONTROLLED_MODES
    psd = _psd(case, CONTROLLED_MODES[case], 8000)
    res = modal_residuals(psd, [-4.0, 0.0, 5.0], 1000.0, controller)
    chk = S.simulate_residuals(psd, res, n_frames=40_000, n_realisations=4, seed=0)
    _check_against_analytic(chk)


def test_resample_series_keeps_variance_and_band():
    """A 400 Hz series Fourier-resampled to 1 kHz x 8 keeps its variance and has no power
    above the data Nyquist frequency (the stated limitation)."""
    f = np.linspace(0, 200, 2001)
    p = 1e-20 / (1 + (f / 10) ** 2)[None]
    x = S.synthesize_modal_series(f, p, 400.0, 4000, seed=0)
    y = S.resample_series(x, 400.0, 1000.0, 8)
    assert y.shape == (1, 4000 * 20)
    np.testing.assert_allclose(np.var(y), np.var(x), rtol=1e-4)   # (Nyquist bin split)
    fy, py = S.simulated_psd(y, 8000.0, 8000)
    assert py[0, fy > 210].sum() < 1e-6 * py[0].sum()
    with pytest.raises(InputError):
        S.resample_series(x[:, :1], 400.0, 1000.0, 8)
