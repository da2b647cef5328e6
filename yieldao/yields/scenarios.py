"""Yield scenarios of the paper (section 4.3, Figure ``fig:LGS_yield``) and the proper NGS case.

- ``stable``: perfectly stable telescope, static contrast |E0|^2 only -> the baseline.
- ``lgs``: one guide-star magnitude for every target (a laser guide star), swept over the
  map's magnitude grid -> relative yield vs magnitude.
- ``no-ao``: the same telescope without AO (a second, open-loop ContrastMap).
- ``ngs-weighted``: the paper's NGS estimate: LGS relative yields weighted by the number
  of baseline targets of each magnitude (nearest grid magnitude). Beside it
  (``ngs-paper-sample``, no allocation) the same with the sample the paper states, ten V =
  3 and ninety V = 5 stars (section 4.3): the package's own target list is dominated by
  V = 6-7, so the two differ by the target list, not by the method.
- ``ngs``: NGS done properly (left for future work by the paper): each star's raw contrast
  and noise floor come from its own V magnitude and the optimiser selects targets
  knowing it.

In every case the 5-sigma noise floor is ``floor_fraction`` x the raw contrast the star
sees ([P22] section 4.3), and the relative yield is the yield over the stable yield at the
same floor fraction.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..contrast.products import ContrastMap
from ..defaults import YieldParams
from ..errors import InputError, check_choice
from .catalog import StarCatalog, exclude_close_binaries, load_catalog
from .completeness import (CompletenessCurves, ContrastProfiles, PlanetPhotometry,
                           completeness_curves, contrast_profiles, field_of_view_arcsec,
                           planet_photometry, planet_times_s)
from .optimizer import Allocation, allocate
from .population import draw_eec_population
from .revisits import (OrbitPhotometry, dynamic_completeness_curves, orbit_photometry,
                       orbit_times_s)

__all__ = ["YieldSetup", "ScenarioResult", "prepare", "run_scenarios", "allocation_table",
           "monte_carlo_error_eecs",
           "summary_table", "grid_convergence", "curves_for", "SCENARIOS"]

SCENARIOS = ("stable", "lgs", "no-ao", "ngs-weighted", "ngs")


@dataclass(frozen=True)
class YieldSetup:
    """Everything shared by the scenarios: targets, planets and their photometry.

    The planets no scenario can detect were pruned at the smallest floor fraction
    ``pruned_for_floor`` (:func:`prepare`): a smaller floor makes more planets detectable,
    so :func:`run_scenarios` refuses a floor below it instead of undercounting.
    """

    catalog: StarCatalog
    #: Single-visit: planets at their drawn epochs; dynamic: planets on whole orbits.
    photometry: PlanetPhotometry | OrbitPhotometry
    contrast_map: ContrastMap
    no_ao_map: ContrastMap | None
    params: YieldParams
    n_planets_pruned: int
    #: The smallest noise-floor fraction the pruning kept every detectable planet for.
    pruned_for_floor: float


@dataclass(frozen=True)
class ScenarioResult:
    """One optimised scenario (or the NGS-weighted estimate, which has no allocation)."""

    scenario: str
    floor_fraction: float
    lgs_magnitude: float
    yield_eecs: float
    relative_yield: float
    n_targets: int
    upper_bound_eecs: float
    gap_eecs: float
    allocation: Allocation | None = None
    note: str = ""
    #: Monte-Carlo standard error of ``yield_eecs`` (:func:`monte_carlo_error_eecs`; NaN
    #: without an allocation).
    mc_error_eecs: float = float("nan")


def _check_same_optics(a: ContrastMap, b: ContrastMap) -> None:
    for name in ("separation_lod", "core_throughput", "core_area_lod2", "sky_throughput",
                 "peak_per_lod2", "bandwidth_fraction", "collecting_area_m2"):
        va, vb = getattr(a, name), getattr(b, name)
        if (va is None) != (vb is None):
            raise InputError(f"the no-AO map's {name} differs from the AO map's: both maps "
                             "must describe the same coronagraph")
        if va is None:
            continue
        if np.shape(va) != np.shape(vb) or not np.allclose(va, vb, rtol=1e-9):
            raise InputError(f"the no-AO map's {name} differs from the AO map's: both maps "
                             "must describe the same coronagraph")


def _best_case_profile(catalog, cmaps, p) -> ContrastProfiles:
    """The elementwise-minimum raw contrast of all maps and of the static contrast: a
    planet too faint for it is too faint for every scenario."""
    cm0 = cmaps[0]
    best = np.minimum.reduce([m.raw_contrast.min(axis=0) for m in cmaps]
                             + [cm0.static_contrast])
    best_map = cm0.with_magnitude_grid(np.zeros(1), best[None, :], static_contrast=best)
    return contrast_profiles(best_map, len(catalog), static=True, p=p)


def _prune(catalog, phot: PlanetPhotometry, cmaps, floor_min, p) -> np.ndarray:
    """Entries (planet x epoch) of planets that some scenario can detect within the longest
    allowed exposure, from the detection photometry ``phot`` of the whole population.

    Exact, not an approximation: the detection time increases with the raw contrast and
    with the floor fraction, so a planet too faint for the elementwise-minimum contrast
    of all maps (and the static contrast) at the smallest floor is too faint everywhere.
    """
    prof = _best_case_profile(catalog, cmaps, p)
    t_det, _ = planet_times_s(phot, prof, floor_min, max_detection_s=0.0)  # t_det only
    ne = phot.n_epochs  # keep a planet with all its epochs if any epoch is detectable
    return np.repeat((t_det <= p.max_single_observation_s).reshape(-1, ne).any(axis=1), ne)


def _prune_orbits(catalog, phot: OrbitPhotometry, cmaps, floor_min, p) -> np.ndarray:
    """Planets on whole orbits that some scenario can detect at some visit: exact in the
    same way as :func:`_prune`, over the orbit's phase samples (the only phases a visit
    reads, :func:`~yieldao.yields.revisits.dynamic_completeness_curves`)."""
    t = orbit_times_s(phot, _best_case_profile(catalog, cmaps, p), floor_min,
                      p.orbit_phase_samples, shortest=True, p=p)
    return t <= p.max_single_observation_s


def prepare(contrast_map: ContrastMap, *, catalog: StarCatalog | None = None,
            no_ao_map: ContrastMap | None = None, params: YieldParams = YieldParams(),
            floor_fractions=None) -> YieldSetup:
    """Select targets, draw the EECs and precompute their photometry.

    Close binaries (companion within ``exclude_binaries_within_arcsec``) are excluded and
    listed in ``catalog.dropped``; planets no scenario can detect are pruned (exactly, see
    :func:`_prune`) to save time and memory, at the smallest of ``floor_fractions``
    (default ``params.noise_floor_fractions``): :func:`run_scenarios` takes that floor or
    larger ones (``YieldSetup.pruned_for_floor``).
    """
    floors = tuple(params.noise_floor_fractions if floor_fractions is None
                   else floor_fractions)
    if not floors or min(floors) < 0:
        raise InputError(f"floor fractions {floors!r} must be a non-empty list of values >= 0")
    cat = load_catalog() if catalog is None else catalog
    cat = exclude_close_binaries(cat, params.exclude_binaries_within_arcsec)
    if no_ao_map is not None:
        _check_same_optics(contrast_map, no_ao_map)
    maps = [contrast_map] + ([no_ao_map] if no_ao_map is not None else [])
    if params.survey_model == "dynamic":
        pop = draw_eec_population(cat, params, field_arcsec=field_of_view_arcsec(params),
                                  n_epochs=1, whole_orbits=True)
        found = orbit_photometry(cat, contrast_map, params, population=pop)
        keep = _prune_orbits(cat, found, maps, min(floors), params)
        pruned = int((~keep).sum())
        phot = found.take(keep)
        return YieldSetup(catalog=cat, photometry=phot, contrast_map=contrast_map,
                          no_ao_map=no_ao_map, params=params, n_planets_pruned=pruned,
                          pruned_for_floor=float(min(floors)))
    pop = draw_eec_population(cat, params, field_arcsec=field_of_view_arcsec(params),
                              n_epochs=params.detection_epochs)
    # the detection terms are computed once, for every planet, and restricted to the kept
    # ones (the same values: elementwise per planet); the characterisation terms only
    # for the kept planets
    found = planet_photometry(cat, contrast_map, params, population=pop,
                              characterisation=False)
    keep = _prune(cat, found, maps, min(floors), params)
    pruned = int((~keep).sum())
    pop = pop.take(keep)
    phot = planet_photometry(cat, contrast_map, params, population=pop,
                             detection=found.detection.take(keep))
    return YieldSetup(catalog=cat, photometry=phot, contrast_map=contrast_map,
                      no_ao_map=no_ao_map, params=params, n_planets_pruned=pruned,
                      pruned_for_floor=float(min(floors)))


def curves_for(setup: YieldSetup, prof: ContrastProfiles, f: float,
               p: YieldParams | None = None) -> CompletenessCurves:
    """The completeness curves of the setup's survey model (``YieldParams.survey_model``):
    single-visit (:func:`completeness_curves`) or dynamic
    (:func:`dynamic_completeness_curves`)."""
    p = setup.params if p is None else p
    make = dynamic_completeness_curves if p.survey_model == "dynamic" else completeness_curves
    return make(setup.photometry, prof, f, p)


def _optimise(setup: YieldSetup, prof: ContrastProfiles, f: float, budget_s=None):
    cc = curves_for(setup, prof, f)
    return allocate(cc, setup.params, budget_s=budget_s), cc


def monte_carlo_error_eecs(alloc: Allocation, eta_earth: float, n_per_star: int) -> float:
    """Monte-Carlo (binomial) standard error of an allocation's yield [EECs]: star s's
    completeness c_s is the fraction of its ``n_per_star`` drawn EECs detected, so its
    expected EECs eta c_s carry the variance eta^2 c_s (1 - c_s) / n_per_star, and the
    stars' draws are independent. The error of the yield *at this allocation*; the
    optimiser's choice among noisy curves adds a small upward bias it does not include."""
    c = np.clip(np.asarray(alloc.completeness, float)[alloc.observed], 0.0, 1.0)
    return float(eta_earth * np.sqrt(np.sum(c * (1.0 - c)) / max(int(n_per_star), 1)))


