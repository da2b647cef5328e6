"""AO loop transfer functions and stability (paper section 3.2-3.3, app. ``sec:AO_loop_TF``)."""
import numpy as np
import pytest

from yieldao.ao.stability import (check_controller, closed_loop_poles, is_stable,
                                  loop_margins, margin_grid, margins_from_response,
                                  require_stable)
from yieldao.ao.transfer import (h_controller, h_wfs, integrator_coefficients,
                                 loop_transfer_functions, open_loop, rejection)
from yieldao.errors import InputError, UnstableControllerError

T = 1e-2  # 100 Hz loop


def test_predictive_with_a0_g_b1_one_is_the_integrator():
    f = np.linspace(0.1, 50, 301)
    g = 0.37
    a_int, b_int = integrator_coefficients(g)
    # p = q = 2 predictive controller with a = (g, 0, 0), b = (1, 0)
    h_pred = h_controller(f, T, [g, 0, 0], [1, 0])
    np.testing.assert_allclose(h_pred, g / (1 - np.exp(-2j * np.pi * f * T)), rtol=1e-12)
    H1, N1 = loop_transfer_functions(f, T, a_int, b_int)
    H2, N2 = loop_transfer_functions(f, T, [g, 0, 0], [1, 0])
    np.testing.assert_allclose(H1, H2, rtol=1e-12)
    np.testing.assert_allclose(N1, N2, rtol=1e-12)


def test_rejection_and_noise_definitions():
    f = np.linspace(0.5, 200, 50)
    a, b = integrator_coefficients(0.4)
    L = open_loop(f, T, a, b)
    H, HN = loop_transfer_functions(f, T, a, b)
    # B / (B + P A) against 1 / (1 + (A / B) P): other roundings, |1 + L| >= 0.6 here
    # (GM 2.7), a few eps; house floor 1e-10
    np.testing.assert_allclose(H, 1 / (1 + L), rtol=1e-10)
    # H_N = -H_con H_tau H_DAC H = -(L / H_WFS) H
    np.testing.assert_allclose(HN, -L / h_wfs(f, T) * H, rtol=1e-10)


def test_integrator_limits_at_zero_frequency_and_gain_zero_is_open_loop():
    f = np.array([0.0, 1.0, 10.0])
    H, HN = loop_transfer_functions(f, T, *integrator_coefficients([0.5, 0.0]))
    assert H[0, 0] == 0 and HN[0, 0] == -1          # perfect DC rejection, unit noise gain
    np.testing.assert_array_equal(H[1], 1.0)        # gain 0: open loop
    np.testing.assert_array_equal(HN[1], 0.0)


def test_vectorised_over_modes_and_parameters():
    f = np.linspace(0.1, 50, 64)
    a = np.random.default_rng(1).uniform(0, 0.3, (4, 5, 3))
    b = np.zeros((4, 5, 2))
    H, HN = loop_transfer_functions(f, T, a, b)
    assert H.shape == HN.shape == (4, 5, 64)
    H23, _ = loop_transfer_functions(f, T, a[2, 3], b[2, 3])
    np.testing.assert_allclose(H[2, 3], H23)


def test_max_stable_integrator_gain_is_pi_squared_over_nine():
    """Paper's hybrid loop (H_WFS H_DAC sinc terms + 1 frame delay = 2 frames of lag):
    GM = (pi^2/9)/g with the -180 deg crossing at f = fs/6."""
    g = np.array([0.1, 0.5, 1.0])
    gm, pm, fpc, _ = loop_margins(T, *integrator_coefficients(g), delay_frames=1.0,
                                  n_freq=20_000)
    np.testing.assert_allclose(gm * g, np.pi ** 2 / 9, rtol=1e-6)
    np.testing.assert_allclose(fpc, 1 / (6 * T), rtol=1e-6)
    # the default 256-point grid (used by the optimisers) is within 2e-4, on the safe side
    gm256, *_ = loop_margins(T, *integrator_coefficients(g))
    assert np.all((gm256 * g <= np.pi ** 2 / 9) & (gm256 * g > np.pi ** 2 / 9 * (1 - 2e-4)))


def test_sampled_data_integrator_limit_is_one_at_fs_over_6():
    """Exact discrete loop z^-2 g/(1 - z^-1): poles of z^2 - z + g, marginal at g = 1."""
    assert np.all(is_stable(*integrator_coefficients([0.5, 0.99])))
    assert not np.any(is_stable(*integrator_coefficients([1.01, 1.05])))
    z = closed_loop_poles(*integrator_coefficients(1.0))
    # eigenvalues of the companion matrix (LAPACK): simple roots, a few eps; house floor
    np.testing.assert_allclose(np.abs(z), 1.0, atol=1e-10)
    np.testing.assert_allclose(np.sort(np.abs(np.angle(z))), [np.pi / 3] * 2, atol=1e-10)
    # without delay: z - 1 + g, stable for g < 2
    assert is_stable(*integrator_coefficients(1.9), delay_frames=0)
    assert not is_stable(*integrator_coefficients(2.1), delay_frames=0)


