"""Apodizer LP (Zimmerman et al. 2016 formulation): solves and meets its constraints."""
import dataclasses

import numpy as np
import pytest

from yieldao.coronagraph.aplc import band_wavelengths_m, dark_hole_mask, make_aplc
from yieldao.coronagraph.apodizer_design import design_apodizer, lp_size
from yieldao.coronagraph.design_default import luvoir_pupil_transmission, verify_design
from yieldao.defaults import CoronagraphParams
from yieldao.errors import InputError

PARAMS = dataclasses.replace(CoronagraphParams(), design_n_wavelengths=3,
                             design_contrast=1e-9)


@pytest.fixture(scope="module")
def design32(pupil32):
    return design_apodizer(pupil32, PARAMS, symmetry="xy")


def test_small_lp_solves_and_reports_its_size_and_time(design32, pupil32):
    assert design32.status == "optimal"
    assert design32.solve_time_s > 0
    n_var, n_con = lp_size(pupil32, PARAMS, symmetry="xy")
    assert (design32.n_variables, design32.n_constraints) == (n_var, n_con)
    assert 0.05 < design32.transmission <= 1.0
    a = design32.apodizer
    assert a.min() >= 0 and a.max() <= 1
    np.testing.assert_array_equal(a, a[:, ::-1])        # left-right symmetric


def test_design_meets_its_contrast_bound_in_the_forward_model(design32, pupil32):
    # propagate the LP solution with the forward model on the LP's constraint grid: every
    # dark-hole pixel at every design wavelength (all four quadrants) is below c
    q = PARAMS.design_image_sampling_px_per_lod
    wl = band_wavelengths_m(PARAMS.band_center_m, PARAMS.design_bandwidth_fraction,
                            PARAMS.design_n_wavelengths)
    model = make_aplc(pupil32, design32.apodizer, PARAMS, wavelengths_m=wl,
                      image_sampling_px_per_lod=q,
                      image_half_width_lod=PARAMS.dark_hole_outer_lod + 1 / q)
    dh = dark_hole_mask(model.image_lod, 3.5, 12.0)
    inten = np.abs(model.unaberrated_field()) ** 2
    assert inten[:, dh].max() <= 1.01 * PARAMS.design_contrast
    # and the clear-apodizer coronagraph is far from it (the LP did something)
    clear = np.abs(make_aplc(pupil32, None, PARAMS, wavelengths_m=wl).unaberrated_field()) ** 2
    assert clear[:, dark_hole_mask(make_aplc(pupil32, None, PARAMS).image_lod, 3.5, 12)].mean() > 1e-6


def test_xy_symmetry_gives_the_same_optimum_as_x_symmetry(pupil32):
    # the pupil is symmetric in y too, so the x-symmetric LP (complex field, 4 rows per
    # pixel) and the xy-symmetric one (real field, 2 rows) must reach the same optimum
    mono = dataclasses.replace(PARAMS, design_n_wavelengths=1)
    dx = design_apodizer(pupil32, mono, symmetry="x")
    dxy = design_apodizer(pupil32, mono, symmetry="xy")
    assert dxy.n_variables < dx.n_variables and dxy.n_constraints < dx.n_constraints
    assert dxy.transmission == pytest.approx(dx.transmission, rel=2e-3)


def test_auto_symmetry_picks_xy_for_the_strut_free_pupil(pupil32):
    assert lp_size(pupil32, PARAMS) == lp_size(pupil32, PARAMS, symmetry="xy")
    lopsided = pupil32.copy()
    lopsided[2, :] = 0.0                                  # breaks y symmetry only
    assert lp_size(lopsided, PARAMS) == lp_size(lopsided, PARAMS, symmetry="x")


def test_symmetry_not_in_the_pupil_is_refused(pupil32):
    bad = pupil32.copy()
    bad[5, 3] = 0.0
    with pytest.raises(InputError, match="symmetric"):
        design_apodizer(bad, PARAMS, symmetry="x")
    with pytest.raises(InputError, match="cells"):
        design_apodizer(pupil32, PARAMS, cells=3)
    with pytest.raises(InputError, match="solver"):
        design_apodizer(pupil32, PARAMS, solver="GUROBI")


