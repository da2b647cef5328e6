"""Controller optimisation and residuals on analytic PSDs (paper section 3.3, 4.1)."""
import numpy as np
import pytest

from yieldao.ao.model import best_rate_residuals, ideal_wfs, modal_residuals, parse_magnitudes, residual_psd
from yieldao.ao.optimize import (evaluation_grid, max_integrator_gain, optimize_integrator,
                                 optimize_predictive, residual_variance, transfer_integrals)
from yieldao.ao.products import best_per_magnitude, read_residuals_csv, write_residuals_csv
from yieldao.ao.stability import check_controller
from yieldao.ao.transfer import integrator_coefficients
from yieldao.ao.wfs import modal_noise_psd
from yieldao.defaults import STABILITY_MARGINS, LoopParams
from yieldao.errors import InputError
from yieldao.wavefront.products import ModalPSD

PM = 1e-12
F = np.linspace(0, 200, 1001)     # 400 Hz data, 0.2 Hz resolution


def lorentzian(f, f0, width, var):
    x = width / np.pi / ((f - f0) ** 2 + width ** 2)
    return var * x / np.trapezoid(x, f)


def powerlaw(f, var, slope=-2.0, knee=1.0):
    x = 1.0 / (1.0 + (f / knee) ** (-slope))
    return var * x / np.trapezoid(x, f)


def analytic_psd():
    """Four modes: slow drift + 0.9 Hz line; steep drift + 16.5 Hz line; 16.5 Hz line alone;
    zero signal."""
    rows = [powerlaw(F, (4 * PM) ** 2) + lorentzian(F, 0.9, 0.05, (4 * PM) ** 2),
            powerlaw(F, (3 * PM) ** 2, -3) + lorentzian(F, 16.5, 0.2, (1 * PM) ** 2),
            lorentzian(F, 16.5, 0.3, (3 * PM) ** 2) + powerlaw(F, (0.3 * PM) ** 2),
            np.zeros_like(F)]
    return ModalPSD(F, np.array(rows), 400.0, name="analytic")


MAGS = np.array([-4.0, 0.0, 4.0, 8.0, 25.0])


def noise_for(rate, n_modes=4, mags=MAGS):
    nm = ideal_wfs(n_modes, 64)
    return modal_noise_psd(mags, 1 / rate, nm.propagation_rad2, nm.n_pupil_pixels)


def test_zero_signal_mode_gets_gain_zero_and_gain_zero_gives_open_loop():
    psd = analytic_psd()
    res = modal_residuals(psd, MAGS, 100.0, loop=LoopParams(psd_extrapolation="zero"))
    np.testing.assert_array_equal(res.gain[:, 3], 0.0)
    np.testing.assert_array_equal(res.residual_variance_m2[:, 3], 0.0)
    # V = 25: photon starved, every mode open loop, residual = open-loop variance
    np.testing.assert_array_equal(res.gain[-1], 0.0)
    # open loop: PSD x trapezoid weights summed over the compressed bins (~1000 positive
    # terms in another order than np.trapezoid: <= 1000 eps = 2e-13); house floor 1e-10
    np.testing.assert_allclose(res.residual_variance_m2[-1], psd.variance_m2(), rtol=1e-10)
    assert np.all(res.gain[0, :2] > 0)
    # a 16.5 Hz line alone is beyond a 100 Hz integrator: amplified, so left open
    assert res.gain[0, 2] == 0