def test_bode_sensitivity_integral_is_zero():
    """int_0^inf ln|H| df = 0 for the stable hybrid loop (relative degree 2, no unstable
    open-loop pole); the tail above 200 fs is O(1e-4) of int |ln|H|| df."""
    f = np.concatenate([np.geomspace(1e-9, 1, 4000)[:-1], np.linspace(1, 200 / T, 400_001)])
    for g in (0.2, 0.6, 1.0):
        H, _ = loop_transfer_functions(f, T, *integrator_coefficients(g))
        lnh = np.log(np.abs(H))
        assert abs(np.trapezoid(lnh, f)) < 1e-4 * np.trapezoid(np.abs(lnh), f)


def test_margins_match_python_control():
    control = pytest.importorskip("control")
    f = margin_grid(T)
    for a, b in [([0.3], [1.0]), ([0.5, -0.2, 0.05], [1.2, -0.3])]:
        L = open_loop(f, T, a, b)
        gm, pm, fpc, fgc = margins_from_response(f, L)
        gm_c, pm_c, _, wpc, wgc, _ = control.stability_margins(control.frd(L, 2 * np.pi * f))
        assert gm == pytest.approx(gm_c, rel=1e-3)
        assert pm == pytest.approx(pm_c, abs=0.05)
        assert fpc == pytest.approx(wpc / (2 * np.pi), rel=1e-3)
        assert fgc == pytest.approx(wgc / (2 * np.pi), rel=1e-3)
    # discrete-time rational model: L(z) = g z^-2/(1 - z^-1) = g / (z^2 - z)
    g = 0.3
    sysd = control.tf([g], [1, -1, 0], dt=T)
    Ld = g * np.exp(-2j * np.pi * f * T * 2) / (1 - np.exp(-2j * np.pi * f * T))
    gm, pm, _, _ = margins_from_response(f, Ld)
    gm_c, pm_c, *_ = control.stability_margins(sysd)
    assert gm == pytest.approx(gm_c, rel=1e-3) and pm == pytest.approx(pm_c, abs=0.05)


def test_default_margins_and_user_controller_reporting():
    from yieldao.defaults import STABILITY_MARGINS
    # the default is the paper's stability-only constraint; the package's margins an option
    rep = check_controller(T, *integrator_coefficients([0.3, 0.5, 1.2]))
    np.testing.assert_array_equal(rep.acceptable, [True, True, False])
    assert not rep.stable[2]
    rep = check_controller(T, *integrator_coefficients([0.3, 0.5, 1.2]), 1.0,
                           *STABILITY_MARGINS)
    np.testing.assert_array_equal(rep.acceptable, [True, False, False])   # GM 3.66, 2.19
    with pytest.raises(UnstableControllerError, match="gain margin"):
        require_stable(T, *integrator_coefficients(0.5), 1.0, *STABILITY_MARGINS)
    with pytest.raises(UnstableControllerError):
        require_stable(T, *integrator_coefficients(1.2))
    with pytest.raises(UnstableControllerError):
        require_stable(T, [0.9, 0.0, 0.0], [1.5, -0.2])   # unstable controller pole
    assert require_stable(T, *integrator_coefficients(0.2)).acceptable


def test_bad_input_names_field():
    with pytest.raises(InputError, match="period_s"):
        h_wfs([1.0], -1.0)
    with pytest.raises(InputError, match="freq_hz"):
        h_wfs([-1.0], T)
    with pytest.raises(InputError, match="delay_frames"):
        closed_loop_poles([0.1], [1.0], delay_frames=-1)


def test_paper_fig6_requirement_relaxation_at_1hz():
    """Section 3.3: at 100 Hz without noise, a 10 pm requirement at 1 Hz is relaxed to ~30 pm
    with g = 0.2 and ~100 pm with g = 0.6, i.e. |H(1 Hz)| ~ 1/3 and ~ 1/10
    (we get 1/3.24 and 1/9.51)."""
    h = rejection(np.array([1.0]), T, *integrator_coefficients(np.array([0.2, 0.6])))[:, 0]
    np.testing.assert_allclose(1 / np.abs(h), [3.0, 10.0], rtol=0.1)
    # AO cut-off (first f where |H|^2 reaches 1) grows with the gain
    f = np.linspace(0.1, 50, 5000)
    H = rejection(f, T, *integrator_coefficients(np.array([0.2, 0.4, 0.6])))
    cutoff = np.array([f[np.flatnonzero(np.abs(x) >= 1)[0]] for x in H])
    assert np.all(np.diff(cutoff) > 0)
