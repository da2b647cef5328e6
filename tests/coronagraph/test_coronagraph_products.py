"""ContrastSensitivity: long-exposure formula, dark-hole statistics, FITS, Table 1 mode."""
import dataclasses

import numpy as np
import pytest

from yieldao.coronagraph.aplc import make_aplc
from yieldao.coronagraph.apodizer import default_apodizer, default_apodizer_record
from yieldao.coronagraph.design_default import design_params, luvoir_pupil_transmission
from yieldao.coronagraph.products import ContrastSensitivity, from_table1
from yieldao.coronagraph.sensitivity import compute_sensitivity
from yieldao.defaults import table1_rows
from yieldao.errors import InputError
from yieldao.wavefront import generate_series, pca_decompose

#: The 10 % design over its design band (10 %, 5 wavelengths).
PARAMS10 = design_params("10pct")


@pytest.fixture(scope="session")
def apod128():
    return default_apodizer(128, PARAMS10)


@pytest.fixture(scope="session")
def sens(pupil128, modes128, apod128):
    # dE_i on the modes' 128 px, E0 on the design's 1024 px (issue 25)
    return compute_sensitivity(pupil128, modes128, apod128, PARAMS10,
                               static_pupil=luvoir_pupil_transmission(1024),
                               separations_lod=np.arange(0.0, 16.01, 1.0), label="test")


def test_design_dark_hole_is_below_1e9(sens):
    # issue 4 "done when": unaberrated E0 of the design < 1e-9 mean in the dark hole over
    # its design band; measured 3.45e-11 (yieldao/data/aplc_apodizer_10pct.md)
    assert sens.static_contrast() < 1e-9
    assert sens.static_contrast() == pytest.approx(3.45e-11, rel=0.05, abs=0)
    assert (sens.pupil_npix, sens.static_pupil_npix) == (128, 1024)


def test_default_record_matches_the_shipped_file(sens):
    rec = default_apodizer_record(PARAMS10)
    assert rec["verification"]["static_mean_n"] == pytest.approx(sens.static_contrast(),
                                                                 rel=1e-6, abs=0)


def test_long_exposure_formula_is_vectorised_and_linear_in_variances(sens):
    rng = np.random.default_rng(3)
    var = rng.uniform(0, 1e-22, (4, 3, sens.n_modes))
    maps = sens.intensity(var)
    assert maps.shape == (4, 3) + sens.dark_hole.shape
    one = sens.static_intensity() + np.einsum("i,ixy->xy", var[2, 1], sens.de2_band())
    # BLAS matmul against einsum: 10 positive terms in another order (2e-15); house floor
    np.testing.assert_allclose(maps[2, 1], one, rtol=1e-10)
    # eq. MeanContrast_calculation: I - |E0|^2 is linear in the variances
    both = sens.mean_contrast(var[0, 0] + var[1, 1]) - sens.static_contrast()
    sep = (sens.mean_contrast(var[0, 0]) + sens.mean_contrast(var[1, 1])
           - 2 * sens.static_contrast())
    assert both == pytest.approx(sep, rel=1e-10)


def test_long_exposure_equals_direct_propagation_of_decorrelated_coefficients(
        pupil128, modes128, apod128, sens):
    # 100 frames of coefficients with exactly zero sample mean and zero sample
    # cross-correlation (the formula's assumptions) -> the time-averaged intensity of the
    # exact propagation equals |E0|^2 + sum_i <a_i^2> |dE_i|^2 up to non-linear terms
    rng = np.random.default_rng(7)
    n_frames, n_modes = 100, 10
    a = rng.standard_normal((n_frames, n_modes))
    a -= a.mean(axis=0)
    q, _ = np.linalg.qr(a)
    rms = np.array([6.3, 5.1, 2.9, 2.7, 2.2, 1.9, 1.5, 1.3, 0.9, 0.7]) * 1e-12  # Table 1, B
    coeffs = q * np.sqrt(n_frames) * rms
    model = make_aplc(pupil128, apod128, PARAMS10)
    total = np.zeros(sens.dark_hole.shape)
    for start in range(0, n_frames, 50):
        opd = np.einsum("ti,ixy->txy", coeffs[start:start + 50], modes128)
        total += (np.abs(model.propagate_opd(opd)) ** 2).mean(axis=1).sum(axis=0)
    # the dynamic parts (the product's E0 is the 1024-px one, the direct model's 128 px)
    static = sens.dark_hole_mean((np.abs(model.unaberrated_field()) ** 2).mean(axis=0))
    direct = sens.dark_hole_mean(total / n_frames) - static
    formula = sens.mean_contrast(np.mean(coeffs ** 2, axis=0)) - sens.static_contrast()
    assert formula == pytest.approx(direct, rel=0.01)


def test_fits_round_trip(sens, tmp_path):
    path = sens.to_fits(tmp_path / "sens.fits")
    back = ContrastSensitivity.from_fits(path)
    np.testing.assert_array_equal(back.e0, sens.e0)
    np.testing.assert_array_equal(back.de_per_m, sens.de_per_m)
    np.testing.assert_array_equal(back.dark_hole, sens.dark_hole)
    np.testing.assert_array_equal(back.core_throughput, sens.core_throughput)
    np.testing.assert_array_equal(back.wavelengths_m, sens.wavelengths_m)
    assert back.label == "test" and back.band_center_m == sens.band_center_m


