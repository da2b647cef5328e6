"""Compact APLC forward model (paper section 2.3): normalisation, Babinet, linearisation."""
import dataclasses

import numpy as np
import pytest

from yieldao.coronagraph.aplc import band_wavelengths_m, dark_hole_mask, fpm_radius_lod, make_aplc
from yieldao.defaults import CoronagraphParams
from yieldao.errors import InputError

from .conftest import disk_pupil


def test_mask_radius_is_3p5_lambda_over_d_at_550nm():
    # 26.5 mas at 550 nm for D = 15 m (paper section 2.3); the default 28.92 mas is the
    # literature's 3.82 lambda/D (CoronagraphParams.fpm_radius_mas)
    paper = dataclasses.replace(CoronagraphParams(), fpm_radius_mas=26.5)
    assert fpm_radius_lod(paper, 15.0) == pytest.approx(3.5, abs=0.01)
    assert fpm_radius_lod(CoronagraphParams(), 15.0) == pytest.approx(3.82, abs=0.005)


def test_band_has_five_wavelengths_over_20_percent():
    wl = band_wavelengths_m(550e-9, 0.2, 5)
    np.testing.assert_allclose(wl[[0, -1]], [495e-9, 605e-9])
    assert wl.size == 5


def test_unocculted_psf_peak_is_one_at_every_wavelength(pupil128):
    # no mask: |E|^2 on a tiny grid around the axis is 1 after normalisation
    model = make_aplc(pupil128, None, image_sampling_px_per_lod=200.0,
                      image_half_width_lod=0.005)
    model = dataclasses.replace(model, fpm_mask=np.zeros_like(model.fpm_mask))
    inten = np.abs(model.unaberrated_field()) ** 2
    np.testing.assert_allclose(inten, 1.0, atol=1e-4)


def test_babinet_mask_removes_the_psf_core(pupil128):
    # with the occulting mask the on-axis intensity drops by orders of magnitude
    model = make_aplc(pupil128, None, image_sampling_px_per_lod=200.0,
                      image_half_width_lod=0.005)
    assert np.abs(model.unaberrated_field()).max() ** 2 < 1e-2


def test_far_field_unchanged_by_a_tiny_mask():
    # Babinet's trick: a mask much smaller than lambda/D leaves the image almost intact
    # (the hole's field is ~ (mask area) x (on-axis amplitude) -> relative change ~ r^2)
    pupil = disk_pupil(64)
    p_small = dataclasses.replace(CoronagraphParams(), fpm_radius_mas=0.02 * 7.563,
                                  lyot_inner_fraction=0.0, lyot_outer_fraction=1.0,
                                  lyot_reference_diameter_m=15.0, fpm_sampling_px_per_lod=200)
    with_mask = make_aplc(pupil, None, p_small, wavelengths_m=[550e-9])
    no_mask = dataclasses.replace(with_mask, fpm_mask=np.zeros_like(with_mask.fpm_mask))
    a, b = with_mask.unaberrated_field(), no_mask.unaberrated_field()
    assert np.abs(a - b).max() < 5e-3


def test_field_sensitivity_equals_symmetric_finite_difference(pupil128, modes128):
    model = make_aplc(pupil128, None)
    de = model.field_sensitivities(modes128[:2])
    h = 1e-11
    fd = (model.propagate_opd(h * modes128[:2]) - model.propagate_opd(-h * modes128[:2])) / (2 * h)
    assert np.abs(fd - de).max() < 1e-6 * np.abs(de).max()


