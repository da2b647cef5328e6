"""Wavefront stage: OPD time series -> PCA modes -> one-sided modal PSDs (paper section 2).

Typical use::

    from yieldao.wavefront import generate_series, pca_decompose, modal_psd, modes_table
    series = generate_series("B", seed=0)        # 8000 x 128 x 128, 400 Hz, 9.9 pm RMS
    basis = pca_decompose(series, n_modes=50)    # orthonormal modes, coefficients in m
    psd = modal_psd(basis)                       # one-sided, integrates to the variances
    modes_table(basis, psd, 10)                  # Table-1 style DataFrame
"""
from __future__ import annotations

import dataclasses
from pathlib import Path


from ..defaults import Config
from ..errors import InputError, check_in_range, check_positive
from .io import read_modes_fits, read_psd_csv, write_modes_fits, write_psd_csv
from .pca import pca_decompose
from .products import ModalBasis, ModalPSD, OPDSeries, Pupil
from .psd import (band_variance_fraction, find_vibration_peaks, fit_psd_slope, modal_psd,
                  psd_of_series)
from .pupil import make_luvoir_a_pupil, make_pupil
from .series import highpass_opd, load_opd_series, write_opd_fits
from .synthetic import generate_random_segment_series, generate_series, series_spec
from .table import modes_table

__all__ = ["Pupil", "OPDSeries", "ModalBasis", "ModalPSD", "make_luvoir_a_pupil",
           "generate_series", "generate_random_segment_series", "series_spec",
           "load_opd_series", "write_opd_fits", "highpass_opd", "pca_decompose",
           "modal_psd", "psd_of_series", "fit_psd_slope", "find_vibration_peaks",
           "band_variance_fraction", "modes_table", "write_modes_fits", "read_modes_fits",
           "write_psd_csv", "read_psd_csv", "get_series", "series_modes", "scale_modes"]


def get_series(name_or_path: str, config: Config = Config(), *, seed: int = 0,
               sample_rate_hz: float | None = None, highpass_hz: float | None = None,
               rms_scale: float = 1.0) -> OPDSeries:
    """A synthetic series by name ("A", "B", "C", "random") or a file loaded by path.

    Synthetic series use ``config.series`` (frames, rate, pixels; the high-pass default
    of the case unless ``highpass_hz`` is given) on the pupil of ``config.telescope``. Files keep their data unless
    ``highpass_hz`` is given; their frame rate is ``sample_rate_hz``, else
    ``config.series.file_frame_rate_hz``, else the file's (a given rate that differs from
    the file's own is an error unless ``config.series.file_frame_rate_override``), and
    their time axis ``config.series.file_time_axis``.
    """
    if highpass_hz is not None:
        check_in_range("highpass_hz", highpass_hz, 0.0, None)
    if name_or_path in ("A", "B", "C", "random"):
        p = config.series
        if highpass_hz is not None and highpass_hz >= p.sample_rate_hz / 2:
            raise InputError(f"highpass_hz = {highpass_hz:g} Hz must be below the Nyquist "
                             f"frequency {p.sample_rate_hz / 2:g} Hz of the "
                             f"{p.sample_rate_hz:g}-Hz series")
        hp = highpass_hz
        if hp is None and name_or_path != "random":
            hp = p.highpass_hz
        return generate_series(name_or_path, seed=seed, n_frames=p.n_frames,
                               sample_rate_hz=p.sample_rate_hz, n_pixels=p.n_pixels,
                               highpass_hz=hp, highpass_order=p.highpass_order,
                               rms_scale=rms_scale,
                               pupil=make_pupil(p.n_pixels, config.telescope))
    path = Path(name_or_path)
    if not path.exists():
        raise InputError(f"series {name_or_path!r} is neither A, B, C, random nor an "
                         "existing file")
    rate = config.series.file_frame_rate_hz if sample_rate_hz is None else sample_rate_hz
    return load_opd_series(path, sample_rate_hz=rate, highpass_hz=highpass_hz or 0.0,
                           override_file_rate=config.series.file_frame_rate_override,
                           time_axis=config.series.file_time_axis,
                           highpass_order=config.series.highpass_order)


def series_modes(name_or_path: str, config: Config = Config(), *, seed: int = 0,
                 n_modes: int | None = None, rms_scale: float = 1.0,
                 series: OPDSeries | None = None) -> tuple[ModalBasis, ModalPSD]:
    """PCA basis and one-sided modal PSDs of a series (paper section 2.1-2.2).

    ``n_modes`` defaults to ``config.series.pca_modes(name_or_path)``; ``series``: that
    series, when the caller has it already (:func:`get_series` of the same arguments,
    unscaled), decomposed instead of being generated or read again. ``rms_scale`` = k
    scales the series (synthetic or a file) by :func:`scale_modes` of its decomposition:
    the PCA of k X is the PCA of X with k x the coefficients. Pure: the pipeline keeps
    the unscaled result between runs (:func:`yieldao.pipeline.store.cached_series_modes`).
    """
    n_modes = n_modes or config.series.pca_modes(name_or_path)
    if series is None:
        series = get_series(name_or_path, config, seed=seed)
    basis = pca_decompose(series, n_modes=min(n_modes, series.n_frames))
    del series
    return scale_modes(basis, modal_psd(basis), rms_scale)


def scale_modes(basis: ModalBasis, psd: ModalPSD, rms_scale: float
                ) -> tuple[ModalBasis, ModalPSD]:
    """(basis, psd) of the series scaled by k = ``rms_scale``: X -> k X leaves the PCA
    modes and variance fractions unchanged and multiplies the coefficients and singular
    values by k, the total variance and the PSDs by k^2 (exact; a rescaled series'
    own PCA differs from it by rounding only, tested). ``rms_scale = 1`` returns the
    inputs."""
    k = check_positive("rms_scale", rms_scale)
    if k == 1.0:
        return basis, psd
    return (dataclasses.replace(basis, coefficients_m=basis.coefficients_m * k,
                                singular_values=basis.singular_values * k,
                                total_variance_m2=basis.total_variance_m2 * k * k),
            dataclasses.replace(psd, psd_m2_per_hz=psd.psd_m2_per_hz * (k * k)))