def test_corrupt_or_incomplete_fits_is_an_input_error(tmp_path):
    bad = tmp_path / "bad.fits"
    bad.write_bytes(b"not a fits file")
    with pytest.raises(InputError):
        ContrastSensitivity.from_fits(bad)
    with pytest.raises(InputError, match="does not exist"):
        ContrastSensitivity.from_fits(tmp_path / "missing.fits")


def test_table1_mode_reproduces_the_paper_column_and_keeps_each_profile(sens):
    # paper-calibrated mode: 10 pm RMS of mode i gives Table 1's |dE|^2 (x 1e-10) as the
    # dark-hole mean at the central wavelength (issue 25: the mode's own map rescaled)
    tab = from_table1("B", sens)
    paper = np.array([r[3] for r in table1_rows("B")]) * 1e-10
    # the scale sqrt(want / have) squared back through |s dE|^2 and the dark-hole mean: a
    # few roundings (measured 4e-15); house floor 1e-10
    np.testing.assert_allclose(tab.mode_table()["mean_de2"], paper, rtol=1e-10, atol=0)
    k = sens.central_index
    for i in range(10):
        if paper[i] == 0:
            assert not np.any(tab.de_per_m[i])
            continue
        # the same map up to one factor (the profile kept, not flattened)
        dh = sens.dark_hole
        ratio = np.abs(tab.de_per_m[i, k][dh]) / np.abs(sens.de_per_m[i, k][dh])
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-10)
        # band mean within a few per cent of the central wavelength's
        var = np.zeros(10)
        var[i] = (10e-12) ** 2
        assert tab.mean_contrast(var) - tab.static_contrast() == pytest.approx(
            paper[i], rel=0.15, abs=0)


def test_mode_table_scales_as_rms_squared(sens):
    t10, t20 = sens.mode_table(10e-12), sens.mode_table(20e-12)
    np.testing.assert_allclose(t20["mean_de2"], 4 * t10["mean_de2"], rtol=1e-12)
    assert np.all(t10["rms_de2"] >= t10["mean_de2"])           # RMS >= mean


def test_azimuthal_profile_of_a_radial_map(sens):
    r = sens.separation_map_lod()
    sep, prof = sens.azimuthal_profile(np.stack([r ** 2, 2 * r ** 2]))
    assert prof.shape == (2, sep.size)
    # mean of r^2 in a thin annulus ~ (mean r)^2 (width 1/3 lambda/D)
    ok = (sep > 3) & (sep < 12)
    np.testing.assert_allclose(prof[0, ok], sep[ok] ** 2, rtol=0.01)
    np.testing.assert_allclose(prof[1], 2 * prof[0], rtol=1e-12)


def test_bad_products_and_variances_raise(sens):
    with pytest.raises(InputError, match="de_per_m"):
        dataclasses.replace(sens, de_per_m=sens.de_per_m[:, :2])
    with pytest.raises(InputError, match="non-finite"):
        dataclasses.replace(sens, e0=np.full_like(sens.e0, np.nan))
    with pytest.raises(InputError, match="modes"):
        sens.intensity(np.zeros(sens.n_modes + 1))
    with pytest.raises(InputError, match=">= 0"):
        sens.intensity(-np.ones(sens.n_modes))
    with pytest.raises(InputError, match="non-finite"):
        sens.intensity(np.full(3, np.nan))


def test_long_exposure_on_10_modes_matches_direct_propagation_of_series_b(apod128):
    # paper section 2.3: 10 PCA modes reproduce the direct propagation of series B to
    # < 1 %; here 200 frames of the synthetic series B, PCA on those frames (zero-mean,
    # uncorrelated coefficients), formula on the first 10 modes vs exact propagation of
    # the full OPD maps (all modes, non-linear), dark-hole means over the 10 % band
    series = generate_series("B", seed=3, n_frames=2400)
    frames = dataclasses.replace(series, opd_m=series.opd_m[::12])     # 200 frames, 6 s
    basis = pca_decompose(frames, 40)
    pupil = luvoir_pupil_transmission(frames.mask.shape[0])
    sens40 = compute_sensitivity(pupil, basis.modes, apod128, PARAMS10, separations_lod=[6.0])
    model = make_aplc(pupil, apod128, PARAMS10)
    opd = frames.opd_m.astype(float) - frames.opd_m.mean(axis=0)
    total = np.zeros(sens40.dark_hole.shape)
    for start in range(0, opd.shape[0], 40):
        total += (np.abs(model.propagate_opd(opd[start:start + 40])) ** 2).mean(axis=1).sum(0)
    direct = sens40.dark_hole_mean(total / opd.shape[0])
    static = sens40.static_contrast()
    var = np.mean(basis.coefficients_m ** 2, axis=1)
    sens10 = sens40.truncate(10)
    formula10 = sens10.mean_contrast(var[:10])
    # measured (seed 3, 200 frames): total -1.2 %, dynamic part -4.5 % with 10 modes (the
    # truncation: modes 11-40 of the synthetic series), -0.02 % with 40 modes
    assert formula10 == pytest.approx(direct, rel=0.03)
    assert formula10 - static == pytest.approx(direct - static, rel=0.06)
    formula40 = sens40.mean_contrast(var)
    assert formula40 - static == pytest.approx(direct - static, rel=0.005)
