"""Synthetic series reproduce the paper's Table 1 and the statistics of section 2 and 4.4."""
import numpy as np
import pytest

from yieldao import InputError
from yieldao.defaults import SERIES_TOTAL_RMS_PM, table1_rows
from yieldao.wavefront import (band_variance_fraction, generate_series, modal_psd,
                               pca_decompose)
from yieldao.wavefront.pupil import make_luvoir_a_pupil
from yieldao.wavefront.synthetic import design_modes, series_spec


@pytest.fixture(scope="module")
def pupil128():
    return make_luvoir_a_pupil(128)


@pytest.fixture(scope="module")
def decomposed(pupil128):
    """Full-size (8000 x 128 x 128, 400 Hz) series A, B, C and their first 30 PCA modes."""
    out = {}
    for case in "ABC":
        series = generate_series(case, seed=0, pupil=pupil128)
        out[case] = (series, pca_decompose(series, 30))
    return out


@pytest.mark.parametrize("case", "ABC")
def test_pca_recovers_table1_rms_and_variance(decomposed, case):
    series, basis = decomposed[case]
    rows = table1_rows(case)
    rms_pm = basis.rms_m[:10] * 1e12
    var_pct = 100 * basis.variance_fraction[:10]
    for (mode, opd_pm, pct, _), got_rms, got_pct in zip(rows, rms_pm, var_pct):
        # within 10 %, or within the table's rounding to 0.1 pm (A mode 8: 1.9 % of
        # (3.2 pm)^2 is 0.44 pm, printed as 0.4)
        assert abs(got_rms - opd_pm) <= max(0.10 * opd_pm, 0.05 + 0.02 * opd_pm), \
            f"mode {mode} RMS {got_rms:.3f} vs {opd_pm}"
        assert abs(got_pct - pct) <= 3.0, f"mode {mode} % variance"


@pytest.mark.parametrize("case", "ABC")
def test_series_total_rms(decomposed, case):
    series, basis = decomposed[case]
    assert series.rms_m() * 1e12 == pytest.approx(SERIES_TOTAL_RMS_PM[case], rel=0.05)
    assert np.sqrt(basis.total_variance_m2) * 1e12 == pytest.approx(
        SERIES_TOTAL_RMS_PM[case], rel=0.05)


def test_series_B_16p5_hz_line_holds_20_percent_of_the_variance(decomposed):
    series, basis = decomposed["B"]
    psd = modal_psd(basis)
    frac = band_variance_fraction(psd, 16.5, half_width_hz=1.5,
                                  total_variance_m2=basis.total_variance_m2)
    assert frac == pytest.approx(0.20, abs=0.03)
    # the 0.9 Hz line of mode 2 (paper section 2.2)
    f = psd.freq_hz
    low = (f > 0.5) & (f < 1.3)
    share_mode2 = np.trapezoid(psd.psd_m2_per_hz[1, low], f[low]) / psd.variance_m2()[1]
    assert share_mode2 > 0.4


def test_series_C_has_at_least_20_usable_modes(decomposed):
    series, basis = decomposed["C"]
    frac = basis.variance_fraction
    assert np.all(np.diff(frac[:20]) < 0)        # distinct, ordered
    # mode 20 still carries a few pm RMS: sensible to a bright-guide-star WFS (section 4.2)
    assert basis.rms_m[19] * 1e12 > 2.0


def test_modes_are_orthonormal_over_the_pupil(decomposed):
    _, basis = decomposed["B"]
    z = basis.modes[:, basis.mask]
    gram = z @ z.T / basis.mask.sum()
    np.testing.assert_allclose(gram, np.eye(basis.n_modes), atol=1e-6)


def test_design_modes_are_orthonormal_and_piston_free(pupil128):
    z = design_modes(series_spec("C"), pupil128)
    np.testing.assert_allclose(z @ z.T / z.shape[1], np.eye(z.shape[0]), atol=1e-10)
    np.testing.assert_allclose(z.mean(axis=1), 0, atol=1e-10)


def test_same_seed_same_numbers_bit_for_bit():
    a = generate_series("B", seed=5, n_frames=256, n_pixels=32)
    b = generate_series("B", seed=5, n_frames=256, n_pixels=32)
    c = generate_series("B", seed=6, n_frames=256, n_pixels=32)
    assert a.opd_m.tobytes() == b.opd_m.tobytes()
    assert a.opd_m.tobytes() != c.opd_m.tobytes()


def test_highpass_cutoff_moves_the_variance_below_1_hz():
    """Without the paper's ~1 Hz cut-off, most of a steep power law sits below 1 Hz."""
    def low_share(hp):
        s = generate_series("B", seed=1, n_pixels=32, highpass_hz=hp)
        b = pca_decompose(s, 10)
        psd = modal_psd(b)
        low = psd.freq_hz < 1.0
        return np.trapezoid(psd.psd_m2_per_hz[:, low], psd.freq_hz[low]).sum() / \
            psd.variance_m2().sum()
    with_cut, without_cut = low_share(1.0), low_share(0.0)
    assert with_cut < 0.35
    assert without_cut > 0.5
    # Table 1 holds in both cases (calibration after the cut-off)
    s = generate_series("B", seed=1, n_pixels=32, highpass_hz=0.0)
    assert s.rms_m() * 1e12 == pytest.approx(9.9, rel=1e-6)


def test_random_segment_series_spreads_variance_over_many_modes(pupil128):
    s = generate_series("random", seed=0, pupil=pupil128)
    assert s.rms_m() * 1e12 == pytest.approx(110.0, rel=1e-6)
    b = pca_decompose(s, 120, method="randomized", n_iter=6)
    cum = np.cumsum(b.variance_fraction)
    # paper section 4.4: 31.5 % in 10 modes (+-5 points)
    assert cum[9] == pytest.approx(0.315, abs=0.05)
    # paper: 70 % in 40 modes. A 20-s record of 120 independent equal 1/f pistons gives
    # 62-64 % (measured over seeds and record lengths; the value saturates at ~64 %), so
    # the paper's 70 % is not reachable with its own stated recipe -- see the issue note.
    assert 0.58 < cum[39] < 0.75
    assert np.all(b.variance_fraction[40:] < 0.01)   # "individually less than 1 %"


def test_random_segment_pixels_carry_their_segments_piston_and_zero_outside():
    """The one-take construction of the random series: every pupil pixel equals the
    piston of its segment (one value per segment and frame), every other pixel is 0."""
    from yieldao.wavefront.pupil import make_luvoir_a_pupil
    pupil = make_luvoir_a_pupil(32)
    s = generate_series("random", seed=2, n_frames=64, pupil=pupil)
    seg = pupil.segment_index
    assert np.all(s.opd_m[:, ~pupil.mask] == 0)
    for k in np.unique(seg[pupil.mask]):
        pix = s.opd_m[:, pupil.mask & (seg == k)]                  # (frames, pixels of k)
        np.testing.assert_array_equal(pix, np.repeat(pix[:, :1], pix.shape[1], axis=1))
    assert np.unique(s.opd_m[5][pupil.mask]).size == np.unique(seg[pupil.mask]).size


def test_unknown_case_and_bad_parameters():
    with pytest.raises(InputError, match="series"):
        series_spec("D")
    with pytest.raises(InputError, match="sample_rate_hz"):
        generate_series("A", n_frames=64, n_pixels=16, sample_rate_hz=-1)
    with pytest.raises(InputError, match="n_frames"):
        generate_series("A", n_frames=2, n_pixels=16)
