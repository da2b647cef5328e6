"""PCA against the full SVD; one-sided PSDs and Parseval; slope and line finding; table; CLI."""
import numpy as np
import pandas as pd
import pytest

from yieldao import InputError
from yieldao.cli import main
from yieldao.wavefront import (OPDSeries, find_vibration_peaks, fit_psd_slope,
                               generate_series, modal_psd, modes_table, pca_decompose,
                               psd_of_series, read_modes_fits, read_psd_csv)
from yieldao.wavefront.psd import welch_parseval_ratio


@pytest.fixture(scope="module")
def small_b():
    return generate_series("B", seed=2, n_frames=1200, n_pixels=32)


def test_randomized_pca_matches_full_svd(small_b):
    fast = pca_decompose(small_b, 15, method="randomized")
    full = pca_decompose(small_b, 15, method="full")
    np.testing.assert_allclose(fast.singular_values, full.singular_values, rtol=1e-4)
    np.testing.assert_allclose(fast.modes[:8], full.modes[:8], atol=1e-3)
    np.testing.assert_allclose(fast.coefficients_m[:8], full.coefficients_m[:8],
                               atol=1e-3 * full.rms_m[0])


def test_variances_add_up_to_the_spatial_variance(small_b):
    b = pca_decompose(small_b, 200, method="full")
    # appendix eq. temporal_spatial_variance: sum of modal variances = mean spatial variance
    assert np.sum(b.rms_m ** 2) == pytest.approx(small_b.rms_m() ** 2, rel=1e-5)
    assert b.variance_fraction.sum() == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(b.coefficients_m.mean(axis=1), 0, atol=1e-16)


def test_sign_convention_is_deterministic(small_b):
    b1 = pca_decompose(small_b, 5, seed=1)
    b2 = pca_decompose(small_b, 5, seed=2)
    np.testing.assert_allclose(b1.modes, b2.modes, atol=1e-5)
    peak = np.abs(b1.modes.reshape(5, -1)).argmax(axis=1)
    assert np.all(b1.modes.reshape(5, -1)[np.arange(5), peak] > 0)


def test_fewer_frames_than_modes_is_an_error():
    s = generate_series("A", seed=0, n_frames=20, n_pixels=16, n_modes=10)
    with pytest.raises(InputError, match="fewer frames than modes"):
        pca_decompose(s, 30)


def test_one_sided_white_noise_level():
    """One-sided PSD of white noise of variance s^2 sampled at fs is 2 s^2 / fs."""
    rng = np.random.default_rng(0)
    fs, sigma = 400.0, 3.0
    x = sigma * rng.standard_normal(2 ** 15)
    f, p, _ = psd_of_series(x, fs, method="welch", normalize=False)
    assert np.mean(p[0, 5:-5]) == pytest.approx(2 * sigma ** 2 / fs, rel=0.03)


def test_parseval_for_every_estimator(small_b):
    b = pca_decompose(small_b, 10)
    var = b.rms_m ** 2
    for kwargs in ({"method": "periodogram", "normalize": False}, {"method": "welch"}):
        psd = modal_psd(b, **kwargs)
        np.testing.assert_allclose(psd.variance_m2(), var, rtol=0.01)
    # the raw Welch estimate misses power below 1/segment length, so on this short (3-s)
    # record it falls short of the variance; normalisation restores it at the lowest bin
    ratio = welch_parseval_ratio(b)
    assert np.all(ratio > 0.9)
    raw = modal_psd(b, normalize=False)
    fixed = modal_psd(b)
    short = ratio > 1
    np.testing.assert_allclose(fixed.psd_m2_per_hz[short, 2:], raw.psd_m2_per_hz[short, 2:])


def test_slope_fit_recovers_a_power_law():
    f = np.linspace(0, 200, 4001)
    p = np.zeros_like(f)
    p[1:] = 3e-24 * f[1:] ** -1.7
    assert fit_psd_slope(f, p)[0] == pytest.approx(-1.7, abs=0.02)


def test_peak_finder_finds_a_line_and_its_share():
    f = np.linspace(0, 200, 1001)
    p = np.zeros_like(f)
    p[1:] = f[1:] ** -1.5
    i = np.argmin(np.abs(f - 16.6))
    p[i] += 20 * p[i] / (f[1] - f[0])            # a one-bin line
    cont = np.trapezoid(p, f)
    peaks = find_vibration_peaks(f, p)
    assert peaks and peaks[0][0] == pytest.approx(16.6)
    line = p[i] - f[i] ** -1.5
    assert peaks[0][1] == pytest.approx(line * (f[1] - f[0]) / cont, rel=0.1)


