"""AO residuals cached by content: the demo's AO stage, its contrast scenarios and the
``contrast`` command share one optimisation per (PSD, magnitudes, rate, controller,
sensor, loop, seed) instead of repeating it (the predictive and LQG optimisations are
the most expensive step of the pipeline). The predictive controllers' ladder design
(:func:`yieldao.ao.model.design_predictive`) is cached apart, per (PSD, rate, loop, seed):
it does not depend on the sensor or the magnitudes, so Fig. 12's WFS samplings, the WFS
comparison and the loop-rate study's noise models all pick from one design per rate.

The cache is an :class:`yieldao._io.NpzCache` (``<cache_dir>/residuals-<key>.npz`` and
``predictive-design-<key>.npz``, no pickle, key = SHA-256 of every input and the package
version, payload checksum).
"""
from __future__ import annotations

import numpy as np

from .._io import NpzCache, content_key
from ..ao.model import WFSNoiseModel, design_predictive, modal_residuals
from ..ao.optimize import PredictiveCandidates
from ..ao.products import (ModalResiduals, best_per_magnitude, residuals_from_arrays,
                           residuals_to_arrays)
from ..defaults import LoopParams
from ..wavefront.products import ModalPSD

__all__ = ["cached_residuals", "cached_best_rate_residuals", "cached_predictive_design"]


def cached_predictive_design(psd: ModalPSD, rate_hz: float, loop: LoopParams, seed: int = 0,
                             cache_dir=None) -> PredictiveCandidates:
    """:func:`yieldao.ao.model.design_predictive`, read from ``cache_dir`` when the same
    PSD, rate, loop and seed were designed before (None: no cache)."""
    if cache_dir is None:
        return design_predictive(psd, float(rate_hz), loop, seed)
    key = content_key("predictive_design", psd.freq_hz, psd.psd_m2_per_hz, float(rate_hz),
                      loop, int(seed))
    cache = NpzCache(cache_dir)
    got = cache.get("predictive-design", key)
    if got is not None:
        return PredictiveCandidates(got["theta"], float(got["rate_hz"]), int(got["p"]),
                                    int(got["q"]))
    design = design_predictive(psd, float(rate_hz), loop, seed)
    cache.put("predictive-design", key, {"theta": design.theta,
                                         "rate_hz": np.array(design.rate_hz),
                                         "p": np.array(design.p), "q": np.array(design.q)})
    return design


def cached_residuals(psd: ModalPSD, magnitudes, rate_hz: float, controller: str,
                     sensor: WFSNoiseModel, loop: LoopParams, seed: int = 0,
                     cache_dir=None) -> ModalResiduals:
    """:func:`yieldao.ao.model.modal_residuals` with the sensor's own photometry, read
    from ``cache_dir`` when the same inputs were optimised before (None: no cache)."""
    def compute():
        design = (cached_predictive_design(psd, rate_hz, loop, seed, cache_dir)
                  if controller == "predictive" else None)
        return modal_residuals(psd, magnitudes, float(rate_hz), controller, sensor, loop,
                               seed=seed, candidates=design)
    if cache_dir is None:
        return compute()
    key = content_key("modal_residuals", psd.freq_hz, psd.psd_m2_per_hz, psd.name,
                      list(map(float, magnitudes)), float(rate_hz), controller, sensor, loop,
                      int(seed))
    cache = NpzCache(cache_dir)
    got = cache.get("residuals", key)
    if got is not None:
        return residuals_from_arrays(got)
    res = compute()
    cache.put("residuals", key, residuals_to_arrays(res))
    return res


def cached_best_rate_residuals(psd: ModalPSD, magnitudes, rates_hz, controller: str,
                               sensor: WFSNoiseModel, loop: LoopParams, seed: int = 0,
                               cache_dir=None) -> ModalResiduals:
    """Best rate per magnitude (:func:`yieldao.ao.products.best_per_magnitude`) of
    :func:`cached_residuals` at each rate (paper section 4.4)."""
    return best_per_magnitude([cached_residuals(psd, magnitudes, r, controller, sensor, loop,
                                                seed, cache_dir) for r in rates_hz])