def test_integrator_gain_is_global_minimum_over_stable_range():
    psd = analytic_psd()
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 1000.0)
    noise = noise_for(1000.0)
    # the paper's constraints (default): the coefficient box a_0 <= 1 and the exact
    # sampled-data stability limit z^2 - z + g = 0, g < 1, coincide; the hybrid model's
    # pi^2 / 9 = 1.097 is not reached
    assert max_integrator_gain(1e-3) == pytest.approx(1.0, rel=1e-6)
    margins = LoopParams(min_gain_margin=STABILITY_MARGINS[0],
                         min_phase_margin_deg=STABILITY_MARGINS[1])
    fit = optimize_integrator(grid, noise, margins)
    gain, var = fit.gain, fit.residual_variance_m2
    gmax = max_integrator_gain(1e-3, margins)
    assert gmax == pytest.approx(np.pi ** 2 / 9 / 2.5, rel=1e-3)   # GM >= 2.5 binds
    dense = np.linspace(0, gmax, 3001)
    ep, en = transfer_integrals(grid, *integrator_coefficients(dense))
    brute = (ep[None] + noise[:, :, None] * en[None, None]).min(-1)
    assert np.all(var <= brute * (1 + 1e-6) + 1e-40)
    assert np.all((gain >= 0) & (gain <= gmax))
    # the reported variance is the variance of the reported gain
    np.testing.assert_allclose(residual_variance(grid, noise, gain[..., None],
                                                 np.ones(gain.shape + (1,))), var, rtol=1e-9)


def test_residual_grows_with_magnitude():
    res = modal_residuals(analytic_psd(), np.arange(-4, 12, 1.0), 1000.0)
    tot = res.total_residual_variance_m2()
    assert np.all(np.diff(tot) >= -1e-12 * tot[:-1])


def test_predictive_never_worse_than_integrator_and_catches_vibration():
    psd = analytic_psd()
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 100.0)
    noise = noise_for(100.0)
    fit = optimize_integrator(grid, noise)
    gain, var_int = fit.gain, fit.residual_variance_m2
    pred = optimize_predictive(grid, noise, integrator_gain=gain, n_random=256, n_iter=40,
                               seed=3)
    a, b, var_pred = pred.a, pred.b, pred.residual_variance_m2
    assert pred.kind == "predictive"
    assert np.all(var_pred <= var_int * (1 + 1e-12))
    # the 16.5 Hz line (mode 3) is beyond a 100 Hz integrator's bandwidth: bright star,
    # predictive removes at least half of the integrator's residual variance
    assert var_pred[0, 2] < 0.5 * var_int[0, 2]
    rep = check_controller(1e-2, a, b)
    assert np.all(rep.acceptable)
    assert np.all(a[..., 0] >= 0) and np.all(np.abs(a) <= 1) and np.all(np.abs(b) <= 1)


def test_predictive_residual_is_monotone_in_magnitude():
    """A fainter star's controller is available at a brighter magnitude with less noise, so
    the optimum cannot get worse as the star gets brighter (cross-magnitude exchange)."""
    psd = analytic_psd().truncate(3)
    mags = np.arange(-4.0, 11.0, 1.0)
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 100.0)
    var = optimize_predictive(grid, noise_for(100.0, 3, mags), n_random=256,
                              n_iter=30).residual_variance_m2
    assert np.all(np.diff(var, axis=0) >= -1e-12 * var[1:])


def test_predictive_is_seeded_and_deterministic():
    psd = analytic_psd().truncate(2)
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 100.0)
    noise = noise_for(100.0, 2, MAGS[:2])
    r1 = optimize_predictive(grid, noise, n_random=128, n_iter=10, seed=7)
    r2 = optimize_predictive(grid, noise, n_random=128, n_iter=10, seed=7)
    for name in ("a", "b", "residual_variance_m2"):
        np.testing.assert_array_equal(getattr(r1, name), getattr(r2, name))


def test_vectorised_equals_one_mode_at_a_time():
    psd = analytic_psd()
    res = modal_residuals(psd, MAGS[:3], 1000.0)
    one = modal_residuals(psd.truncate(1), MAGS[:3], 1000.0)
    np.testing.assert_allclose(one.residual_variance_m2[:, 0], res.residual_variance_m2[:, 0],
                               rtol=1e-10)