def test_modes_table_columns(small_b):
    b = pca_decompose(small_b, 12)
    t = modes_table(b, modal_psd(b), 10)
    assert list(t.columns[:5]) == ["mode", "opd_rms_pm", "var_pct", "cum_var_pct", "psd_slope"]
    assert len(t) == 10
    assert t["cum_var_pct"].is_monotonic_increasing


def test_modes_cli_writes_table_maps_psds_and_figures(tmp_path):
    out = tmp_path / "m"
    rc = main(["modes", "--series", "A", "--n-modes", "12", "--out", str(out),
               "--set", "series.n_frames=800", "--set", "series.n_pixels=32"])
    assert rc == 0
    t = pd.read_csv(out / "modes_table.csv")
    assert len(t) == 12
    basis = read_modes_fits(out / "modes.fits")
    psd = read_psd_csv(out / "psd.csv")
    assert basis.n_modes == 12 and psd.n_modes == 12
    np.testing.assert_allclose(psd.variance_m2(), basis.rms_m ** 2, rtol=1e-6)
    assert (out / "modes.png").stat().st_size > 1000
    assert (out / "psd.png").stat().st_size > 1000


def test_modes_cli_reports_a_missing_file(tmp_path, capsys):
    assert main(["modes", "--series", str(tmp_path / "no.fits"), "--out", str(tmp_path)]) == 2
    assert "neither" in capsys.readouterr().err


def test_series_modes_cache_returns_identical_products(tmp_path):
    from yieldao.config import apply_overrides
    from yieldao.defaults import Config
    from yieldao.pipeline.store import cached_series_modes
    cfg = apply_overrides(Config(), ["series.n_frames=600", "series.n_pixels=32"])
    b1, p1 = cached_series_modes("B", cfg, n_modes=8, store=tmp_path)
    assert len(list(tmp_path.glob("modes-*.npz"))) == 1
    b2, p2 = cached_series_modes("B", cfg, n_modes=8, store=tmp_path)
    assert b1.modes.tobytes() == b2.modes.tobytes()
    assert p1.psd_m2_per_hz.tobytes() == p2.psd_m2_per_hz.tobytes()
    b3, _ = cached_series_modes("B", cfg, n_modes=8, seed=1, store=tmp_path)
    assert len(list(tmp_path.glob("modes-*.npz"))) == 2
    assert b3.coefficients_m.tobytes() != b1.coefficients_m.tobytes()


def test_series_modes_of_a_given_series_equal_those_it_generates():
    """``series=`` (the caller's series, decomposed instead of generated again) gives the
    products of the generated series bit for bit."""
    from yieldao.config import apply_overrides
    from yieldao.defaults import Config
    from yieldao.wavefront import get_series, series_modes
    cfg = apply_overrides(Config(), ["series.n_frames=600", "series.n_pixels=32"])
    b1, p1 = series_modes("B", cfg, n_modes=8)
    b2, p2 = series_modes("B", cfg, n_modes=8, series=get_series("B", cfg))
    for name in ("modes", "coefficients_m", "variance_fraction"):
        np.testing.assert_array_equal(getattr(b1, name), getattr(b2, name))
    np.testing.assert_array_equal(p1.psd_m2_per_hz, p2.psd_m2_per_hz)


@pytest.mark.parametrize("k", [0.3, 3.0])
def test_a_scaled_series_is_its_decomposition_scaled(k):
    """series_modes(rms_scale=k) scales the unscaled decomposition (scale_modes, issue 30:
    one PCA per series for the stability study); independently, the PCA of the series
    generated at k x its RMS gives the same modes, coefficients and PSDs (to the float32
    rounding of the cube: measured 4e-6, 3e-7, 2e-5)."""
    from yieldao.config import load_config
    from yieldao.wavefront import get_series, modal_psd, pca_decompose, series_modes
    cfg = load_config(None, ["series.n_frames=800", "series.n_pixels=64"])
    direct = pca_decompose(get_series("C", cfg, rms_scale=k), 12)
    b, p = series_modes("C", cfg, n_modes=12, rms_scale=k)
    sign = np.sign(np.sum(direct.modes * b.modes, axis=(1, 2)))
    np.testing.assert_allclose(sign[:, None, None] * b.modes, direct.modes, atol=5e-5)
    np.testing.assert_allclose(sign[:, None] * b.coefficients_m, direct.coefficients_m,
                               atol=3e-6 * np.abs(direct.coefficients_m).max())
    np.testing.assert_allclose(p.psd_m2_per_hz, modal_psd(direct).psd_m2_per_hz, rtol=2e-4)
    assert b.total_variance_m2 == pytest.approx(direct.total_variance_m2, rel=1e-7)
    np.testing.assert_array_equal(b.variance_fraction,
                                  series_modes("C", cfg, n_modes=12)[0].variance_fraction)
