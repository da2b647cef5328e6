"""Pupil-plane check (issue 12): frame-by-frame APLC propagation vs the modal contrast
formula, the truncation check of paper section 2.3 and ``yieldao validate``."""
import numpy as np
import pandas as pd
import pytest

from yieldao.coronagraph.aplc import dark_hole_mask, make_aplc
from yieldao.coronagraph.apodizer import default_apodizer
from yieldao.coronagraph.long_exposure import long_exposure_intensity
from yieldao.errors import InputError
from yieldao.wavefront import make_luvoir_a_pupil


@pytest.fixture(scope="module")
def aplc64():
    pupil = make_luvoir_a_pupil(64)
    model = make_aplc(pupil.transmission, default_apodizer(64))
    dh = dark_hole_mask(model.image_lod, 3.5, 12.0)
    return pupil, model, dh


@pytest.fixture(scope="module")
def aplc128():
    """The 128-pixel model of the dynamic field (the modes' grid; issue 25: dE_i is
    converged there, the static field only at 1024 px, passed as e0 below)."""
    pupil = make_luvoir_a_pupil(128)
    model = make_aplc(pupil.transmission, default_apodizer(128))
    dh = dark_hole_mask(model.image_lod, 3.5, 12.0)
    return pupil, model, dh


def test_long_exposure_equals_direct_propagation(aplc64):
    """The split E0 + single-precision dynamic field equals the package's exact
    propagate_opd (double precision) frame by frame."""
    pupil, model, dh = aplc64
    rng = np.random.default_rng(0)
    opd = rng.normal(size=(6, 64, 64)) * 2e-10 * pupil.mask
    le = long_exposure_intensity(model, opd, dh, batch=4)
    ref = np.abs(model.propagate_opd(opd)) ** 2
    np.testing.assert_allclose(le.mean_intensity, ref.mean(axis=0), rtol=1e-4,
                               atol=1e-6 * ref.max())
    np.testing.assert_allclose(le.frame_dark_hole_mean, ref.mean(axis=1)[:, dh].mean(-1),
                               rtol=1e-4)
    # the same through an iterable of batches, in double precision
    le2 = long_exposure_intensity(model, iter([opd[:3], opd[3:]]), dh, precision="double")
    np.testing.assert_allclose(le2.frame_dark_hole_mean, le.frame_dark_hole_mean, rtol=1e-4)
    with pytest.raises(InputError):
        long_exposure_intensity(model, np.zeros((2, 32, 32)), dh)


def test_long_exposure_matches_modal_formula_for_two_modes(aplc128):
    """Two orthonormal modes with independent +-sigma coefficients: the propagated long
    exposure is |E0|^2 + sum sigma_i^2 |dE_i|^2 (the cross term cancels exactly in the
    4-frame design; the neglected second-order term 2 Re(E0* E2) sigma^2 is small where
    E0 is, i.e. in a good dark hole)."""
    from yieldao.coronagraph.sensitivity import compute_sensitivity
    pupil, model, dh = aplc128
    m = pupil.mask
    yy, xx = np.mgrid[-1:1:128j, -1:1:128j]
    # ripples of 6 and 8 cycles per pupil: speckles inside the 3.5-12 lambda/D dark hole
    z = np.stack([np.where(m, np.sin(6 * np.pi * xx), 0),
                  np.where(m, np.cos(8 * np.pi * yy), 0)]).astype(float)
    z -= np.array([zz[m].mean() for zz in z])[:, None, None] * m
    z /= np.sqrt(np.array([np.mean(zz[m] ** 2) for zz in z]))[:, None, None]
    sens = compute_sensitivity(pupil, z, default_apodizer(),
                               static_pupil=make_luvoir_a_pupil(1024))
    sig = np.array([20e-12, 30e-12])
    signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])
    opd = np.einsum("ti,ixy->txy", signs * sig, z)
    le = long_exposure_intensity(model, opd, dh, e0=sens.e0)
    modal = sens.mean_contrast((sig ** 2)[None])[0]
    dyn_sim = le.dark_hole_mean(dh) - sens.static_contrast()
    dyn_mod = modal - sens.static_contrast()
    assert dyn_mod > 0.5 * sens.static_contrast()      # the dynamic part is not negligible
    assert dyn_sim / dyn_mod == pytest.approx(1.0, rel=0.01)


@pytest.fixture(scope="module")
def reduced_validation(tmp_path_factory):
    from yieldao.config import apply_overrides
    from yieldao.defaults import Config
    from yieldao.pipeline.validate import ValidationSettings, run_validation
    cfg = apply_overrides(Config(), ["series.n_frames=800", "series.n_modes=12"])
    s = ValidationSettings(n_frames=6000, n_realisations=2, n_pupil_frames=120,
                           n_truncation_frames=120, n_controlled=6)
    out = tmp_path_factory.mktemp("validate")
    return out, run_validation("B", ["integrator"], [-4.0, 5.0], out, cfg, s)