def test_peak_objective_maximises_the_lyot_transmitted_peak(design32, pupil32):
    # same feasible set, other objective: the "peak" LP's unocculted peak sum(P A L) is at
    # least that of the transmission LP's design, which in turn transmits more sum(P A)
    peak = design_apodizer(pupil32, PARAMS, symmetry="xy", objective="peak")
    lyot = make_aplc(pupil32, None, PARAMS).lyot

    def amp(a):
        return float(np.sum(pupil32 * a * lyot))
    assert peak.status == "optimal"
    assert amp(peak.apodizer) >= amp(design32.apodizer) * (1 - 1e-4)
    assert np.sum(pupil32 * design32.apodizer) >= np.sum(pupil32 * peak.apodizer) * (1 - 1e-4)
    with pytest.raises(InputError, match="objective"):
        design_apodizer(pupil32, PARAMS, objective="throughput")


def test_shipped_design_refuses_a_foreign_lyot_stop():
    from yieldao.coronagraph.apodizer import APODIZER_10PCT, default_apodizer
    ok = dataclasses.replace(CoronagraphParams(), apodizer=APODIZER_10PCT,
                             lyot_inner_fraction=0.12, lyot_outer_fraction=0.982,
                             fpm_radius_mas=26.5)
    assert default_apodizer(32, ok).shape == (32, 32)
    with pytest.raises(InputError, match="lyot_outer_fraction"):
        default_apodizer(32, dataclasses.replace(ok, lyot_outer_fraction=0.9))


def test_cell_field_matrix_equals_propagating_each_basis_image(pupil32):
    # the factorised G (cell-local transforms + the mask-plane kernel K) against the
    # direct route: every orbit's apodizer image propagated through the forward model
    from yieldao.coronagraph import apodizer_design as ad
    pupil = luvoir_pupil_transmission(64)
    model = ad._design_model(pupil, PARAMS, None)
    rows, cols = ad._variables(pupil, "xy", 4)
    dh = ad._constraint_pixels(model, PARAMS, "xy")
    g = ad.cell_field_matrix(model, pupil, rows, cols, 4, dh)
    cells = np.zeros((rows.shape[1], 16, 16))
    for r, c in zip(rows, cols):
        cells[np.arange(rows.shape[1]), r, c] = 1.0
    basis = cells.repeat(4, axis=1).repeat(4, axis=2) * pupil
    field = np.broadcast_to(basis[:, None], (basis.shape[0], model.n_wavelengths, 64, 64))
    image = model.propagate_apodized(np.array(field, complex), normalise=False)
    direct = np.moveaxis(image[:, :, dh], 0, -1)
    # cell-local transforms against the whole-pupil propagation: other sums (measured 8e-16
    # of the largest entry); house floor 1e-10 of it (entries cancel: not relative)
    np.testing.assert_allclose(g, direct, rtol=0, atol=1e-10 * np.abs(direct).max())


@pytest.fixture(scope="module")
def converged_small_design():
    # a small design on a grid where the model is converged (512 px, 32 x 32 cells,
    # default geometry, 10 % band at 3 wavelengths, bound 1e-9): ~10 s, cheap enough for
    # CI (measured: 4.18e-10 at 512 px, 4.23e-10 at 1024)
    p = dataclasses.replace(PARAMS, design_bandwidth_fraction=0.1, bandwidth_fraction=0.1,
                            n_wavelengths=3, design_apodizer_npix=32, design_pupil_npix=512)
    d = design_apodizer(luvoir_pupil_transmission(512), p, symmetry="xy")
    return p, d


def test_a_design_made_on_a_converged_grid_holds_at_twice_the_sampling(converged_small_design):
    p, d = converged_small_design
    assert d.status == "optimal" and d.apodizer.shape == (32, 32) and d.pupil_npix == 512
    check = verify_design(d.apodizer, p, 512, target_mean=p.design_contrast)
    assert check["passed"], check
    assert check["ratio_2n"] < 1.2


def test_a_design_made_on_a_coarse_grid_fails_its_verification():
    # the failure mode of the old shipped designs, caught by the same check: designed on
    # 64 px (the LP tunes the apodizer to that grid's pixel values), it does not hold at
    # 128 (measured: 3.97e-10 at 64 px, 6.7e-9 at 128)
    p = dataclasses.replace(PARAMS, design_bandwidth_fraction=0.1, bandwidth_fraction=0.1,
                            n_wavelengths=3)
    d = design_apodizer(luvoir_pupil_transmission(64), p, symmetry="xy", cells=32)
    check = verify_design(d.apodizer, p, 64, target_mean=p.design_contrast)
    assert not check["passed"]
    assert check["ratio_2n"] > 5
