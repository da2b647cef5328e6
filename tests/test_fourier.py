"""Matrix Fourier transform (yieldao._fourier): inverse and Parseval identities."""
import numpy as np

from yieldao._fourier import centered_coords, fourier_matrix, imft, mft, mft_matrices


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
    np.testing.assert_allclose(np.abs(f), pupil.sum() / n ** 2, rtol=1e-12)


def test_fourier_matrix_matches_mft_matrices():
    n, m, extent = 20, 12, 7.0
    a, _ = mft_matrices(n, m, extent)
    b = fourier_matrix(centered_coords(m, extent / m), centered_coords(n, 1.0 / n), 1.0 / n)
    np.testing.assert_allclose(a, b, atol=1e-14)
