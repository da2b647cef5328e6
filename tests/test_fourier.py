"""Matrix Fourier transform (yieldao._fourier): inverse and Parseval identities."""
import numpy as np
import pytest

from yieldao._fourier import (SandwichOperator, centered_coords, fourier_matrix,
                              from_batch_last, imft, mft, mft_matrices, to_batch_last)


def _field(n, seed=1):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))


def test_imft_inverts_mft_on_a_critically_sampled_grid():
    # extent n lambda/D with n samples: the MFT is then a (scaled) unitary DFT
    n = 32
    e = _field(n)
    back = imft(mft(e, n, float(n)), n, float(n))
    np.testing.assert_allclose(back, e, atol=1e-10)


def test_parseval_holds_for_oversampled_focal_grid():
    # sum |E_focal|^2 du^2 = sum |E_pupil|^2 dx^2 (dx = 1/n) when the focal grid spans
    # n lambda/D, whatever the sampling (here 2 px per lambda/D)
    n = 24
    e = _field(n, 2)
    f = mft(e, 2 * n, float(n))
    du = n / (2 * n)
    np.testing.assert_allclose(np.sum(np.abs(f) ** 2) * du ** 2,
                               np.sum(np.abs(e) ** 2) / n ** 2, rtol=1e-10)


def test_clear_pupil_on_axis_amplitude_is_the_area_fraction():
    n = 16
    pupil = np.zeros((n, n))
    pupil[4:12, 4:12] = 1.0
    f = mft(pupil, 2, 1e-9)              # two samples at +-2.5e-10 lambda/D ~ on axis
    # BLAS sums of 16 terms, twice, against the area: a few eps; house floor 1e-10
    np.testing.assert_allclose(np.abs(f), pupil.sum() / n ** 2, rtol=1e-10)


def test_fourier_matrix_matches_mft_matrices():
    n, m, extent = 20, 12, 7.0
    a, _ = mft_matrices(n, m, extent)
    b = fourier_matrix(centered_coords(m, extent / m), centered_coords(n, 1.0 / n), 1.0 / n)
    # the same exponentials scaled by / n and by * (1 / n): one rounding; house floor
    np.testing.assert_allclose(a, b, rtol=1e-10)


# ----------------------------------------------------------------- SandwichOperator
def _stack(p, q, shift=0.0):
    """MFT stack between centred grids (conjugate-symmetric unless ``shift``)."""
    x = centered_coords(q, 1.0 / q)
    return np.stack([fourier_matrix((centered_coords(p, 0.5) + shift) * r, x, 1.0 / q)
                     for r in (0.9, 1.0, 1.1)])


def _planes(shape, dtype, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)).astype(dtype)


@pytest.mark.parametrize("p, q, shift, folded", [(10, 16, 0.0, True), (16, 10, 0.0, True),
                                                 (10, 16, 0.3, False), (9, 16, 0.0, False)])
def test_sandwich_operator_is_m_x_m_transpose(p, q, shift, folded):
    # the folded products (quarter of the arithmetic) against the direct einsum
    m = _stack(p, q, shift)
    op = SandwichOperator(m)
    assert op.folded is folded
    x = _planes((2, 4, 3, q, q), complex)
    want = np.einsum("kpa,...kab,kqb->...kpq", m, x, m)
    # other sums of 16 x 16 complex terms (measured 9e-16 of the largest entry on this
    # machine's BLAS); house floor 1e-10 of it (entries cancel: not relative)
    np.testing.assert_allclose(op(x), want, rtol=0, atol=1e-10 * np.abs(want).max())
    # single precision: the same to float32 rounding
    got = op(x.astype(np.complex64))
    assert got.dtype == np.complex64
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-6 * np.abs(want).max())


def test_sandwich_operator_batch_last_output_has_swapped_axes():
    m = _stack(10, 16)
    op = SandwichOperator(m)
    x = _planes((5, 3, 16, 16), complex, 1)
    y = op.swapped(to_batch_last(x))                      # (3, 10, 10, 5), axes swapped
    assert y.shape == (3, 10, 10, 5)
    np.testing.assert_allclose(np.moveaxis(y, -1, 0).swapaxes(-1, -2), op(x), rtol=1e-14)
    np.testing.assert_array_equal(from_batch_last(to_batch_last(x), (5,)), x)
    # two products swap the axes back: M2 (M1 x M1^T) M2^T without a transpose
    back = SandwichOperator(_stack(16, 10))
    # the second product's axes taken in the other order: other sums (measured 1.2e-14
    # relative on a small entry, 2.5e-16 of the largest); house floor 1e-10 of the largest
    want = back(op(x))
    np.testing.assert_allclose(from_batch_last(back.swapped(y), (5,)), want, rtol=0,
                               atol=1e-10 * np.abs(want).max())


def test_sandwich_operator_rejects_bad_shapes():
    op = SandwichOperator(_stack(10, 16))
    with pytest.raises(ValueError, match="planes"):
        op(np.zeros((3, 10, 10), complex))
    with pytest.raises(ValueError, match="planes"):
        op.swapped(np.zeros((3, 16, 16), complex))
    with pytest.raises(ValueError, match="complex"):
        SandwichOperator(np.ones((3, 4, 4)))
