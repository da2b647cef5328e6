"""Minimum-variance bound (yieldao.ao.bound): closed forms and the ordering of controllers."""
import numpy as np
import pytest

from yieldao.ao.bound import (folded_spectrum, intra_frame_variance, minimum_variance_bound,
                              prediction_error, sampled_data_residual,
                              sampled_data_residual_parts)
from yieldao.ao.model import modal_residuals
from yieldao.defaults import LoopParams
from yieldao.errors import InputError
from yieldao.wavefront.products import ModalPSD

PM = 1e-12


def _kalman_ar1(rho, q, r, d):
    """d-step prediction error of an AR(1) x_{k+1} = rho x_k + w (var q) observed in white
    noise of variance r: scalar Riccati fixed point, then d - 1 free propagations."""
    p = q
    for _ in range(20000):
        p = rho ** 2 * p * r / (p + r) + q
    pf = p * r / (p + r)
    return rho ** (2 * d) * pf + q * sum(rho ** (2 * i) for i in range(d))


@pytest.mark.parametrize("rho,r", [(0.95, 0.5), (0.5, 2.0), (0.99, 1e-3)])
@pytest.mark.parametrize("d", [1, 2, 3])
def test_prediction_error_matches_the_kalman_closed_form_for_ar1(rho, r, d):
    nu = np.linspace(0, 0.5, 100_001)
    w = np.full(nu.size, nu[1])
    w[[0, -1]] /= 2
    p = 1.0 / np.abs(1 - rho * np.exp(-2j * np.pi * nu)) ** 2
    assert prediction_error(nu, w, p, r, d) == pytest.approx(_kalman_ar1(rho, 1.0, r, d),
                                                            rel=1e-6)
    # no noise: var (1 - rho^(2d))
    assert prediction_error(nu, w, p, 0.0, d) == pytest.approx(
        (1 - rho ** (2 * d)) / (1 - rho ** 2), rel=1e-6)


def test_white_input_is_unpredictable():
    """White frame averages: nothing better than the open loop (error = var)."""
    nu = np.linspace(0, 0.5, 1001)
    w = np.full(nu.size, nu[1])
    w[[0, -1]] /= 2
    assert prediction_error(nu, w, np.full(nu.size, 3.0), 0.1, 2) == pytest.approx(3.0)


def _psd():
    f = np.linspace(0, 200, 4001)
    with np.errstate(divide="ignore"):
        cont = np.where(f > 0, (3 * PM) ** 2 * 0.4 / (1 + (f / 0.5) ** 2), 0.0)
    line = (2 * PM) ** 2 * (0.2 / np.pi) / ((f - 16.5) ** 2 + 0.2 ** 2)
    rows = np.stack([cont + line, 0.3 * cont, line])
    return ModalPSD(f, rows, 400.0, name="test")


def test_folded_spectrum_and_intra_frame_conserve_the_variance():
    psd = _psd()
    for rate in (100.0, 1000.0):
        nu, w, p_y = folded_spectrum(psd.freq_hz, psd.psd_m2_per_hz, rate)
        var_y = 2 * p_y @ w
        intra = intra_frame_variance(psd.freq_hz, psd.psd_m2_per_hz, rate)
        assert np.allclose(var_y + intra, psd.variance_m2(), rtol=2e-3)


@pytest.mark.parametrize("rate", [100.0, 1000.0])
def test_every_realizable_controller_is_above_the_bound(rate):
    psd = _psd()
    mags = np.array([-4.0, 2.0, 8.0])
    bd = modal_residuals(psd, mags, rate, "bound")
    assert bd.controller == "bound" and np.all(np.isnan(bd.a))
    for ctrl in ("integrator", "predictive", "lqg"):
        r = modal_residuals(psd, mags, rate, ctrl)
        exact = sampled_data_residual(psd.freq_hz, psd.psd_m2_per_hz, rate, r.a, r.b,
                                      r.noise_psd_m2_per_hz)
        assert np.all(exact >= bd.residual_variance_m2 * (1 - 1e-9)), ctrl
        # the bound never exceeds the open loop, and the hybrid and exact models agree
        # within 15 % for these controllers
        assert np.all(bd.residual_variance_m2 <= psd.variance_m2()[None] * (1 + 1e-9))
        assert np.allclose(exact, r.residual_variance_m2, rtol=0.15)