@pytest.mark.parametrize("mode", [0, 3])
def test_quadratic_law_from_1_to_100_pm(pupil128, modes128, mode):
    # paper Fig. 4: the mean dark-hole intensity change scales as amplitude^2. The
    # change is measured with the exact (non-linear) propagation, symmetrised in the
    # sign of the aberration to cancel the term linear in a (zero-mean coefficients).
    model = make_aplc(pupil128, None)
    dh = dark_hole_mask(model.image_lod, 3.5, 12.0)
    i0 = (np.abs(model.unaberrated_field()) ** 2)[:, dh].mean()
    amps = np.array([1e-12, 3e-12, 10e-12, 30e-12, 100e-12])
    z = modes128[mode]
    fields = model.propagate_opd(np.concatenate([amps, -amps])[:, None, None] * z)
    mean_i = (np.abs(fields) ** 2)[..., dh].mean(axis=-1).mean(axis=-1)
    change = 0.5 * (mean_i[:5] + mean_i[5:]) - i0
    ratio = change / amps ** 2
    np.testing.assert_allclose(ratio / ratio[0], 1.0, rtol=0.02)
    # the paper's |dE_i|^2 (intensity of the field difference) is a^2 |dE_i|^2 with the
    # linearised dE_i over the whole range (the symmetric intensity change above also
    # holds Re(E0* d2E), not small for this unapodized test coronagraph)
    de = model.field_sensitivities(z[None])[0]
    e0 = model.unaberrated_field()
    diff = (np.abs(fields[:5] - e0) ** 2)[..., dh].mean(axis=(-1, -2)) / amps ** 2
    np.testing.assert_allclose(diff, (np.abs(de) ** 2)[:, dh].mean(), rtol=0.02)


def test_bad_inputs_raise_input_error(pupil128):
    with pytest.raises(InputError, match="square"):
        make_aplc(np.ones((8, 9)))
    bad = pupil128.copy()
    bad[3, 3] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        make_aplc(bad)
    with pytest.raises(InputError, match="apodizer shape"):
        make_aplc(pupil128, np.ones((64, 64)))
    with pytest.raises(InputError, match="apodizer"):
        make_aplc(pupil128, 2 * np.ones_like(pupil128))
    model = make_aplc(pupil128, None)
    with pytest.raises(InputError, match="pupil shape"):
        model.propagate_opd(np.zeros((3, 64, 64)))
    with pytest.raises(InputError, match="non-finite"):
        model.field_sensitivities(np.full((1, 128, 128), np.inf))
    with pytest.raises(InputError, match="modes"):
        model.field_sensitivities(np.zeros((128, 128)))


def test_propagation_equals_the_matrix_products_written_out(pupil128):
    # the model's folded batch-last products (SandwichOperator) against the propagation
    # written out with einsum: Babinet mask plane, Lyot stop, science plane
    model = make_aplc(pupil128, None, CoronagraphParams())
    assert all(op.folded for op in model.operators)      # every grid centred and even
    rng = np.random.default_rng(4)
    opd = rng.standard_normal((2,) + pupil128.shape) * 1e-9
    k = 2 * np.pi / model.wavelengths_m
    field = model.entrance * np.exp(1j * k[:, None, None] * opd[:, None])
    hole = np.einsum("kma,skab,knb->skmn", model.a_fpm, field, model.a_fpm,
                     optimize=True) * model.fpm_mask
    lyot = (field - np.einsum("kam,skmn,kbn->skab", model.b_fpm, hole, model.b_fpm,
                                   optimize=True)) * model.lyot
    image = np.einsum("kua,skab,kvb->skuv", model.a_img, lyot, model.a_img, optimize=True)
    image /= model.peak_amplitude[:, None, None]
    # folded BLAS products against einsum's: sums of ~128 terms in another order, the
    # mask plane's subtraction cancelling most of the field (measured 9e-15 of the peak
    # on this machine's BLAS, 11x below the former 1e-13); house floor 1e-10 of the peak
    np.testing.assert_allclose(model.lyot_plane(field), lyot, rtol=0,
                               atol=1e-10 * np.abs(lyot).max())
    np.testing.assert_allclose(model.propagate_opd(opd), image, rtol=0,
                               atol=1e-10 * np.abs(image).max())