def test_powerlaw_extrapolation_continues_a_power_law():
    f = np.linspace(0, 200, 801)
    true = np.where(f > 0, 1e-24 * np.maximum(f, 1e-3) ** -2.5, 0.0)
    p = true.copy()
    p[0] = p[1]
    g = evaluation_grid(f, p[None], 1000.0, "powerlaw", relative_resolution=0)
    hi = g.freq_hz > 200
    np.testing.assert_allclose(g.psd_m2_per_hz[0, hi], 1e-24 * g.freq_hz[hi] ** -2.5, rtol=1e-6)
    expected = 1e-24 / 1.5 * (200 ** -1.5 - 500 ** -1.5)
    assert g.extrapolated_variance_m2[0] == pytest.approx(expected, rel=1e-3)
    gz = evaluation_grid(f, p[None], 1000.0, "zero", relative_resolution=0)
    assert gz.extrapolated_variance_m2[0] == 0
    # a 100 Hz loop needs no extrapolation; the noise band stops at 50 Hz
    g100 = evaluation_grid(f, p[None], 100.0, "powerlaw", relative_resolution=0)
    assert g100.freq_hz[-1] == 200 and g100.extrapolated_variance_m2[0] == 0
    assert g100.noise_weight_hz.sum() == pytest.approx(50.0)
    with pytest.raises(InputError, match="extrapolation"):
        evaluation_grid(f, p[None], 1000.0, "cubic")


def test_compressed_grid_preserves_variance_and_residuals():
    psd = analytic_psd()
    full = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 1000.0, relative_resolution=0)
    comp = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 1000.0, relative_resolution=0.01)
    assert comp.freq_hz.size < full.freq_hz.size / 2
    # the same ~1000 positive terms, summed per bin first: <= 1000 eps; house floor 1e-10
    np.testing.assert_allclose(comp.open_loop_variance_m2, full.open_loop_variance_m2, rtol=1e-10)
    a, b = integrator_coefficients(np.array([0.05, 0.2, 0.4]))
    ef, nf = transfer_integrals(full, a, b)
    ec, nc = transfer_integrals(comp, a, b)
    np.testing.assert_allclose(ec, ef, rtol=0.01, atol=1e-30)
    np.testing.assert_allclose(nc, nf, rtol=0.01)


def test_residual_psd_integrates_to_residual_variance():
    psd = analytic_psd()
    res = modal_residuals(psd, MAGS[:2], 100.0)
    f, before, after = residual_psd(psd, res, 0)
    np.testing.assert_allclose(np.trapezoid(after, f, axis=-1), res.residual_variance_m2[0],
                               rtol=0.02, atol=1e-30)
    np.testing.assert_allclose(np.trapezoid(before, f, axis=-1), psd.variance_m2(), rtol=1e-12)


def test_best_rate_per_magnitude_and_csv_round_trip(tmp_path):
    psd = analytic_psd()
    mags = np.array([-4.0, 2.0, 8.0])
    r100 = modal_residuals(psd, mags, 100.0)
    r1k = modal_residuals(psd, mags, 1000.0)
    best = best_rate_residuals(psd, mags, (100.0, 1000.0))
    tot = np.minimum(r100.total_residual_variance_m2(), r1k.total_residual_variance_m2())
    np.testing.assert_allclose(best.total_residual_variance_m2(), tot, rtol=1e-12)
    assert best.rate_hz[0] == 1000.0           # bright star: fast loop
    path = tmp_path / "residuals.csv"
    write_residuals_csv(best, path)
    back = read_residuals_csv(path)
    for name in ("magnitudes", "rate_hz", "n_pix", "residual_variance_m2", "a", "b",
                 "open_loop_variance_m2", "gain_margin", "noise_psd_m2_per_hz",
                 "noise_ratio_to_ideal", "noise_ratio_to_ideal_by_mag"):
        # variances travel as sigma in pm (%.17g): sqrt, / PM, * PM, square -- a few
        # roundings (1e-15); house floor 1e-10
        np.testing.assert_allclose(getattr(back, name), getattr(best, name), rtol=1e-10)
    # a WFS-sampling sweep keeps the noise ratio of the sampling chosen at each magnitude
    from yieldao.ao.model import WFSNoiseModel
    nm = ideal_wfs(4, 64)
    worse = WFSNoiseModel(nm.propagation_rad2 * 5, nm.n_pupil_pixels, nm.ratio_to_ideal * 5,
                          16, "scaled")
    sweep = best_per_magnitude([modal_residuals(psd, mags, 1000.0, noise_model=worse), r1k])
    np.testing.assert_array_equal(sweep.n_pix[:2], 64)
    np.testing.assert_array_equal(sweep.noise_ratio_to_ideal_by_mag[:2], 1.0)
    mixed = best_per_magnitude([r100, modal_residuals(psd, mags, 100.0, "predictive")])
    assert mixed.a.shape[-1] == 3 and mixed.b.shape[-1] == 2


