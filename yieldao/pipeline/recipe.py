"""What the demo computes (data): its sizes (:class:`DemoSettings`), the series, the
contrast scenarios of Figs. 10, 12 and 13, the yield conventions and the magnitudes
of its comparisons. The executor (:mod:`.executor`) and the stages
(:mod:`.stages`) read them; :func:`yieldao.pipeline.demo.run_demo` runs them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._pool import DEFAULT_SCHEDULER
from ..ao.rates import NOISE_MODELS
from ..defaults import STABILITY_SCALES, TELESCOPE_PRESETS, Config, YieldParams
from ..errors import InputError
from .scenario import (ContrastScenario, PAPER_RATES_HZ, WFS_NPIX, figure12_scenarios,
                       figure13_scenarios)
from .validate import ValidationSettings

__all__ = ["DemoSettings", "SERIES", "demo_magnitudes", "contrast_scenarios", "CONVENTION_STEPS",
           "MARGIN_MAGNITUDES", "COMPARISON_MAGNITUDES"]


@dataclass(frozen=True)
class DemoSettings:
    """Sizes of the demo run (defaults: reduced for a run of ~2 minutes on 2 cores)."""

    #: EECs per star: the package default (``yields.n_planets_per_star``, 1000: the
    #: dynamic completeness costs ~1-2 s per scenario at this size); the full run 10,000
    n_planets_per_star: int = YieldParams.n_planets_per_star
    yield_magnitude_step: float = 1.0
    npix_sweep: tuple = (8, 16, 32, 64, 128)
    seed: int = 0
    #: Contrast sweep execution (:func:`yieldao.pipeline.sweep.run_sweep`): "auto" = a
    #: local process pool when the machine has more than one core, else serial; or
    #: None / "serial", "processes", a Dask address. Every choice gives the same numbers.
    scheduler: str | None = DEFAULT_SCHEDULER
    n_workers: int | None = None
    compare_series_yields: bool = True
    #: Sizes of the time-domain check (None: ``validate.DEMO_VALIDATION``).
    validation: ValidationSettings | None = None
    #: WFS noise models of the loop-rate study (:data:`yieldao.ao.rates.NOISE_MODELS`;
    #: the package default "photon+RON" is the contrast stage's C predictive scenario and
    #: costs nothing extra, each other one two predictive optimisations of C).
    rate_study_models: tuple = tuple(NOISE_MODELS)
    #: Modes controlled in the random-segment case (Fig. 13; None: ``CONTROLLED_MODES``,
    #: 40, the paper's), a size of the run like the others here.
    random_controlled_modes: int | None = None
    #: WFS models compared on the paper's AO claims (:func:`sensor_study`; issue 11):
    #: the package's default "zernike" and the paper's beta = 1 "ideal" sensor.
    sensor_study: tuple = ("zernike", "ideal")
    #: The single-visit survey model beside the default dynamic one (issue 26): the lower
    #: case, six visits charged and only the first can detect (stable, no AO, LGS -4, 0).
    single_visit: bool = True
    #: EECs per star of the conventions table (:data:`CONVENTION_STEPS`, each one change
    #: from the defaults, stable and no-AO at both floors, beside the defaults at the
    #: same size; 0: not run).
    convention_planets_per_star: int = 300
    #: Run the stability-by-telescope study (issue 30, :mod:`yieldao.pipeline.stability`:
    #: ``stability_telescopes``, B- and C-shaped series at ``stability_scales``, floor
    #: 1/10) after the yields, on the same pool and product store, and put it in the
    #: report (``yieldao demo --stability``; ~3.5 min more on 2 cores). The demo
    #: telescope's C-shaped maps at k = 1 are the demo's own.
    stability: bool = False
    stability_scales: tuple = STABILITY_SCALES
    #: Telescopes of the study (preset names or pupil files; default every preset).
    stability_telescopes: tuple = tuple(TELESCOPE_PRESETS)

    @classmethod
    def full(cls) -> "DemoSettings":
        return cls(n_planets_per_star=10_000, yield_magnitude_step=0.5)


SERIES = ("A", "B", "C", "random")


def demo_magnitudes(cfg: Config) -> np.ndarray:
    """The guide-star magnitudes of every stage of the demo: ``cfg.loop.magnitude_grid()``,
    the one place the grid comes from (it must hold V = -4 and 0, the paper's LGS cases)."""
    mags = cfg.loop.magnitude_grid()
    if not np.any(np.isclose(mags, -4)) or not np.any(np.isclose(mags, 0)):
        raise InputError("the demo needs a magnitude grid containing -4 and 0 "
                         f"(loop.magnitude_grid() gives {mags[0]:g} to {mags[-1]:g})")
    return mags


def contrast_scenarios(cfg: Config, s: DemoSettings):
    """(paper scenarios of Fig. 10 with the bound, Fig. 12's, Fig. 13's) on the demo grid."""
    mags = demo_magnitudes(cfg)
    base = [ContrastScenario(series, ctrl, PAPER_RATES_HZ, WFS_NPIX, mags, seed=s.seed)
            for series in ("A", "B", "C") for ctrl in ("open", "integrator", "predictive")]
    # the best possible linear controller (issue 11, beyond the paper), reference of Fig. 10
    base += [ContrastScenario(series, "bound", PAPER_RATES_HZ, WFS_NPIX, mags, seed=s.seed)
             for series in ("B", "C")]
    fig12 = figure12_scenarios(mags, s.npix_sweep, s.seed)
    fig13 = figure13_scenarios(mags, s.seed, n_controlled=s.random_controlled_modes)
    return base, fig12, fig13


#: The AYO conventions the report measures, each one change from the package defaults
#: (issue 26): (name, {YieldParams field: value}). "LUVOIR DRM photometry" is the LUVOIR
#: STDT exo-Earth characterisation DRM's optics throughput (510-590 nm) and QE x charge
#: transfer with the LUVOIR-A area of the final report (studies/yield_ladder.py cites them).
CONVENTION_STEPS = (
    ("package defaults", {}),
    ("exozodi at the projected separation", {"exozodi_distance": "projected"}),
    ("noise floor on the stellar leakage", {"noise_floor_reference": "stellar-leakage"}),
    ("count characterisable EECs only", {"count_rule": "characterisable"}),
    ("LUVOIR DRM photometry (135 m^2, throughput 0.3248, QE 0.675)",
     {"collecting_area_m2": 135.0, "optics_throughput": 0.3248, "quantum_efficiency": 0.675,
      "allow_map_mismatch": True}),
    ("single-visit completeness", {"survey_model": "single-visit"}),
)


#: Guide-star magnitudes of the margins option's yields (LGS) and residuals.
MARGIN_MAGNITUDES = (-4.0, 0.0)


#: LGS magnitudes of the A/B/C yield comparison
COMPARISON_MAGNITUDES = (-4.0, 0.0, 5.0, 10.0)
