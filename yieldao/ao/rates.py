"""Which loop rate is best at which magnitude, under three WFS noise models (issue 11).

Paper section 4.4.1: "for natural guide stars with magnitude V >= 3, the best contrast
performance is obtained while running at 100 Hz". With the paper's own noise PSD
(app. ``sec:WFSphotonnoise``, eqs. 30 (``SNR-1``), 32 (``Pixel_PSD_noise``))::

    N = 2 T (S/N)^-2,   (S/N)^-2 = (F T + sigma_RON^2) / (F T)^2

the photon-noise part is ``2 / F``, *independent of T*: a faster loop sees the same noise
level per Hz (over a wider band) and loses nothing in sensitivity at the frequencies it
corrects. A slow loop can then only win through

* **read noise** (``2 sigma_RON^2 / (F^2 T)``, grows as 1/T), the package's default model
  (``WFSParams.read_noise_e`` = 1 e-, Table 2), or
* a noise PSD **proportional to 1/T**, e.g. the per-frame variance ``(S/N)^-2`` spread as if
  the loop always ran at a reference rate: ``N = 2 T_ref (S/N)^-2`` -- what the text's
  "higher frequencies would make the WFS photon starved" describes.

:func:`rate_crossover` measures, for each model, the faintest magnitude at which the
faster loop still beats the slower one (the crossover), on the same PSDs and controller.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..defaults import PM, LoopParams
from ..errors import InputError
from .model import WFSNoiseModel, modal_residuals

__all__ = ["NOISE_MODELS", "rate_crossover"]

#: name -> description of the noise models compared by :func:`rate_crossover`.
NOISE_MODELS = {
    "photon": "photon noise only (RON = 0): N = 2/F, independent of T",
    "photon+RON": "photon + read noise (package default, RON = WFSParams.read_noise_e)",
    "1/T": "N = 2 T_ref (S/N)^-2 with T_ref = 1/slowest rate: noise PSD proportional to 1/T",
}


def _scaled(noise_model: WFSNoiseModel, factor: float) -> WFSNoiseModel:
    ph = noise_model.photon_propagation_rad2
    return dataclasses.replace(noise_model,
                               propagation_rad2=noise_model.propagation_rad2 * factor,
                               photon_propagation_rad2=None if ph is None else ph * factor)


def rate_crossover(psd, magnitudes, noise_model: WFSNoiseModel, rates_hz=(100.0, 1000.0),
                   controller: str = "predictive", loop: LoopParams = LoopParams(),
                   n_uncontrolled_variance_m2: float = 0.0, seed: int = 0,
                   residuals=None, models=tuple(NOISE_MODELS)) -> dict:
    """Total residual at each rate and the crossover magnitude for each noise model.

    Parameters
    ----------
    psd : ModalPSD  (controlled modes)
    magnitudes : (n_mag,)
    noise_model : the WFS (propagation, pixels and photometry) used for every noise model;
        "photon" sets its read noise to 0, "1/T" scales its propagation by rate / slowest.
    rates_hz : (slow, fast)
    n_uncontrolled_variance_m2 : variance of the modes left uncorrected (added to totals)
    residuals : callable or None
        ``residuals(psd, magnitudes, rate_hz, controller, sensor, loop, seed)`` ->
        :class:`~yieldao.ao.products.ModalResiduals` (default
        :func:`yieldao.ao.model.modal_residuals`; the pipeline passes its cached one).
    models : names of :data:`NOISE_MODELS` to evaluate (default all).

    Returns
    -------
    {model: {"sigma_pm": {rate: (n_mag,)}, "crossover_V": float or None,
             "fast_better": (n_mag,) bool}}; ``crossover_V`` is the faintest magnitude at
    which the fast loop is better (None: never; the grid's faintest: always).
    """
    if residuals is None:
        def residuals(p, m, r, c, nm, lp, sd):
            return modal_residuals(p, m, r, c, nm, lp, seed=sd)
    slow, fast = (float(r) for r in rates_hz)
    mags = np.asarray(magnitudes, float)
    unknown = sorted(set(models) - set(NOISE_MODELS))
    if unknown:
        raise InputError(f"models {unknown} must be among {list(NOISE_MODELS)}")
    out = {}
    for name in models:
        base = (dataclasses.replace(noise_model, wfs=dataclasses.replace(noise_model.wfs,
                                                                         read_noise_e=0.0))
                if name == "photon" else noise_model)
        sig = {}
        for rate in (slow, fast):
            nm = _scaled(base, rate / slow) if name == "1/T" else base
            r = residuals(psd, mags, rate, controller, nm, loop, seed)
            sig[rate] = np.sqrt(r.total_residual_variance_m2() + n_uncontrolled_variance_m2) / PM
        better = sig[fast] < sig[slow]
        idx = np.flatnonzero(better)
        out[name] = {"sigma_pm": sig, "fast_better": better,
                     "crossover_V": float(mags[idx.max()]) if idx.size else None}
    return out
