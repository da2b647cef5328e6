"""Principal component analysis of an OPD series (paper section 2.2 and appendix A).

The data matrix X has one row per frame and one column per pupil pixel, centred in time
(the static part is left to the initial focal-plane wavefront control, section 3.1). With
X = U S V^T, the principal components are the rows of V^T (the paper's P = V^T), sorted by
decreasing singular value. We rescale them to the paper's orthonormal convention (appendix
eq. 12 (``orthonormalbasis``)): Z_i = sqrt(n_pix) V_i, so that the mean over the pupil of
Z_i Z_j is delta_ij and the coefficients a_i(t) = U_i S_i / sqrt(n_pix) are in metres RMS;
then the time-averaged spatial variance equals the sum of the coefficient variances (eq.
16 (``temporal_spatial_variance``)).

Sign convention (deterministic results): each mode's pixel of largest |Z| is positive.

Methods
-------
"randomized" (default): the randomized range finder of Halko, Martinsson & Tropp (2011,
SIAM Rev. 53, 217) with power iterations, on float32 data: a few passes of X @ (n_pix x l)
products, never a frames x pixels float64 array; the leading ``n_modes`` singular triplets
are exact to rounding for the fast-decaying spectra of series A/B/C and tested against the
full SVD. "full": ``numpy.linalg.svd`` (small series only).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError, check_choice, check_integer
from .products import ModalBasis, OPDSeries

__all__ = ["pca_decompose", "isotropic_mode_fractions", "implied_sample_count"]


def _fix_signs(vt: np.ndarray, u: np.ndarray):
    idx = np.argmax(np.abs(vt), axis=1)
    signs = np.sign(vt[np.arange(vt.shape[0]), idx])
    signs[signs == 0] = 1
    return vt * signs[:, None], u * signs[None, :]


def _randomized_svd(x: np.ndarray, n_modes: int, oversample: int, n_iter: int, seed: int):
    """Leading singular triplets of a float32 matrix x (n_frames, n_pix), centred already.

    The products are ``np.dot``, not ``@``: numpy 2.4's matmul takes 2.5x longer on these
    (8000 x 11000) @ (11000 x 70) float32 shapes (1.0 s against 0.4 s, one BLAS thread)
    for the same sgemm result, bit for bit."""
    rng = np.random.default_rng(seed)
    l = min(n_modes + oversample, min(x.shape))
    omega = rng.standard_normal((x.shape[1], l)).astype(np.float32)
    q, _ = np.linalg.qr(np.dot(x, omega).astype(np.float64))
    for _ in range(n_iter):
        z, _ = np.linalg.qr(np.dot(x.T, q.astype(np.float32)).astype(np.float64))
        q, _ = np.linalg.qr(np.dot(x, z.astype(np.float32)).astype(np.float64))
    b = np.dot(q.T.astype(np.float32), x).astype(np.float64)      # (l, n_pix)
    ub, s, vt = np.linalg.svd(b, full_matrices=False)
    return (q @ ub)[:, :n_modes], s[:n_modes], vt[:n_modes]


def pca_decompose(series: OPDSeries, n_modes: int = 50, *, method: str = "randomized",
                  oversample: int = 20, n_iter: int = 4, seed: int = 0) -> ModalBasis:
    """PCA modes of an OPD series, by decreasing variance.

    Parameters
    ----------
    series : OPDSeries
    n_modes : int
        Number of modes kept; must not exceed the number of frames or pupil pixels.
    method : {"randomized", "full"}
    oversample, n_iter : int
        Extra random vectors and power iterations of the randomized method.
    seed : int
        Seed of the random test matrix (results do not depend on it beyond rounding).

    Returns
    -------
    ModalBasis
    """
    check_choice("method", method, ("randomized", "full"))
    n_pix = int(series.mask.sum())
    n_modes = check_integer("n_modes", n_modes, 1)
    if n_modes > series.n_frames:
        raise InputError(f"n_modes = {n_modes} exceeds the number of frames "
                         f"({series.n_frames}): fewer frames than modes")
    if n_modes > n_pix:
        raise InputError(f"n_modes = {n_modes} exceeds the number of pupil pixels ({n_pix})")
    x = series.pupil_values()                     # float32 copy (n_frames, n_pix)
    x -= x.mean(axis=0, dtype=np.float64).astype(np.float32)
    total_ss = float(np.einsum("ij,ij->", x, x, dtype=np.float64))
    if total_ss == 0:
        raise InputError("the OPD series is constant in time: nothing to decompose")
    if method == "full":
        u, s, vt = np.linalg.svd(x.astype(np.float64), full_matrices=False)
        u, s, vt = u[:, :n_modes], s[:n_modes], vt[:n_modes]
    else:
        u, s, vt = _randomized_svd(x, n_modes, check_integer("oversample", oversample, 0),
                                   check_integer("n_iter", n_iter, 0), seed)
    vt, u = _fix_signs(vt, u)
    modes = np.zeros((n_modes,) + series.mask.shape)
    modes[:, series.mask] = vt * np.sqrt(n_pix)
    coeffs = (u * s[None, :]).T / np.sqrt(n_pix)
    return ModalBasis(modes=modes, coefficients_m=coeffs, singular_values=s,
                      variance_fraction=s ** 2 / total_ss, mask=series.mask.copy(),
                      sample_interval_s=series.sample_interval_s,
                      total_variance_m2=total_ss / (series.n_frames * n_pix),
                      name=series.name)


def isotropic_mode_fractions(n_samples, weights, n_modes=(10, 40), draws: int = 20,
                             seed: int = 0) -> np.ndarray:
    """Mean fraction of the variance in the first PCA modes of ``n_samples`` independent
    white samples of an isotropic process (paper section 4.4: independent segment
    pistons of equal variance, each segment ``weights`` pixels).

    The population covariance gives every one of the ``weights.size`` modes the same
    share (10 of 120 segments: 8.3 %); a finite sample spreads the sample eigenvalues
    (Marchenko-Pastur), so the first modes hold more, the fewer the samples. The
    fractions therefore measure the series' effective number of independent samples,
    not the PCA (``studies/random_segment_modes.py``).

    Parameters
    ----------
    n_samples : sequence of int (>= 2)
    weights : (n_dof,) pixel count of each degree of freedom (> 0)
    n_modes : modes whose cumulative fraction is returned
    draws, seed : Monte-Carlo draws per sample size and their seed

    Returns
    -------
    (n_sizes, len(n_modes)) mean cumulative variance fractions
    """
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.size < max(n_modes) or np.any(w <= 0):
        raise InputError(f"weights must be {max(n_modes)} or more positive pixel counts")
    draws = check_integer("draws", draws, 1, 10_000)
    scale = np.sqrt(w / w.sum())
    out = []
    for n in n_samples:
        n = check_integer("n_samples", n, 2, 10 ** 6)
        rng = np.random.default_rng([seed, n])
        acc = np.zeros(len(n_modes))
        for _ in range(draws):
            x = rng.standard_normal((n, w.size))
            x -= x.mean(axis=0)                      # PCA about the temporal mean
            ev = np.linalg.svd(x * scale, compute_uv=False) ** 2
            cum = np.cumsum(ev) / ev.sum()
            acc += [cum[min(m, cum.size) - 1] for m in n_modes]
        out.append(acc / draws)
    return np.asarray(out)


def implied_sample_count(fraction, n_samples, fractions) -> float:
    """Sample count at which a decreasing curve ``fractions(n_samples)`` (of
    :func:`isotropic_mode_fractions`) equals ``fraction``, interpolated in log n; NaN
    outside the curve's range."""
    n = np.asarray(n_samples, dtype=float)
    f = np.asarray(fractions, dtype=float)
    if not (f.min() <= fraction <= f.max()):
        return float("nan")
    order = np.argsort(f)
    return float(np.exp(np.interp(fraction, f[order], np.log(n[order]))))
