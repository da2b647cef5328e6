"""Matrix Fourier transform (Soummer et al. 2007, Opt. Express 15, 15935).

The MFT computes the Fraunhofer field on an arbitrary focal-plane grid (sampling and
extent chosen freely) as two small matrix products, which is what a compact coronagraph
or Zernike-WFS model needs. Convention: the pupil is sampled on ``n`` pixels across a
diameter ``D`` (pixel pitch ``D/n``); focal-plane coordinates are in units of lambda/D.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError

__all__ = ["centered_coords", "mft_matrices", "mft", "imft", "fourier_matrix",
           "SandwichOperator", "to_batch_last", "from_batch_last"]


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


@dataclass(frozen=True)
class SandwichOperator:
    """``M_k X_k M_k^T`` for a stack of 2-D Fourier matrices ``M_k`` (one per wavelength).

    Every propagation of the compact coronagraph is such a "sandwich" (the same 1-D MFT
    on both axes). The stack of planes is held *batch-last*, ``(K, q, q, n)``: each
    product is then one matrix product over the ``n`` planes at once, and each plane is
    transposed once, between the products on its two axes.

    Folding. The MFT between two grids centred on zero (:func:`centered_coords`) with an
    even number of samples each is conjugate-symmetric along both axes,
    ``M[::-1, :] = M[:, ::-1] = conj(M)``: its real part ``R`` (cosines) is even and its
    imaginary part ``I`` (sines) odd. With ``v_e = v[h:] + v[h-1::-1]`` and
    ``v_o = v[h:] - v[h-1::-1]`` (``h = q/2``, ``g = p/2``) and the quadrants
    ``R_+ = R[g:, h:]``, ``I_+ = I[g:, h:]``::

        (M v)[g:]      = R_+ v_e + i I_+ v_o
        (M v)[g-1::-1] = R_+ v_e - i I_+ v_o

    i.e. two real products of a quarter of the size replace one complex product, a
    quarter of the arithmetic: the same numbers to rounding (the folded sums even have
    fewer terms). A stack without that exact symmetry (odd sizes, a shifted grid) uses
    the plain complex products; :attr:`folded` says which.

    Parameters
    ----------
    matrices : (K, p, q) complex array
    """

    matrices: np.ndarray
    folded: bool = field(init=False)
    #: complex dtype -> (matrices, R_+, I_+) in that precision (R_+, I_+ None unfolded)
    _factors: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        m = np.asarray(self.matrices)
        if m.ndim != 3 or not np.iscomplexobj(m):
            raise InputError(f"matrices must be a complex (K, p, q) stack, got {m.dtype} "
                             f"{m.shape}")
        m = np.asarray(m, dtype=np.complex128)
        _, p, q = m.shape
        folded = (p % 2 == 0 and q % 2 == 0 and np.array_equal(m[:, ::-1, :], m.conj())
                  and np.array_equal(m[:, :, ::-1], m.conj()))
        quads = (m.real[:, p // 2:, q // 2:], m.imag[:, p // 2:, q // 2:]) if folded \
            else (None, None)
        factors = {}
        for ct, rt in ((np.complex128, np.float64), (np.complex64, np.float32)):
            factors[np.dtype(ct)] = (m.astype(ct),) + tuple(
                None if a is None else np.ascontiguousarray(a, dtype=rt) for a in quads)
        object.__setattr__(self, "matrices", m)
        object.__setattr__(self, "folded", bool(folded))
        object.__setattr__(self, "_factors", factors)

    @property
    def shape(self) -> tuple:
        """(K, p, q): planes, output and input samples per axis."""
        return self.matrices.shape

    def _one_axis(self, k: int, v: np.ndarray, out: np.ndarray) -> None:
        """``out = M_k @ v`` over the leading axis of ``v`` (q, ...) into ``out`` (p, ...)."""
        q = v.shape[0]
        n = v.size // q
        full, re_q, im_q = self._factors[v.dtype]
        if not self.folded:
            np.dot(full[k], v.reshape(q, n), out=out.reshape(-1, n))
            return
        real = re_q.dtype
        h, g = q // 2, re_q.shape[1]
        top, bottom = v[h:], v[h - 1::-1]
        even = np.dot(re_q[k], (top + bottom).reshape(h, n).view(real)).view(v.dtype)
        odd = np.dot(im_q[k], (top - bottom).reshape(h, n).view(real)).view(v.dtype)
        odd *= 1j
        flat = out.reshape(2 * g, n)
        np.add(even, odd, out=flat[g:])
        np.subtract(even, odd, out=flat[g - 1::-1])

    def swapped(self, x: np.ndarray) -> np.ndarray:
        """``(M_k x_k M_k^T)^T`` for batch-last planes: (K, q, q, n) -> (K, p, p, n).

        The two grid axes of the result are swapped (row index last but one becomes the
        column index): applying a second operator swaps them back, so a chain of an even
        number of products needs no transpose, and a mask applied between two products
        is applied transposed. ``x`` is complex64 (computed in single precision) or
        complex128 (any other type is computed as complex128).
        """
        k_n, p, q = self.shape
        x = np.asarray(x)
        if x.ndim != 4 or x.shape[:3] != (k_n, q, q):
            raise InputError(f"planes must be (K, q, q, n) = ({k_n}, {q}, {q}, n), got "
                             f"{x.shape}")
        dt = np.complex64 if x.dtype == np.complex64 else np.complex128
        x = np.ascontiguousarray(x, dtype=dt)
        out = np.empty((k_n, p, p, x.shape[-1]), dt)
        rows = np.empty((p, q, x.shape[-1]), dt)
        for k in range(k_n):
            self._one_axis(k, x[k], rows)                        # rows transformed
            cols = np.ascontiguousarray(rows.transpose(1, 0, 2))  # (q cols, p rows, n)
            self._one_axis(k, cols, out[k])                      # (p cols, p rows, n)
        return out

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``M_k x[..., k, :, :] M_k^T`` for planes (..., K, q, q) -> (..., K, p, p)."""
        x = np.asarray(x)
        k_n, p, q = self.shape
        if x.ndim < 3 or x.shape[-3:] != (k_n, q, q):
            raise InputError(f"planes must end with (K, q, q) = ({k_n}, {q}, {q}), got "
                             f"{x.shape}")
        return from_batch_last(self.swapped(to_batch_last(x)), x.shape[:-3], swapped=True)


def to_batch_last(x: np.ndarray) -> np.ndarray:
    """Planes (..., K, a, b) -> C-contiguous (K, a, b, n) (n = product of the lead axes)."""
    k_n, a, b = x.shape[-3:]
    return np.ascontiguousarray(np.moveaxis(x.reshape((-1, k_n, a, b)), 0, -1))


def from_batch_last(y: np.ndarray, lead: tuple, swapped: bool = False) -> np.ndarray:
    """Inverse of :func:`to_batch_last` (``swapped``: the grid axes of ``y`` are swapped,
    as :meth:`SandwichOperator.swapped` returns them)."""
    y = np.moveaxis(y, -1, 0)
    if swapped:
        y = y.swapaxes(-1, -2)
    return np.ascontiguousarray(y).reshape(tuple(lead) + y.shape[1:])
