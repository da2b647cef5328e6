"""Matrix Fourier transform (Soummer et al. 2007, Opt. Express 15, 15935).

The MFT computes the Fraunhofer field on an arbitrary focal-plane grid (sampling and
extent chosen freely) as two small matrix products, which is what a compact coronagraph
or Zernike-WFS model needs. Convention: the pupil is sampled on ``n`` pixels across a
diameter ``D`` (pixel pitch ``D/n``); focal-plane coordinates are in units of lambda/D.
"""
from __future__ import annotations

import numpy as np

__all__ = ["centered_coords", "mft_matrices", "mft", "imft", "fourier_matrix"]


def centered_coords(n: int, pitch: float = 1.0) -> np.ndarray:
    """Pixel-centre coordinates of an ``n``-sample axis centred on zero (no pixel at 0 for even n)."""
    return (np.arange(n) - (n - 1) / 2.0) * pitch


def mft_matrices(n_pupil: int, n_focal: int, focal_extent_lod: float,
                 pupil_fraction: float = 1.0):
    """Return (Ay, Ax) with E_focal = Ay @ E_pupil @ Ax.T.

    Parameters
    ----------
    n_pupil : int
        Pupil samples across the reference diameter D.
    n_focal : int
        Focal-plane samples across ``focal_extent_lod``.
    focal_extent_lod : float
        Full width of the focal-plane grid in lambda/D.
    pupil_fraction : float
        Width of the pupil array in units of D (1 when the array spans D exactly).

    Notes
    -----
    The field is normalised so that a clear pupil of unit transmission gives an on-axis
    amplitude equal to the pupil's area fraction (sum of the pupil / n_pupil^2 x 1):
    intensities normalised by the unocculted peak are then ratios of two MFTs.
    """
    x = centered_coords(n_pupil, pupil_fraction / n_pupil)          # in units of D
    u = centered_coords(n_focal, focal_extent_lod / n_focal)        # in lambda/D
    a = np.exp(-2j * np.pi * np.outer(u, x)) / n_pupil * pupil_fraction
    return a, a


def mft(field: np.ndarray, n_focal: int, focal_extent_lod: float,
        pupil_fraction: float = 1.0) -> np.ndarray:
    """Pupil (..., n, n) -> focal plane (..., n_focal, n_focal) by matrix Fourier transform."""
    n = field.shape[-1]
    ay, ax = mft_matrices(n, n_focal, focal_extent_lod, pupil_fraction)
    return ay @ field @ ax.T


def imft(field: np.ndarray, n_pupil: int, focal_extent_lod: float,
         pupil_fraction: float = 1.0) -> np.ndarray:
    """Inverse of :func:`mft`: focal plane (..., m, m) -> pupil (..., n_pupil, n_pupil).

    With this normalisation ``imft(mft(E))`` reproduces ``E`` band-limited to the focal
    grid; for Babinet's trick the focal field is multiplied by the mask first.
    """
    m = field.shape[-1]
    ay, ax = mft_matrices(n_pupil, m, focal_extent_lod, pupil_fraction)
    scale = (focal_extent_lod / m) ** 2 * n_pupil ** 2 / pupil_fraction ** 2
    return scale * (ay.conj().T @ field @ ax.conj())


def fourier_matrix(u_lod: np.ndarray, x_d: np.ndarray, dx_d: float) -> np.ndarray:
    """Matrix of the 1-D Fourier integral between arbitrary sample positions.

    ``F @ f`` approximates ``integral f(x) exp(-2 pi i u x) dx`` by the midpoint sum
    ``sum_j f(x_j) exp(-2 pi i u x_j) dx``: ``u_lod`` are focal coordinates in lambda/D
    at the wavelength considered, ``x_d`` pupil coordinates in units of D and ``dx_d``
    their pitch. With ``dx_d = 1/n`` and ``x_d = centered_coords(n, 1/n)`` this is the
    matrix of :func:`mft_matrices`; the inverse transform is ``F.conj().T * du`` applied
    to focal samples of pitch ``du``.
    """
    return np.exp(-2j * np.pi * np.outer(np.asarray(u_lod, float),
                                         np.asarray(x_d, float))) * dx_d