def grid_convergence(setup: YieldSetup, prof: ContrastProfiles, f: float,
                     tolerance: float = 1e-3, max_doublings: int = 3, budget_s=None):
    """Discretisation error of the time grid: the LP bound certifies optimality only *on*
    the grid, so refine it (double ``time_grid_points``) until the optimised yield changes
    by less than ``tolerance`` (0.1 %) or ``max_doublings`` is reached.

    Returns a list of (grid points, yield [EECs], relative change from the previous grid
    or None for the first); the last change is the remaining discretisation error
    estimate (printed, not hidden, when the tolerance was not reached).
    """
    out = []
    pts = int(setup.params.time_grid_points)
    prev = None
    for _ in range(max_doublings + 1):
        p = dataclasses.replace(setup.params, time_grid_points=pts)
        cc = curves_for(setup, prof, f, p)
        y = allocate(cc, p, budget_s=budget_s).yield_eecs
        change = None if prev is None or prev == 0 else (y - prev) / prev
        out.append((pts, float(y), change))
        if change is not None and abs(change) < tolerance:
            break
        prev = y
        pts *= 2
    return out


def _result(name, f, mag, alloc: Allocation, baseline: float, setup: YieldSetup
            ) -> ScenarioResult:
    return ScenarioResult(scenario=name, floor_fraction=float(f), lgs_magnitude=float(mag),
                          yield_eecs=alloc.yield_eecs,
                          relative_yield=alloc.yield_eecs / baseline,
                          n_targets=alloc.n_targets, upper_bound_eecs=alloc.upper_bound_eecs,
                          gap_eecs=alloc.gap_eecs, allocation=alloc,
                          mc_error_eecs=monte_carlo_error_eecs(
                              alloc, setup.params.eta_earth, setup.photometry.n_per_star))


