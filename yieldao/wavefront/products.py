"""Products of the wavefront stage (frozen dataclasses; SI units, units in field names)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._jit import array, compiled
from ..errors import InputError, check_finite, check_positive, check_shape

__all__ = ["Pupil", "OPDSeries", "ModalBasis", "ModalPSD"]


@dataclass(frozen=True)
class Pupil:
    """A segmented pupil sampled on an N x N grid.

    Attributes
    ----------
    transmission : (N, N) float64
        Amplitude transmission in [0, 1] (anti-aliased: grey at segment and gap edges).
    segment_index : (N, N) int16
        Index of the segment each pixel belongs to, -1 outside the pupil.
    segment_centers_m : (n_segments, 2) float64
        (x, y) of each segment centre [m]; row k is segment k.
    pixel_scale_m : float
        Pixel pitch [m]; the array spans ``N * pixel_scale_m`` = the circumscribed diameter
        (every pupil a model uses; a padded pupil file's own raster,
        :func:`~yieldao.wavefront.pupil.read_pupil_fits`, is wider).
    segment_circumradius_m : float
        Centre-to-vertex distance of a segment [m] (normalises segment tip/tilt).
    name : str
    """

    transmission: np.ndarray
    segment_index: np.ndarray
    segment_centers_m: np.ndarray
    pixel_scale_m: float
    segment_circumradius_m: float
    name: str = "pupil"

    def __post_init__(self):
        t = check_shape("pupil transmission", check_finite("pupil transmission",
                                                           self.transmission), ndim=2)
        if t.shape[0] != t.shape[1]:
            raise InputError(f"pupil transmission must be square, got {t.shape}")
        check_shape("segment_index", self.segment_index, shape=t.shape)
        check_positive("pixel_scale_m", self.pixel_scale_m)

    @property
    def n_pixels(self) -> int:
        return self.transmission.shape[0]

    @property
    def n_segments(self) -> int:
        return len(self.segment_centers_m)

    @property
    def diameter_m(self) -> float:
        """Width of the array [m] (the circumscribed diameter, but for a padded file's own
        raster)."""
        return self.n_pixels * self.pixel_scale_m

    @property
    def mask(self) -> np.ndarray:
        """Pixels that receive light (where OPD is defined)."""
        return self.transmission > 0

    def coordinates_m(self):
        """(x, y) pixel-centre coordinates [m], each (N, N); x along columns, y along rows."""
        c = (np.arange(self.n_pixels) - (self.n_pixels - 1) / 2.0) * self.pixel_scale_m
        return np.meshgrid(c, c)

    def segment_areas_m2(self) -> np.ndarray:
        """Illuminated area of each segment [m^2] (sum of transmission over its pixels)."""
        idx = self.segment_index.ravel()
        ok = idx >= 0
        return np.bincount(idx[ok], weights=self.transmission.ravel()[ok],
                           minlength=self.n_segments) * self.pixel_scale_m ** 2


@compiled(signature=(array(np.float32, 2), array(np.bool_, 1)))
def _scan_cube(frames, inside):
    """One pass over an OPD cube (n_frames, n_pixels) with its pupil ``inside``
    (n_pixels,) bool: the number of frames with a non-finite value inside the pupil, the
    first of them (-1 if none), and whether any value outside the pupil is non-zero
    (NaN included). The validation of :class:`OPDSeries` (the same answers as numpy's
    ``isfinite`` and ``!= 0`` over masked copies, 10x faster: no copies)."""
    n_bad = 0
    first = -1
    outside_nonzero = False
    for i in range(frames.shape[0]):
        bad = False
        for j in range(frames.shape[1]):
            v = frames[i, j]
            if inside[j]:
                if not np.isfinite(v):
                    bad = True
            elif v != 0:
                outside_nonzero = True
        if bad:
            if n_bad == 0:
                first = i
            n_bad += 1
    return n_bad, first, outside_nonzero


#: Compiled kernels of this module (for :func:`yieldao._jit.precompile`).
KERNELS = (_scan_cube,)


@dataclass(frozen=True)
class OPDSeries:
    """A time series of optical-path-difference maps.

    Attributes
    ----------
    opd_m : (n_frames, N, N) float32
        OPD [m], time axis first; values outside ``mask`` are ignored (stored as 0).
    mask : (N, N) bool
        Pixels where the OPD is defined (the pupil).
    sample_interval_s : float
        Time between frames [s].
    name : str
    metadata : dict
        Free-form provenance (generator parameters, source file, ...).
    """

    opd_m: np.ndarray
    mask: np.ndarray
    sample_interval_s: float
    name: str = "series"
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        opd = np.asarray(self.opd_m)
        if opd.ndim != 3:
            raise InputError(f"opd_m must be a 3-D cube (n_frames, N, N), got {opd.ndim}-D "
                             f"with shape {opd.shape}")
        mask = np.asarray(self.mask)
        if mask.shape != opd.shape[1:]:
            raise InputError(f"mask shape {mask.shape} does not match the frame shape "
                             f"{opd.shape[1:]}")
        if mask.dtype != bool:
            mask = mask.astype(bool)
        if not mask.any():
            raise InputError("mask selects no pixel")
        dt = self.sample_interval_s
        if not np.isfinite(dt) or dt <= 0:
            raise InputError(f"sample_interval_s = {dt!r} must be finite and > 0 "
                             "(the sample rate must be positive)")
        opd = np.ascontiguousarray(opd, dtype=np.float32)   # no copy if it is already
        n_bad, first_bad, outside_nonzero = _scan_cube(opd.reshape(opd.shape[0], -1),
                                                       mask.ravel())
        if n_bad:
            raise InputError(f"opd_m has non-finite (NaN/inf) values inside the pupil in "
                             f"{n_bad} frame(s), first frame {first_bad}")
        if outside_nonzero:  # values outside the pupil are meaningless: store zeros
            opd = np.where(mask, opd, np.float32(0))
        object.__setattr__(self, "opd_m", opd)
        object.__setattr__(self, "mask", mask)

    @property
    def n_frames(self) -> int:
        return self.opd_m.shape[0]

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.sample_interval_s

    @property
    def duration_s(self) -> float:
        return self.n_frames * self.sample_interval_s

    def pupil_values(self) -> np.ndarray:
        """(n_frames, n_pupil_pixels) float32 copy of the OPD inside the mask."""
        # np.take of the flattened cube's columns: 3x faster than fancy indexing
        # ``[:, cols]`` and 3x faster than a boolean mask (0.7 s against 2.2 s for 8000
        # frames of 128 x 128, numpy 2.4); the same values
        return np.take(self.opd_m.reshape(self.n_frames, -1),
                       np.flatnonzero(self.mask.ravel()), axis=1)

    def rms_m(self) -> float:
        """Total RMS OPD [m]: sqrt of the time-averaged spatial variance about the temporal
        mean (paper appendix, eq. 16 (``temporal_spatial_variance``))."""
        n_pix = int(self.mask.sum())
        mean = np.zeros(n_pix)
        total = 0.0
        for i0 in range(0, self.n_frames, 512):  # chunked: float64 sums, small memory
            block = self.opd_m[i0:i0 + 512][:, self.mask].astype(np.float64)
            mean += block.sum(axis=0)
            total += float(np.sum(block ** 2))
        mean /= self.n_frames
        var = total / (self.n_frames * n_pix) - float(np.mean(mean ** 2))
        return float(np.sqrt(max(var, 0.0)))


@dataclass(frozen=True)
class ModalBasis:
    """PCA decomposition of an OPD series (paper section 2.2, X = U S V^T).

    Modes are orthonormal in the paper's normalisation (appendix eq. 12, ``orthonormalbasis``):
    the mean over the pupil of Z_i Z_j is delta_ij, so the coefficients are in metres RMS
    and the total variance is the sum of the coefficient variances.

    Attributes
    ----------
    modes : (n_modes, N, N) float64
        Spatial modes Z_i (dimensionless, zero outside ``mask``), by decreasing variance.
    coefficients_m : (n_modes, n_frames) float64
        a_i(t) [m]; zero temporal mean.
    singular_values : (n_modes,) float64
        Singular values of the centred data matrix (pupil pixels x frames).
    variance_fraction : (n_modes,) float64
        Fraction of the series' total OPD variance carried by each mode.
    mask : (N, N) bool
    sample_interval_s : float
    total_variance_m2 : float
        Time-averaged spatial variance of the whole series [m^2].
    name : str
    """

    modes: np.ndarray
    coefficients_m: np.ndarray
    singular_values: np.ndarray
    variance_fraction: np.ndarray
    mask: np.ndarray
    sample_interval_s: float
    total_variance_m2: float
    name: str = "series"

    @property
    def n_modes(self) -> int:
        return self.modes.shape[0]

    @property
    def rms_m(self) -> np.ndarray:
        """Temporal RMS of each modal coefficient [m]."""
        return np.sqrt(np.mean(self.coefficients_m ** 2, axis=1))

    def truncate(self, n_modes: int) -> "ModalBasis":
        """The first ``n_modes`` modes."""
        return ModalBasis(self.modes[:n_modes], self.coefficients_m[:n_modes],
                          self.singular_values[:n_modes], self.variance_fraction[:n_modes],
                          self.mask, self.sample_interval_s, self.total_variance_m2,
                          self.name)


@dataclass(frozen=True)
class ModalPSD:
    """One-sided temporal PSDs of modal coefficients; each row integrates to that mode's variance.

    Attributes
    ----------
    freq_hz : (n_freq,) float64
        Frequencies from 0 to the Nyquist frequency of the data [Hz].
    psd_m2_per_hz : (n_modes, n_freq) float64
        One-sided PSD [m^2/Hz]: the integral over [0, f_Nyquist] is the variance.
    sample_rate_hz : float
        Sample rate of the data the PSDs were estimated from (Nyquist = rate / 2).
    name : str
    method : str
        Estimator description (e.g. "welch hann nperseg=2000").
    """

    freq_hz: np.ndarray
    psd_m2_per_hz: np.ndarray
    sample_rate_hz: float
    name: str = "series"
    method: str = ""

    def __post_init__(self):
        f = check_shape("freq_hz", check_finite("freq_hz", self.freq_hz), ndim=1)
        p = check_finite("psd_m2_per_hz", self.psd_m2_per_hz)
        if p.ndim == 1:
            p = p[None, :]
            object.__setattr__(self, "psd_m2_per_hz", p)
        check_shape("psd_m2_per_hz", p, shape=(None, f.size))
        if np.any(np.diff(f) <= 0):
            raise InputError("freq_hz must be strictly increasing")
        if np.any(p < 0):
            raise InputError("psd_m2_per_hz must be non-negative")
        check_positive("sample_rate_hz", self.sample_rate_hz)

    @property
    def n_modes(self) -> int:
        return self.psd_m2_per_hz.shape[0]

    def variance_m2(self) -> np.ndarray:
        """Variance of each mode [m^2]: trapezoidal integral of the one-sided PSD."""
        return np.trapezoid(self.psd_m2_per_hz, self.freq_hz, axis=-1)

    def truncate(self, n_modes: int) -> "ModalPSD":
        return ModalPSD(self.freq_hz, self.psd_m2_per_hz[:n_modes], self.sample_rate_hz,
                        self.name, self.method)