def test_user_controller_is_checked_and_evaluated():
    from yieldao.ao import controller_residuals
    from yieldao.errors import UnstableControllerError
    psd = analytic_psd()
    opt = modal_residuals(psd, MAGS[:2], 100.0)
    user = controller_residuals(psd, MAGS[:2], 100.0, opt.a, opt.b)
    np.testing.assert_allclose(user.residual_variance_m2, opt.residual_variance_m2, rtol=1e-12)
    controller_residuals(psd, MAGS[:2], 100.0, [0.9], [1.0])         # stable: accepted
    margins = LoopParams(min_gain_margin=STABILITY_MARGINS[0],
                         min_phase_margin_deg=STABILITY_MARGINS[1])
    with pytest.raises(UnstableControllerError, match="gain margin"):
        controller_residuals(psd, MAGS[:2], 100.0, [0.9], [1.0], loop=margins)  # GM 1.2
    with pytest.raises(UnstableControllerError):
        controller_residuals(psd, MAGS[:2], 100.0, [0.3, 0, 0], [1.3, 0.0])  # unstable pole


def test_parse_magnitudes_and_errors():
    m = parse_magnitudes("-4:11:0.5")
    assert m.size == 31 and m[0] == -4 and m[-1] == 11
    np.testing.assert_array_equal(parse_magnitudes("0,3"), [0, 3])
    with pytest.raises(InputError, match="magnitudes"):
        parse_magnitudes("4:1:1")
    with pytest.raises(InputError, match="controller"):
        modal_residuals(analytic_psd(), [0.0], 100.0, "pid")
    with pytest.raises(InputError, match="noise_psd"):
        optimize_integrator(evaluation_grid(F, analytic_psd().psd_m2_per_hz, 100.0),
                            np.ones((2, 3)))