#: The sample the paper states for its NGS weighting (section 4.3): V -> number of stars.
PAPER_NGS_SAMPLE = {3.0: 10, 5.0: 90}


def ngs_weights(v_mag: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Fraction of the given stars at each grid magnitude (nearest node; clipped to the grid)."""
    v = np.clip(np.asarray(v_mag, dtype=float), grid[0], grid[-1])
    idx = np.abs(v[:, None] - grid[None, :]).argmin(axis=1)
    counts = np.bincount(idx, minlength=grid.size).astype(float)
    return counts / max(counts.sum(), 1.0)


def run_scenarios(setup: YieldSetup, floor_fractions=None, scenarios=SCENARIOS,
                  lgs_magnitudes=None, budget_s=None, progress=None, mapper=map) -> list:
    """Run the requested scenarios for every floor fraction; returns ScenarioResults.

    The stable baseline is always computed (relative yields need it). ``lgs_magnitudes``
    defaults to the map's magnitude grid. ``ngs-weighted`` weights the LGS yields at
    those magnitudes (run if ``lgs`` is not requested) by the baseline targets' V, each
    at the nearest of them.

    Each optimisation (one per floor and contrast profile: the stable telescope, no AO,
    each LGS magnitude, NGS) is independent and pure; ``mapper`` (default the builtin
    ``map``) evaluates them, e.g. a thread pool's ``map`` (the completeness kernels
    release the GIL). The results do not depend on it.

    Raises
    ------
    InputError
        A floor fraction below ``setup.pruned_for_floor``: the setup lacks planets that
        floor could detect (prepare it again with that floor).
    """
    p = setup.params
    floors = tuple(p.noise_floor_fractions if floor_fractions is None else floor_fractions)
    below = [f for f in floors if not f >= setup.pruned_for_floor]
    if below:
        raise InputError(
            f"floor fraction {below[0]!r} is below the floor the yield setup was pruned for "
            f"({setup.pruned_for_floor:g}): it would miss planets only that floor detects; "
            f"call prepare(..., floor_fractions=[{below[0]!r}, ...]) with every floor to run")
    for s in scenarios:
        check_choice("scenario", s, SCENARIOS)
    if "no-ao" in scenarios and setup.no_ao_map is None:
        raise InputError("scenario 'no-ao' needs an open-loop contrast map (--contrast-no-ao)")
    cm = setup.contrast_map
    n = len(setup.catalog)
    grid = cm.magnitudes
    mags = grid if lgs_magnitudes is None else np.asarray(lgs_magnitudes, dtype=float)
    # the NGS weighting uses the LGS sweep's magnitudes (nearest of them), the map's grid
    # unless lgs_magnitudes is given
    wgrid = np.unique(mags)
    v_all = setup.catalog.v_mag
    if "no-ao" in scenarios:
        nm = setup.no_ao_map
        if not np.allclose(nm.raw_contrast, nm.raw_contrast[:1], rtol=1e-9):
            raise InputError("the no-AO map's raw contrast must not depend on magnitude")
    # every optimisation as (floor, kind, LGS magnitude or None, contrast profile)
    jobs = []
    for f in floors:
        jobs.append((f, "stable", None, contrast_profiles(cm, n, static=True, p=p,
                                                          label="stable")))
        if "no-ao" in scenarios:
            nm = setup.no_ao_map
            jobs.append((f, "no-ao", None, contrast_profiles(nm, n, nm.magnitudes[0], p=p,
                                                             label="no-ao")))
        if "lgs" in scenarios or "ngs-weighted" in scenarios:
            jobs += [(f, "lgs", float(m), contrast_profiles(cm, n, float(m), p=p))
                     for m in wgrid]
        if "ngs" in scenarios:
            # Stars outside the map's magnitude grid take the nearest grid magnitude (for
            # the faint end: the AO loop cannot do better than at the faintest node the
            # contrast stage computed; reported in the note).
            v = np.clip(v_all, grid[0], grid[-1])
            jobs.append((f, "ngs", None, contrast_profiles(cm, n, v, p=p, label="ngs")))
    allocs = list(mapper(lambda job: _optimise(setup, job[3], job[0], budget_s)[0], jobs))
    done = {(f, kind, mag): a for (f, kind, mag, _), a in zip(jobs, allocs)}
    tick = progress or (lambda msg: None)
    out = []
    for f in floors:
        stable = done[(f, "stable", None)]
        base = stable.yield_eecs
        if not base > 0:
            raise InputError(f"the stable-telescope yield is zero at floor fraction {f:g}: "
                             "no target is detectable, relative yields are undefined "
                             "(check the contrast map and yields parameters)")
        out.append(_result("stable", f, np.nan, stable, base, setup))
        tick(f"floor {f:g}: stable {base:.2f} EECs")
        if "no-ao" in scenarios:
            alloc = done[(f, "no-ao", None)]
            out.append(_result("no-ao", f, np.nan, alloc, base, setup))
        lgs = {mag: a for (ff, kind, mag), a in done.items() if ff == f and kind == "lgs"}
        if "lgs" in scenarios:
            out += [_result("lgs", f, m, lgs[m], base, setup) for m in wgrid
                    if np.any(np.isclose(mags, m))]
        if lgs:
            tick(f"floor {f:g}: LGS sweep over {len(lgs)} magnitudes")
        if "ngs-weighted" in scenarios:
            w = ngs_weights(v_all[stable.observed], wgrid)
            rel = float(sum(w[i] * lgs[float(m)].yield_eecs for i, m in enumerate(wgrid))
                        / base)
            out.append(ScenarioResult(
                "ngs-weighted", f, np.nan, rel * base, rel, stable.n_targets, np.nan, np.nan,
                None, note="LGS relative yields weighted by the baseline targets' V "
                           "(nearest LGS magnitude of the sweep); no allocation, no bound"))
            v_paper = np.repeat(list(PAPER_NGS_SAMPLE), list(PAPER_NGS_SAMPLE.values()))
            w = ngs_weights(v_paper, wgrid)
            rel = float(sum(w[i] * lgs[float(m)].yield_eecs for i, m in enumerate(wgrid))
                        / base)
            out.append(ScenarioResult(
                "ngs-paper-sample", f, np.nan, rel * base, rel, int(v_paper.size), np.nan,
                np.nan, None, note="LGS relative yields weighted by the paper's stated "
                                   "sample, ten V = 3 and ninety V = 5 stars (section 4.3)"))
        if "ngs" in scenarios:
            alloc = done[(f, "ngs", None)]
            n_faint = int(np.sum(v_all > grid[-1]))
            n_obs_faint = int(np.sum(alloc.observed & (v_all > grid[-1])))
            out.append(dataclasses.replace(
                _result("ngs", f, np.nan, alloc, base, setup),
                note=f"{n_faint} stars fainter than V = {grid[-1]:g} evaluated at "
                     f"{grid[-1]:g} ({n_obs_faint} observed)"))
            tick(f"floor {f:g}: NGS {alloc.yield_eecs:.2f} EECs")
    return out


def summary_table(results):
    """pandas DataFrame: scenario, floor fraction, LGS magnitude, absolute and relative
    yield, number of targets, LP upper bound and bound gap, Monte-Carlo error."""
    import pandas as pd

    return pd.DataFrame([{
        "scenario": r.scenario, "floor_fraction": r.floor_fraction,
        "lgs_magnitude": r.lgs_magnitude, "yield_eecs": r.yield_eecs,
        "relative_yield": r.relative_yield, "n_targets": r.n_targets,
        "upper_bound_eecs": r.upper_bound_eecs, "bound_gap_eecs": r.gap_eecs,
        "mc_error_eecs": r.mc_error_eecs,
        "n_restored": r.allocation.n_restored if r.allocation is not None else 0,
        "note": r.note}
        for r in results])


def allocation_table(results, catalog: StarCatalog, observed_only: bool = True):
    """pandas DataFrame of per-star allocations (star, V, distance, visits, delay between
    visits [yr] (NaN for the single-visit model), time per visit,
    total time, completeness, expected EECs, characterisation time) of every result."""
    import pandas as pd

    frames = []
    for r in results:
        a = r.allocation
        if a is None:
            continue
        sel = a.observed if observed_only else np.ones(a.grid_index.size, dtype=bool)
        frames.append(pd.DataFrame({
            "scenario": r.scenario, "floor_fraction": r.floor_fraction,
            "lgs_magnitude": r.lgs_magnitude, "star": catalog.name[sel],
            "spectral_type": catalog.spectral_type[sel],
            "v_mag": catalog.v_mag[sel], "distance_pc": catalog.distance_pc[sel],
            "visits": (a.visits[sel] if a.visits is not None
                       else np.where(a.observed[sel], a.n_visits, 0)),
            "delay_yr": (a.delay_yr[sel] if a.delay_yr is not None
                         else np.full(int(np.sum(sel)), np.nan)),
            "exposure_per_visit_s": a.exposure_per_visit_s[sel],
            "total_time_s": a.total_time_s[sel], "completeness": a.completeness[sel],
            "expected_eecs": a.expected_eecs[sel], "char_time_s": a.char_time_s[sel]}))
    if not frames:
        return pd.DataFrame()
    return pd.concat(frames, ignore_index=True)
