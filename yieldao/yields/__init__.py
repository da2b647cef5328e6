"""Yield stage: AYO-style exoEarth-candidate yield for a ContrastMap (paper section 4.3).

Data flow: :class:`~yieldao.contrast.products.ContrastMap` + star catalogue
(:mod:`.catalog`, ExoCat-1 packaged) -> Monte Carlo EECs (:mod:`.population`) ->
photometry and exposure times with a noise floor proportional to the raw contrast
(:mod:`.photometry`) -> completeness and cost curves per star: dynamic, over revisits on
the planets' orbits (:mod:`.revisits`, the default) or single-visit (:mod:`.completeness`) ->
convex time allocation with an optimality certificate (:mod:`.optimizer`) -> scenarios
stable / LGS / no-AO / NGS-weighted / NGS (:mod:`.scenarios`) -> CLI ``yieldao yield``.
"""
from .catalog import StarCatalog, load_catalog
from .completeness import CompletenessCurves, completeness_curves, contrast_profiles
from .optimizer import Allocation, allocate
from .revisits import dynamic_completeness_curves
from .scenarios import ScenarioResult, prepare, run_scenarios

__all__ = ["StarCatalog", "load_catalog", "CompletenessCurves", "completeness_curves",
           "dynamic_completeness_curves", "contrast_profiles", "Allocation", "allocate",
           "ScenarioResult", "prepare", "run_scenarios"]