def test_cli_writes_residuals_and_figures(tmp_path):
    from yieldao.cli import main
    from yieldao.wavefront import write_psd_csv
    write_psd_csv(analytic_psd(), tmp_path / "psd.csv")
    out = tmp_path / "ao"
    rc = main(["ao", "--psd", str(tmp_path / "psd.csv"), "--controller", "integrator",
               "--rate", "100,1000", "--npix", "64", "--mags", "-4:8:4", "--out", str(out)])
    assert rc == 0
    res = read_residuals_csv(out / "residuals.csv")
    assert res.magnitudes.tolist() == [-4, 0, 4, 8] and res.n_modes == 4
    for name in ("transfer_functions.png", "residuals_vs_magnitude.png", "psd_before_after.png",
                 "wfs_sensitivity.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import pandas as pd
    rp = pd.read_csv(out / "residual_psd.csv", comment="#")
    assert rp.shape[1] == 1 + 2 * 4 and rp["freq_hz"].iloc[-1] == pytest.approx(500.0)
    assert main(["ao", "--psd", str(tmp_path / "psd.csv"), "--wfs", "zernike",
                 "--out", str(out)]) == 2          # needs the spatial modes: InputError


def _transfer_integrals_plain(grid, a, b, delay_frames, psd_rows):
    """transfer_integrals as plain numpy array expressions (its implementation before the
    compiled kernel): an independent reference with a different summation order."""
    from yieldao.ao.optimize import _trig
    na, nb = a.shape[1], b.shape[1]
    cos, sin, pr, pi_, q2 = _trig(grid, max(na, nb + 1), delay_frames)
    pw = grid.psd_m2_per_hz * grid.weight_hz
    e_psd, e_noise = [], []
    for s in range(0, a.shape[0], 128):
        sl = slice(s, s + 128)
        ar = a[sl] @ cos[:na]
        ai = -(a[sl] @ sin[:na])
        br = 1.0 - b[sl] @ cos[1:nb + 1]
        bi = b[sl] @ sin[1:nb + 1]
        cr = br + pr * ar - pi_ * ai
        ci = bi + pr * ai + pi_ * ar
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / (cr * cr + ci * ci)
            h2 = (br * br + bi * bi) * inv
            hn2 = (ar * ar + ai * ai) * q2 * inv
        op = np.all(a[sl] == 0, axis=1)
        h2[op], hn2[op] = 1.0, 0.0
        e_psd.append(np.einsum("cf,cf->c", h2, pw[psd_rows[sl]]) if psd_rows is not None
                     else pw @ h2.T)
        e_noise.append(hn2 @ grid.noise_weight_hz)
    return np.concatenate(e_psd, axis=-1), np.concatenate(e_noise)


@pytest.mark.parametrize("rate, delay, orders", [(1000.0, 1.0, (2, 2)), (100.0, 0.4, (2, 2)),
                                                 (400.0, 1.0, (0, 1)), (400.0, 2.3, (3, 1))])
def test_compiled_transfer_integrals_equal_plain_expressions(rate, delay, orders):
    """The compiled kernel equals the numpy expressions to rounding (its sums run in another
    order), for both output forms, open loops and other controller orders; and a
    controller's integrals do not depend on its place in the batch, bit for bit (the
    kernel's SIMD lanes are independent controllers)."""
    p, q = orders
    psd = analytic_psd()
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, rate)
    rng = np.random.default_rng(5)
    th = rng.uniform(np.r_[0.0, -np.ones(p + q)], 1, (600, p + 1 + q))  # 2 blocks + 88
    th[:7] = 0.0                                                        # open loops
    th[:7, p + 1] = 1.0
    rows = rng.integers(0, psd.n_modes, th.shape[0])
    a, b = th[:, :p + 1], th[:, p + 1:]
    for r in (rows, None):
        got = transfer_integrals(grid, a, b, delay, psd_rows=r)
        ref = _transfer_integrals_plain(grid, a, b, delay, r)
        fin = np.isfinite(ref[1])
        assert fin.sum() > 100
        # sums of positive terms in another order (kernel sequential, numpy/BLAS blocked),
        # each term |B|^2 / |B + P A|^2 amplifying rounding near instability: measured
        # 7e-14 on this machine's BLAS, 14x below the former 1e-12; house floor 1e-10
        np.testing.assert_allclose(got[1][fin], ref[1][fin], rtol=1e-10, atol=0)
        np.testing.assert_allclose(got[0][..., fin], ref[0][..., fin], rtol=1e-10, atol=0)
        assert np.all(np.isinf(got[1][~fin]))
        assert np.all(got[1][:7] == 0.0)                    # open loop: no noise, |H| = 1
        ol = grid.open_loop_variance_m2
        np.testing.assert_allclose(got[0][:7] if r is not None else got[0][:, :7],
                                   ol[r[:7]] if r is not None else ol[:, None] * np.ones(7),
                                   rtol=1e-12)
    perm = rng.permutation(th.shape[0])
    ep, en = transfer_integrals(grid, a, b, delay, psd_rows=rows)
    ep_p, en_p = transfer_integrals(grid, a[perm], b[perm], delay, psd_rows=rows[perm])
    assert np.array_equal(ep_p, ep[perm]) and np.array_equal(en_p, en[perm])
    with pytest.raises(InputError, match="psd_rows"):
        transfer_integrals(grid, a, b, delay, psd_rows=rows[:-1])
    with pytest.raises(InputError, match="psd_rows"):
        transfer_integrals(grid, a, b, delay, psd_rows=rows + psd.n_modes)