@pytest.mark.slow
def test_validate_reduced_tables_and_criteria(reduced_validation):
    """~100 s on a loaded machine (128-px APLC and sensitivities): slow; the default run
    exercises the same path through the demo's reduced validation stage."""
    out, r = reduced_validation
    v = pd.read_csv(out / "validation.csv")
    assert list(v.columns[:6]) == ["controller", "magnitude", "mode", "analytic_rms_pm",
                                   "simulated_rms_pm", "ratio"]
    assert len(v) == 2 * 6 and np.all(np.abs(v.ratio - 1) < 0.10)
    # 6000 frames x 2 realisations only (the full run: 40 000 x 4, < 3 %)
    assert np.all(v.simulated_rms_err_pm / v.simulated_rms_pm < 0.06)
    c = pd.read_csv(out / "contrast_check.csv")
    assert list(c.columns[:5]) == ["controller", "magnitude", "modal_contrast",
                                   "simulated_contrast", "ratio"]
    assert np.all(np.abs(c.ratio - 1) < 0.10)
    # the formula evaluated with the propagated frames' own variances: the coronagraph
    # part of the check alone (linearisation + truncation to the basis)
    assert np.all(np.abs(c.simulated_contrast / c.modal_contrast_frame_variances - 1) < 0.03)
    dyn = ((c.simulated_contrast - c.static_contrast)
           / (c.modal_contrast_frame_variances - c.static_contrast))
    # dynamic part alone: with 120 frames the sample cross-correlations <a_i a_j> (~1/sqrt(120))
    # and sample means, which the formula drops, are ~10 % of it (2000 frames: ~2 %)
    assert np.all(np.abs(dyn - 1) < 0.25) and np.all(c.simulated_contrast > 1.02 * c.static_contrast)
    for f in ("contrast_check.png", "validation_psd_integrator_V-4.png",
              "truncation_check.csv"):
        assert (out / f).stat().st_size > 0
    t = r["truncation"]
    assert 0 < t["relative_diff"] < 0.05 and t["diff_std"] > 0


def test_validate_cli_rejects_bad_controller(tmp_path, capsys):
    from yieldao.cli import main
    rc = main(["validate", "--controller", "pid", "--out", str(tmp_path), "--frames", "2000",
               "--set", "series.n_frames=400", "--set", "series.n_pixels=32"])
    assert rc == 2 and "controller" in capsys.readouterr().err


def test_validate_drive_cube_runs_the_loop_on_the_cube_itself(tmp_path):
    """``--drive cube`` (issue 27): the closed loop driven by the series' own PCA
    coefficients, resampled to the loop rate, instead of Gaussian series drawn from the
    PSDs the analytic model uses -- a check that shares no PSD estimate with it. Reduced
    grid (CI): a 4 s series, 6 modes, no pupil-plane check."""
    from yieldao.cli import main
    rc = main(["validate", "--series", "B", "--drive", "cube", "--controller", "integrator",
               "--mags=-4,5", "--realisations", "2", "--pupil-frames", "0",
               "--truncation-frames", "0", "--set", "series.n_frames=1600",
               "--set", "series.n_modes=12", "--out", str(tmp_path)])
    assert rc == 0
    v = pd.read_csv(tmp_path / "validation.csv")
    assert len(v) == 2 * 8
    # the cube's 1600 frames at 400 Hz last 4 s: 4000 loop frames at 1 kHz
    assert np.all(np.isfinite(v.simulated_rms_pm)) and np.all(v.simulated_rms_pm > 0)
    tot = (v.groupby("magnitude").simulated_rms_pm.apply(lambda x: (x ** 2).sum() ** 0.5)
           / v.groupby("magnitude").analytic_rms_pm.apply(lambda x: (x ** 2).sum() ** 0.5))
    assert np.all(np.abs(tot - 1) < 0.15), tot
    from yieldao.ao.simulate import simulate_residuals
    from yieldao.errors import InputError
    with pytest.raises(InputError, match="drive_rate_hz"):
        from yieldao.wavefront import generate_series, modal_psd, pca_decompose
        from yieldao.ao import modal_residuals
        basis = pca_decompose(generate_series("B", seed=0, n_frames=800, n_pixels=32), 3)
        psd = modal_psd(basis)
        res = modal_residuals(psd, [0.0], 1000.0)
        simulate_residuals(psd, res, drive_m=basis.coefficients_m)
