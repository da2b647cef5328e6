"""yieldao: how much an in-instrument AO loop recovers of the exoEarth yield.

Pipeline (Potier et al. 2022): wavefront time series -> PCA modes and PSDs
(:mod:`yieldao.wavefront`) -> AO residuals vs guide-star magnitude (:mod:`yieldao.ao`)
-> coronagraph sensitivities (:mod:`yieldao.coronagraph`) -> contrast maps
(:mod:`yieldao.contrast`) -> exoEarth yield (:mod:`yieldao.yields`).
"""
__version__ = "0.1.0"

from .defaults import Config  # noqa: E402
from .errors import InputError  # noqa: E402

__all__ = ["__version__", "Config", "InputError"]