def test_wide_box_pole_zero_search_option_is_never_worse_and_acceptable():
    """LoopParams.predictive_coefficient_bound / predictive_pole_starts (issue 11): on a steep
    drift with a fast loop (where two poles near z = 1, outside the paper's box, pay off) the
    option is never worse than the default search and its controllers pass the margins;
    bad values are refused. (The gain is case-dependent: ~0.3 % here, C mode 5 at V = -4,
    1 kHz: 3.0 -> 1.5 x the bound; studies/predictive_vs_bound.py.)"""
    import dataclasses
    psd = analytic_psd().truncate(2)
    mags = np.array([-4.0, 2.0, 8.0])
    rate = 1000.0
    nm = ideal_wfs(2, 64)
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, rate)
    noise = nm.noise_psd_m2_per_hz(mags, rate)
    base = LoopParams()
    wide = dataclasses.replace(base, predictive_coefficient_bound=2.5, predictive_pole_starts=256)
    j0 = optimize_predictive(grid, noise, base, n_random=256, n_iter=30).residual_variance_m2
    fit = optimize_predictive(grid, noise, wide, n_random=256, n_iter=30)
    assert np.all(fit.residual_variance_m2 <= j0 * (1 + 1e-9)), fit.residual_variance_m2 / j0
    rep = check_controller(1.0 / rate, fit.a, fit.b, base.pure_delay_frames,
                           base.min_gain_margin, base.min_phase_margin_deg)
    assert np.all(rep.acceptable)
    for bad in ({"predictive_coefficient_bound": 0.5},
                {"predictive_coefficient_bound": float("inf")},
                {"predictive_pole_starts": -1}, {"predictive_pole_starts": 2.5}):
        with pytest.raises(InputError):
            optimize_predictive(grid, noise, dataclasses.replace(base, **bad))


def test_shared_predictive_design_gives_the_same_controllers_bit_for_bit(tmp_path):
    """One ladder design serves other sensors, samplings and magnitudes: the controllers
    equal, bit for bit, those of calls that design for themselves (optimiser level, with a
    short search; then the stage API and its on-disk cache); a design for another rate,
    mode count or controller order is refused by name."""
    from yieldao.ao.optimize import predictive_candidates
    from yieldao.pipeline.residuals import cached_predictive_design
    psd = analytic_psd()
    loop = LoopParams()
    grid = evaluation_grid(psd.freq_hz, psd.psd_m2_per_hz, 100.0)
    short = dict(n_random=128, n_iter=8, seed=3)
    design = predictive_candidates(grid, loop, **short)
    for n_pix, mags in ((64, MAGS), (16, MAGS[::-1][:3]), (128, np.array([2.0]))):
        nm = ideal_wfs(4, n_pix)
        noise = modal_noise_psd(mags, 0.01, nm.propagation_rad2, nm.n_pupil_pixels)
        own = optimize_predictive(grid, noise, loop, **short)
        shared = optimize_predictive(grid, noise, loop, candidates=design, **short)
        np.testing.assert_array_equal(shared.residual_variance_m2, own.residual_variance_m2)
        np.testing.assert_array_equal(shared.a, own.a)
        np.testing.assert_array_equal(shared.b, own.b)
    # stage API: the design of design_predictive, and its exact NPZ round trip
    two = psd.truncate(1)
    own = modal_residuals(two, MAGS, 1000.0, "predictive", ideal_wfs(1, 32), loop, seed=1)
    full = cached_predictive_design(two, 1000.0, loop, 1, tmp_path)
    again = cached_predictive_design(two, 1000.0, loop, 1, tmp_path)
    assert len(list(tmp_path.glob("predictive-design-*.npz"))) == 1
    assert isinstance(full, type(design)) and full.n_modes == 1
    np.testing.assert_array_equal(again.theta, full.theta)
    shared = modal_residuals(two, MAGS, 1000.0, "predictive", ideal_wfs(1, 32), loop, seed=1,
                             candidates=again)
    np.testing.assert_array_equal(shared.residual_variance_m2, own.residual_variance_m2)
    with pytest.raises(InputError, match="designed at 1000 Hz"):
        modal_residuals(two, MAGS, 100.0, "predictive", loop=loop, candidates=full)
    with pytest.raises(InputError, match="need"):
        modal_residuals(psd.truncate(2), MAGS, 1000.0, "predictive", loop=loop,
                        candidates=full)
    with pytest.raises(InputError, match="orders"):
        modal_residuals(two, MAGS, 1000.0, "predictive", loop=LoopParams(predictive_p=3),
                        candidates=full)
    with pytest.raises(InputError, match="controller = 'integrator'"):
        modal_residuals(two, MAGS, 1000.0, "integrator", loop=loop, candidates=full)
    with pytest.raises(InputError, match="ladder=True"):
        optimize_predictive(grid, noise, loop, ladder=False, candidates=design, **short)


