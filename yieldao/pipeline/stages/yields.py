"""Demo stage 4: the yield runs on the contrast maps (Fig. 11, section 4.3): the default
survey, the single-visit case, the conventions table, the stability-margins
option, better control and the A/B/C comparison."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from ...contrast.products import map_to_arrays
from ...defaults import Config, PM, STABILITY_MARGINS
from ...yields.plots import plot_controller_yields, plot_relative_yield, plot_targets
from ...yields.scenarios import allocation_table, prepare, run_scenarios, summary_table
from ..executor import Jobs, Joined, write_table
from ..recipe import (COMPARISON_MAGNITUDES, CONVENTION_STEPS, DemoSettings,
                      MARGIN_MAGNITUDES)
from ..results import YieldSummary
from ..scenario import ContrastScenario, PAPER_RATES_HZ, WFS_NPIX, compute_contrast
from ..store import cached, frames_from_arrays, frames_to_arrays
from .contrast import paper_map

__all__ = ["run_yields_cached", "margins_option", "better_control", "yield_runs",
           "yield_stage"]


def _yield_grid(cmap, step):
    """Map magnitudes on a coarser grid of ``step`` starting at the brightest one."""
    k = (cmap.magnitudes - cmap.magnitudes[0]) / step
    return cmap.magnitudes[np.isclose(k, np.round(k))]


def _yield_tables(cmap, no_ao, params, floors, mags, scenarios, catalog=None, mapper=map,
                  progress=None) -> dict:
    setup = prepare(cmap, catalog=catalog, no_ao_map=no_ao, params=params,
                    floor_fractions=floors)
    results = run_scenarios(setup, floors, scenarios, lgs_magnitudes=mags, mapper=mapper,
                            progress=progress)
    return {"summary": summary_table(results),
            "allocations": allocation_table(results, setup.catalog),
            "dropped": pd.DataFrame(list(setup.catalog.dropped) or None,
                                    columns=["star", "reason"])}


def run_yields_cached(cmap, no_ao, params, floors, mags, scenarios, cache: str, *,
                      catalog=None, mapper=map, progress=None, with_dropped: bool = False):
    """(summary, allocation) tables of :func:`yieldao.yields.scenarios.run_scenarios`
    (and the dropped stars' table with ``with_dropped``), kept in the product store by
    the content of every input -- the maps, the parameters, the floors, magnitudes and
    scenarios, and the catalogue (None: the packaged one) -- (NPZ, exact: a warm rerun
    reports the cold run's numbers bit for bit; the tables the demo writes for people
    keep 6 digits). ``mapper`` and ``progress`` say how it runs, not what
    (:func:`~yieldao.yields.scenarios.run_scenarios`)."""
    got = cached(cache, "yields", _yield_tables, cmap, no_ao, params, tuple(floors),
                 np.asarray(mags, float), tuple(scenarios), catalog=catalog, mapper=mapper,
                 progress=progress,
                 key_parts=(map_to_arrays(cmap), None if no_ao is None else map_to_arrays(no_ao),
                            params, tuple(floors), np.asarray(mags, float), tuple(scenarios),
                            catalog),
                 to_arrays=frames_to_arrays, from_arrays=frames_from_arrays)
    tables = got["summary"], got["allocations"]
    return (*tables, got["dropped"]) if with_dropped else tables


def margins_option(cfg: Config, s: DemoSettings, mags: tuple, c_open, params, floors,
                   cache: str):
    """Series C with predictive control under the package's stability margins (gain
    margin >= 2.5, phase margin >= 45 deg; ``defaults.STABILITY_MARGINS``) instead of the
    paper's stability-only constraint: its residual RMS at :data:`MARGIN_MAGNITUDES` [pm]
    and its yield tables (stable, LGS, no AO). The report shows it beside the default."""
    loop = dataclasses.replace(cfg.loop, min_gain_margin=STABILITY_MARGINS[0],
                               min_phase_margin_deg=STABILITY_MARGINS[1])
    cfg_m = dataclasses.replace(cfg, loop=loop)
    cmap = compute_contrast(ContrastScenario("C", "predictive", PAPER_RATES_HZ, WFS_NPIX,
                                             mags, seed=s.seed), cfg_m, store=cache)
    idx = [int(np.argmin(np.abs(cmap.magnitudes - m))) for m in MARGIN_MAGNITUDES]
    sigma = {m: float(cmap.residual_rms_m[i] / PM) for m, i in zip(MARGIN_MAGNITUDES, idx)}
    summ, alloc = run_yields_cached(cmap, c_open, params, floors, np.array(MARGIN_MAGNITUDES),
                                    ("stable", "lgs", "no-ao"), cache)
    return sigma, summ, alloc


def better_control(cfg: Config, s: DemoSettings, c_pred, c_bound, c_open, params, floors,
                   grid, cache: str) -> dict:
    """Series C under three controllers, beyond the paper: the paper's p = q = 2
    predictive, the Kalman (LQG) controller of :mod:`yieldao.ao.lqg` and the minimum
    residual of any causal linear controller (the bound, :mod:`yieldao.ao.bound`; a
    reference, not a controller). Returns controller -> (map, yield summary of stable,
    LGS over ``grid``, no AO and NGS weighted): is a better controller worth building?"""
    c_lqg = compute_contrast(ContrastScenario("C", "lqg", PAPER_RATES_HZ, WFS_NPIX,
                                              tuple(map(float, c_pred.magnitudes)),
                                              seed=s.seed), cfg, store=cache)
    out = {}
    for name, cmap in (("predictive p = q = 2", c_pred), ("LQG", c_lqg),
                       ("bound (best linear)", c_bound)):
        summ, _ = run_yields_cached(cmap, c_open, params, floors, grid,
                                    ("stable", "lgs", "no-ao", "ngs-weighted"), cache)
        out[name] = (cmap, summ)
    return out


def _control_table(results: dict, floors) -> pd.DataFrame:
    """One row per controller of :func:`better_control`: C residual and dark-hole contrast
    at V = -4 and 0, LGS -4 / 0 and NGS-weighted relative yields per floor."""
    rows = []
    for name, (cmap, summ) in results.items():
        row = {"controller": name}
        for m in MARGIN_MAGNITUDES:
            i = int(np.argmin(np.abs(cmap.magnitudes - m)))
            row[f"sigma_V{m:g}_pm"] = float(cmap.residual_rms_m[i] / PM)
            row[f"contrast_V{m:g}"] = float(cmap.dark_hole_mean[i])
        for f in floors:
            sel = summ[summ.floor_fraction == f]
            for m in MARGIN_MAGNITUDES:
                lg = sel[(sel.scenario == "lgs") & np.isclose(sel.lgs_magnitude, m)]
                row[f"lgs_{m:g}_rel_f{f:g}"] = float(lg.relative_yield.iloc[0])
            row[f"ngs_weighted_rel_f{f:g}"] = float(
                sel[sel.scenario == "ngs-weighted"].relative_yield.iloc[0])
        rows.append(row)
    return pd.DataFrame(rows)


def yield_runs(cfg: Config, s: DemoSettings, by, cache: str, jobs: Jobs | None = None) -> dict:
    """Start the demo's yield optimisations (each a :func:`run_yields_cached`, submitted
    to ``jobs``, longest chains first): "better-control" (:func:`better_control`),
    "margins" (:func:`margins_option`), "default" (C predictive, every scenario, the
    default survey model; one job per floor), "single-visit" (the same map with
    single-visit completeness, the lower case: stable, no AO, LGS V = -4 and 0), one per
    :data:`CONVENTION_STEPS` ("convention: NAME") and one per series for the A/B/C
    comparison. Returns name -> future of its result ((summary, allocations) for the
    :func:`run_yields_cached` runs)."""
    submit = (jobs or Jobs(None, None)).submit
    params = dataclasses.replace(cfg.yields, n_planets_per_star=s.n_planets_per_star)
    floors = tuple(cfg.yields.noise_floor_fractions)
    c_pred = paper_map(by, "C", "predictive")
    c_open = paper_map(by, "C", "open")
    grid = _yield_grid(c_pred, s.yield_magnitude_step)
    runs = {}
    if s.convention_planets_per_star > 0:
        cparams = dataclasses.replace(params, n_planets_per_star=s.convention_planets_per_star)
        # what better control buys (beyond the paper): the bound and LQG beside p = q = 2;
        # the longest chain (an LQG contrast map, then three yield runs), submitted first
        # (its LGS sweep every other magnitude of the demo's grid)
        runs["better-control"] = submit(better_control, cfg, s, c_pred,
                                        paper_map(by, "C", "bound"), c_open, cparams, floors,
                                        grid[::2], cache)
        # the AO option beside the paper's constraints: the package's stability margins
        runs["margins"] = submit(margins_option, cfg, s, tuple(map(float, c_pred.magnitudes)),
                                 c_open, cparams, floors, cache)
    # one job per floor fraction (the longest runs, split so that the pool's workers
    # share them; the pruning at each job's floor is exact, so the numbers are the same)
    runs["default"] = Joined([submit(run_yields_cached, c_pred, c_open, params, (f,), grid,
                                      ("stable", "lgs", "no-ao", "ngs-weighted", "ngs"),
                                      cache) for f in floors])
    if s.single_visit and params.survey_model != "single-visit":
        sparams = dataclasses.replace(params, survey_model="single-visit")
        sgrid = grid[np.isclose(grid[:, None], [-4.0, 0.0]).any(axis=1)]
        runs["single-visit"] = submit(run_yields_cached, c_pred, c_open, sparams, floors,
                                      sgrid, ("stable", "lgs", "no-ao"), cache)
    if s.convention_planets_per_star > 0:
        lgs = np.array(MARGIN_MAGNITUDES)
        for name, change in CONVENTION_STEPS:
            runs[f"convention: {name}"] = submit(
                run_yields_cached, c_pred, c_open, dataclasses.replace(cparams, **change),
                floors, lgs, ("stable", "lgs", "no-ao"), cache)
    if s.compare_series_yields:
        # at the conventions' size (relative yields; the same planets for every series)
        aparams = dataclasses.replace(params, n_planets_per_star=s.convention_planets_per_star
                                      or s.n_planets_per_star)
        for series in ("A", "B", "C"):
            runs[series] = submit(run_yields_cached, paper_map(by, series, "predictive"),
                                  paper_map(by, series, "open"), aparams, floors,
                                  np.array(COMPARISON_MAGNITUDES),
                                  ("stable", "lgs", "no-ao", "ngs"), cache)
    return runs


def yield_stage(out: Path, cfg: Config, s: DemoSettings, by, cache: str,
                runs: dict | None = None):
    """Tables and figures of the yield runs (:func:`yield_runs`, started here unless
    ``runs`` is given)."""
    runs = yield_runs(cfg, s, by, cache) if runs is None else runs
    params = dataclasses.replace(cfg.yields, n_planets_per_star=s.n_planets_per_star)
    floors = tuple(cfg.yields.noise_floor_fractions)
    summ, alloc = runs["default"].result()
    ydir = out / "yields"
    ydir.mkdir(exist_ok=True)
    write_table(summ, ydir / "summary_C_predictive.csv")
    write_table(alloc, ydir / "allocations_C_predictive.csv")
    plot_relative_yield(summ, out / "fig11_relative_yield_vs_lgs_magnitude.png")
    plot_targets(alloc, ydir / "targets_distance_V.png")
    summary = _yield_summary(summ, floors, params.survey_model)
    single = None
    if "single-visit" in runs:
        ssumm, _ = runs["single-visit"].result()
        write_table(ssumm, ydir / "summary_C_predictive_single_visit.csv")
        single = _yield_summary(ssumm, floors, "single-visit")
    # NGS weighting table: baseline targets per magnitude and the LGS relative yield there
    stable_obs = alloc[(alloc.scenario == "stable")]
    rows = []
    for f in floors:
        st = stable_obs[stable_obs.floor_fraction == f]
        lg = summ[(summ.scenario == "lgs") & (summ.floor_fraction == f)]
        nearest = lg.lgs_magnitude.to_numpy()[np.abs(
            st.v_mag.to_numpy()[:, None] - lg.lgs_magnitude.to_numpy()[None]).argmin(axis=1)] \
            if len(st) else np.array([])
        for m, rel in zip(lg.lgs_magnitude, lg.relative_yield):
            rows.append({"floor_fraction": f, "magnitude": m,
                         "baseline_targets": int(np.sum(np.isclose(nearest, m))),
                         "lgs_relative_yield": rel})
    write_table(pd.DataFrame(rows), ydir / "ngs_weighting_table.csv")
    # catalogue-driven table: per spectral type and distance bin
    write_table(_catalogue_table(alloc), ydir / "catalogue_yield_table.csv")
    comparison = None
    if all(series in runs for series in ("A", "B", "C")):
        comp = []
        for series in ("A", "B", "C"):
            sm, _ = runs[series].result()
            for f in floors:
                sel = sm[sm.floor_fraction == f]
                row = {"series": series, "floor_fraction": f,
                       "stable_eecs": float(sel[sel.scenario == "stable"].yield_eecs.iloc[0]),
                       "no_ao_rel": float(sel[sel.scenario == "no-ao"].relative_yield.iloc[0]),
                       "ngs_rel": float(sel[sel.scenario == "ngs"].relative_yield.iloc[0])}
                lg = sel[sel.scenario == "lgs"]
                lg = lg[np.isclose(lg.lgs_magnitude.to_numpy()[:, None],
                                   COMPARISON_MAGNITUDES).any(axis=1)]
                for m, rel in zip(lg.lgs_magnitude, lg.relative_yield):
                    row[f"lgs_{m:g}_rel"] = float(rel)
                comp.append(row)
        comparison = pd.DataFrame(comp)
        write_table(comparison, ydir / "comparison_ABC_yields.csv")
    conventions = _convention_table(runs, floors)
    if conventions is not None:
        write_table(conventions, ydir / "conventions_stable_noao.csv")
    control = None
    if "better-control" in runs:
        ctrl = runs["better-control"].result()
        control = _control_table(ctrl, floors)
        write_table(control, ydir / "better_control_C.csv")
        plot_controller_yields({k: v[1] for k, v in ctrl.items()},
                               out / "fig_better_control_C.png")
    return summ, summary, single, comparison, conventions, control


def _convention_table(runs: dict, floors) -> pd.DataFrame | None:
    """Stable yield, its floor ratio and the no-AO relative yield of each
    :data:`CONVENTION_STEPS` run (None when they were not run)."""
    rows = []
    for name, change in CONVENTION_STEPS:
        fut = runs.get(f"convention: {name}")
        if fut is None:
            return None
        sm, _ = fut.result()
        row = {"convention": name, "change": ", ".join(
            f"{k} = {v}" for k, v in change.items() if k != "allow_map_mismatch") or "-"}
        rows.append(_convention_row(row, sm, floors))
    fut = runs.get("margins")
    if fut is not None:
        sigma, sm, _ = fut.result()
        row = {"convention": "AO with the package's stability margins",
               "change": f"loop.min_gain_margin = {STABILITY_MARGINS[0]:g}, "
                         f"loop.min_phase_margin_deg = {STABILITY_MARGINS[1]:g}"}
        row.update({f"C_sigma_V{m:g}_pm": v for m, v in sigma.items()})
        rows.append(_convention_row(row, sm, floors))
    return pd.DataFrame(rows)


def _convention_row(row: dict, sm: pd.DataFrame, floors) -> dict:
    for f in floors:
        sel = sm[sm.floor_fraction == f]
        row[f"stable_f{f:g}"] = float(sel[sel.scenario == "stable"].yield_eecs.iloc[0])
        row[f"noao_rel_f{f:g}"] = float(sel[sel.scenario == "no-ao"].relative_yield.iloc[0])
        lg = sel[sel.scenario == "lgs"]
        for m, rel in zip(lg.lgs_magnitude, lg.relative_yield):
            row[f"lgs_{m:g}_rel_f{f:g}"] = float(rel)
    return row


def _yield_summary(summ: pd.DataFrame, floors, survey_model: str) -> YieldSummary:
    """The report's numbers of a yield summary table, per floor fraction."""
    values = {name: {} for name in YieldSummary.STEMS}
    for f in floors:
        sel = summ[summ.floor_fraction == f]

        def rel(name, magnitude=None):
            t = sel[sel.scenario == name]
            if magnitude is not None:
                t = t[np.isclose(t.lgs_magnitude, magnitude)]
            return float(t.relative_yield.iloc[0]) if len(t) else None
        values["stable_eecs"][f] = float(sel[sel.scenario == "stable"].yield_eecs.iloc[0])
        values["no_ao_rel"][f] = rel("no-ao")
        values["lgs_m4_rel"][f] = rel("lgs", -4.0)
        values["lgs_0_rel"][f] = rel("lgs", 0.0)
        values["ngs_weighted_rel"][f] = rel("ngs-weighted")
        values["ngs_rel"][f] = rel("ngs")
        values["ngs_paper_sample_rel"][f] = rel("ngs-paper-sample")
    for name in ("ngs_weighted_rel", "ngs_rel", "ngs_paper_sample_rel"):  # may be left out
        if all(v is None for v in values[name].values()):
            values[name] = None
    return YieldSummary(tuple(floors), str(survey_model), **values)


def _catalogue_table(alloc: pd.DataFrame) -> pd.DataFrame:
    """Targets observed, time spent and expected EECs per spectral class (first letter of
    the catalogue's spectral type) and distance bin, for the stable telescope, NGS and an
    LGS at V = -4, each floor fraction."""
    if alloc.empty:
        return pd.DataFrame()
    bins = [0, 5, 10, 15, 20, 30, 50, np.inf]
    a = alloc.copy()
    a["distance_bin_pc"] = pd.cut(a.distance_pc, bins).astype(str)
    sp = a["spectral_type"] if "spectral_type" in a else pd.Series("?", index=a.index)
    a["spectral_class"] = sp.fillna("?").astype(str).str.strip().str[:1].replace("", "?")
    keep = a.scenario.isin(["stable", "ngs"]) | ((a.scenario == "lgs")
                                                & np.isclose(a.lgs_magnitude, -4))
    g = a[keep].groupby(["scenario", "floor_fraction", "spectral_class", "distance_bin_pc"],
                        observed=True)
    return g.agg(targets=("star", "count"), time_days=("total_time_s", lambda t: t.sum() / 86400),
                 expected_eecs=("expected_eecs", "sum")).reset_index()