def test_sampled_data_residual_of_the_open_loop_is_the_variance():
    psd = _psd()
    v = sampled_data_residual(psd.freq_hz, psd.psd_m2_per_hz, 1000.0, np.zeros((1, 3, 1)),
                              np.ones((1, 3, 1)), np.ones((1, 3)) * 1e-30)
    assert np.allclose(v[0], psd.variance_m2(), rtol=2e-3)


def test_integrator_in_sampled_data_model_matches_a_time_domain_simulation():
    """Independent check of sampled_data_residual: simulate the frame-averaged loop."""
    rng = np.random.default_rng(3)
    rho, n, g, sn = 0.9, 400_000, 0.4, 0.3
    x = np.zeros(n)
    e = rng.normal(size=n)
    for k in range(1, n):
        x[k] = rho * x[k - 1] + e[k]
    noise = rng.normal(scale=sn, size=n)
    u = np.zeros(n + 2)
    res = np.zeros(n)
    acc = 0.0
    for k in range(n):
        res[k] = x[k] - u[k]
        acc += g * (res[k] + noise[k])
        u[k + 2] = acc
    nu = np.linspace(0, 0.5, 20001)
    w = np.full(nu.size, nu[1])
    w[[0, -1]] /= 2
    p = 1.0 / np.abs(1 - rho * np.exp(-2j * np.pi * nu)) ** 2
    z = np.exp(-2j * np.pi * nu)
    s = (1 - z) / (1 - z + g * z ** 2)
    t = g * z ** 2 / (1 - z + g * z ** 2)
    theory = 2 * (np.abs(s) ** 2 * p) @ w + 2 * (np.abs(t) ** 2) @ w * sn ** 2
    assert np.var(res[1000:]) == pytest.approx(theory, rel=0.03)


def test_bound_needs_an_integer_delay():
    psd = _psd()
    with pytest.raises(InputError, match="integer pure delay"):
        minimum_variance_bound(psd.freq_hz, psd.psd_m2_per_hz, 1000.0, np.ones((1, 3)) * 1e-30,
                               delay_frames=0.5)
    with pytest.raises(InputError):
        modal_residuals(psd, [0.0], 1000.0, "bound", loop=LoopParams(pure_delay_frames=0.5))


def test_sampled_data_residual_parts_add_up_and_the_open_loop_keeps_the_variance():
    """The one home of the sampled-data closed form (issue 14): total = intra-frame +
    disturbance + noise; open loop: intra-frame + frame-mean variance = the PSD's
    variance; a closed loop removes most of a slow disturbance's frame-mean part."""
    f = np.linspace(0.0, 200.0, 8001)
    p = np.vstack([1e-24 / (1.0 + (f / 2.0) ** 2),
                   1e-24 / (1.0 + (f / 2.0) ** 2) + 4e-24 * np.exp(-0.5 * ((f - 16.5) / 0.4) ** 2)])
    noise = np.array([[2e-28, 5e-28]])
    for a, b in (([0.4], [1.0]), ([0.5, -0.2, 0.05], [1.1, -0.15])):
        aa = np.broadcast_to(np.asarray(a, float), (1, 2, len(a)))
        bb = np.broadcast_to(np.asarray(b, float), (1, 2, len(b)))
        parts = sampled_data_residual_parts(f, p, 1000.0, aa, bb, noise, 1.0)
        # the same three positive parts added in another order (2 eps); house floor 1e-10
        np.testing.assert_allclose(parts["total"], parts["intra_frame"]
                                   + parts["disturbance"] + parts["noise"], rtol=1e-10)
        np.testing.assert_allclose(sampled_data_residual(f, p, 1000.0, aa, bb, noise, 1.0),
                                   parts["total"], rtol=0)
    openl = sampled_data_residual_parts(f, p, 1000.0, np.zeros((1, 2, 1)), np.zeros((1, 2, 1)),
                                        noise, 1.0)
    var = np.trapezoid(p, f, axis=-1)
    np.testing.assert_allclose(openl["intra_frame"][0] + openl["disturbance"][0], var, rtol=2e-3)
    assert np.all(openl["noise"] == 0)
    integ = sampled_data_residual_parts(f, p, 1000.0, np.full((1, 2, 1), 0.5),
                                        np.ones((1, 2, 1)), noise, 1.0)
    assert np.all(integ["disturbance"] < 0.2 * openl["disturbance"])
