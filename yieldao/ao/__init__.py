"""AO stage: modal PSDs -> optimised controllers -> residual variances vs guide-star magnitude.

Paper section 3 (AO temporal model) and 4.1 (residuals vs magnitude), appendices
``sec:AO_loop_TF`` (transfer functions) and ``sec:WFSphotonnoise`` (WFS noise). Typical use::

    from yieldao.ao import modal_residuals, best_rate_residuals, zernike_wfs
    res = best_rate_residuals(psd, magnitudes, (100.0, 1000.0), "predictive")
    res.residual_variance_m2      # (n_mag, n_modes) [m^2], consumed by the contrast stage
"""
from .model import (WFSNoiseModel, best_rate_residuals, controller_residuals, ideal_wfs,
                    modal_residuals,
                    parse_magnitudes, residual_psd, zernike_wfs)
from .products import ModalResiduals, best_per_magnitude, read_residuals_csv, write_residuals_csv

__all__ = ["ModalResiduals", "WFSNoiseModel", "best_per_magnitude", "best_rate_residuals",
           "controller_residuals", "ideal_wfs", "modal_residuals", "parse_magnitudes", "read_residuals_csv",
           "residual_psd", "write_residuals_csv", "zernike_wfs"]
