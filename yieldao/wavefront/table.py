"""Table-1 style summary of a modal decomposition (paper Table 1, ``table:modeParams``)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..defaults import PM
from .products import ModalBasis, ModalPSD
from .psd import find_vibration_peaks, fit_psd_slope

__all__ = ["modes_table"]


def modes_table(basis: ModalBasis, psd: ModalPSD, n_modes: int | None = None,
                slope_band_hz=(2.0, 100.0)) -> pd.DataFrame:
    """One row per mode: RMS OPD [pm], % of the total variance, cumulative %, PSD slope,
    and the main vibration peaks ("16.6 Hz (34%)" = a line holding 34 % of that mode's
    variance).
    """
    n = basis.n_modes if n_modes is None else min(n_modes, basis.n_modes, psd.n_modes)
    pct = 100 * basis.variance_fraction[:n]
    slopes = fit_psd_slope(psd.freq_hz, psd.psd_m2_per_hz[:n], slope_band_hz)
    peaks = [find_vibration_peaks(psd.freq_hz, psd.psd_m2_per_hz[i]) for i in range(n)]
    return pd.DataFrame({
        "mode": np.arange(1, n + 1),
        "opd_rms_pm": basis.rms_m[:n] / PM,
        "var_pct": pct,
        "cum_var_pct": np.cumsum(pct),
        "psd_slope": slopes,
        "main_peaks": ["; ".join(f"{f:.1f} Hz ({100 * x:.0f}%)" for f, x in pk) for pk in peaks],
        "peak1_hz": [pk[0][0] if pk else np.nan for pk in peaks],
        "peak1_mode_var_frac": [pk[0][1] if pk else 0.0 for pk in peaks],
    })