def test_paper_constraints_with_the_exact_sampled_data_check():
    """Default constraints (the paper's: the box and stability) with the exact check
    (``LoopParams.exact_check_tolerance``): every returned controller is stable in the
    exact sampled-data model, its reported variance is within 5 % of its exact one (or is
    the exact one), and in exact terms it is never more than 5 % worse than the optimum
    under the package's margins (on series C it is better: the report's margins row)."""
    from yieldao.ao.bound import sampled_data_residual_parts
    psd = analytic_psd()
    margins = LoopParams(min_gain_margin=STABILITY_MARGINS[0],
                         min_phase_margin_deg=STABILITY_MARGINS[1])
    below = []
    for rate in (100.0, 1000.0):
        paper = modal_residuals(psd, MAGS, rate, "predictive")
        safe = modal_residuals(psd, MAGS, rate, "predictive", loop=margins)

        def exact(r):
            return sampled_data_residual_parts(psd.freq_hz, psd.psd_m2_per_hz, rate, r.a,
                                               r.b, r.noise_psd_m2_per_hz)["total"]
        ep, es = exact(paper), exact(safe)
        assert np.all(np.isfinite(ep))
        assert np.all(ep <= 1.05 * paper.residual_variance_m2 * (1 + 1e-12))
        assert np.all(ep <= 1.05 * es + 1e-40)
        assert ep.sum() <= 1.01 * es.sum()
        assert np.all(paper.gain_margin >= 1.0)
        below.append(np.any(paper.gain_margin < 2.5))
    assert any(below)          # the paper's constraints admit loops the margins exclude


def test_the_optimiser_uses_the_one_loop_plant(monkeypatch):
    """The optimiser's plant is :func:`yieldao.ao.transfer.plant` (issue 28: it was built
    a second time as H_WFS^2 H_tau, equal only while H_DAC = H_WFS): a different DAC
    response reaches the optimiser's integrals."""
    import yieldao.ao.optimize as opt
    import yieldao.ao.transfer as tr
    f = np.linspace(0.1, 400.0, 64)
    psd = np.ones((1, f.size)) * 1e-24
    grid = evaluation_grid(f, psd, 1000.0)
    cos, sin, pr, pi_, q2 = opt._trig(grid, 2, 1.0)
    full, part = tr.plant(grid.freq_hz, grid.period_s, 1.0)
    assert np.allclose(pr + 1j * pi_, full, rtol=1e-14, atol=0)
    assert np.allclose(q2, np.abs(part) ** 2, rtol=1e-14, atol=0)
    monkeypatch.setattr(tr, "h_dac", lambda freq_hz, period_s: np.full(np.shape(freq_hz), 0.5))
    grid2 = evaluation_grid(f, psd, 1000.0)
    _, _, pr2, pi2, q22 = opt._trig(grid2, 2, 1.0)
    expected = 0.5 * tr.h_wfs(grid2.freq_hz, grid2.period_s) * tr.h_delay(
        grid2.freq_hz, grid2.period_s)
    # |H_tau| = 1: |0.5 e^{-i theta}|^2 = 0.25 to a few ulp of libm's sin/cos; house floor
    assert np.allclose(q22, 0.25, rtol=1e-10, atol=0)
    assert np.allclose(pr2 + 1j * pi2, expected, rtol=1e-14, atol=1e-15)
    assert not np.allclose(q22, q2)                           # the DAC edit reached it
