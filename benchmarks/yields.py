"""Benchmark of the yield engine on the full ExoCat-1 (prints measured figures).

Targets (issue 6, issue 26): the allocation over the full catalogue with the default
dynamic completeness (10,000 EECs per star: draw, pruning, orbit photometry, curves and
allocation) <= 60 s on 2 cores; allocation <= 2 s once curves exist; the convex
allocation at least as good as a direct SLSQP optimisation and much faster. Also prints
the single-visit curves' time for comparison and the scenario summary for the synthetic
paper-shaped map of :mod:`yieldao.yields.examples`.

    python benchmarks/yields.py            # 1e4 EECs per star (the default)
    python benchmarks/yields.py --quick    # 2e3 EECs per star, fewer LGS magnitudes
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from yieldao.defaults import YieldParams
from yieldao.yields.catalog import load_catalog
from yieldao.yields.completeness import completeness_curves, contrast_profiles
from yieldao.yields.examples import example_contrast_map, example_open_loop_map
from yieldao.yields.optimizer import allocate, allocate_slsqp
from yieldao.yields.scenarios import curves_for, prepare, run_scenarios, summary_table


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--slsqp-stars", type=int, default=150)
    ap.add_argument("--no-scenarios", action="store_true",
                    help="skip the (slow) all-scenario summary at the end")
    args = ap.parse_args()
    p = YieldParams(n_planets_per_star=2000 if args.quick else 10_000)
    cmap, noao = example_contrast_map(), example_open_loop_map()

    t0 = time.perf_counter()
    cat = load_catalog()
    t_cat = time.perf_counter() - t0
    t0 = time.perf_counter()
    setup = prepare(cmap, catalog=cat, no_ao_map=noao, params=p)
    t_prep = time.perf_counter() - t0
    n = len(setup.catalog)
    print(f"catalogue: {len(cat)} valid stars ({len(cat.dropped)} dropped) in {t_cat:.2f} s;"
          f" {n} after the binary cut")
    print(f"setup (EEC draw {p.n_planets_per_star}/star, exact pruning, photometry): "
          f"{t_prep:.1f} s; {len(setup.photometry.star_index):,} planets kept, "
          f"{setup.n_planets_pruned:,} pruned")

    prof = contrast_profiles(cmap, n, static=True, p=p)
    t0 = time.perf_counter()
    cc = curves_for(setup, prof, 0.5)
    t_cc = time.perf_counter() - t0
    t0 = time.perf_counter()
    a = allocate(cc, p)
    t_a = time.perf_counter() - t0
    print(f"dynamic completeness curves ({p.orbit_phase_samples} phases, "
          f"{p.min_visits}-{p.max_visits} visits, {len(p.revisit_delays_yr)} delays), full "
          f"catalogue, one scenario: {t_cc:.2f} s; allocation {t_a:.2f} s; setup + curves + "
          f"allocation = {t_prep + t_cc + t_a:.1f} s (target <= 60 s); stable yield "
          f"{a.yield_eecs:.2f} EECs at floor 1/2")
    sp = dataclasses.replace(p, survey_model="single-visit")
    t0 = time.perf_counter()
    ssetup = prepare(cmap, catalog=cat, no_ao_map=noao, params=sp)
    t_sprep = time.perf_counter() - t0
    t0 = time.perf_counter()
    scc = completeness_curves(ssetup.photometry, prof, 0.5, sp)
    print(f"single-visit (the lower case): setup {t_sprep:.1f} s, curves "
          f"{time.perf_counter() - t0:.2f} s, stable yield {allocate(scc, sp).yield_eecs:.2f}")

    for solver in ("exact", "HIGHS"):
        allocate(cc, p, solver=solver)  # warm-up (imports)
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            a = allocate(cc, p, solver=solver)
            times.append(time.perf_counter() - t0)
        print(f"convex allocation (envelope LP, solver {solver!r}, + restoration), {n} "
              f"stars: median {np.median(times):.3f} s (target <= 2 s); yield "
              f"{a.yield_eecs:.3f}, bound {a.upper_bound_eecs:.3f}, gap {a.gap_eecs:.2e} "
              f"EECs, {a.n_targets} targets")

    # SLSQP on the best stars (SLSQP is O(n^3); EXOSIMS uses it on its target list).
    best = np.argsort(-cc.expected_eecs[:, -1])[:args.slsqp_stars]
    sub = dataclasses.replace(cc, completeness=cc.completeness[best],
                              geometric_completeness=cc.geometric_completeness[best],
                              char_time_s=cc.char_time_s[best], cost_s=cc.cost_s[best],
                              expected_eecs=cc.expected_eecs[best],
                              **{f: getattr(cc, f)[best] for f in (
                                  "option_exposure_s", "option_visits", "option_delay_yr")
                                 if getattr(cc, f) is not None})
    budget = a.budget_s * 0.5
    t0 = time.perf_counter()
    ac = allocate(sub, p, budget_s=budget)
    t_cv = time.perf_counter() - t0
    sq = allocate_slsqp(sub, budget)   # vectorised objective and gradient (fair version)
    print(f"vs SLSQP on {best.size} stars, half budget: convex {ac.yield_eecs:.3f} EECs in "
          f"{t_cv:.2f} s; SLSQP {sq.yield_eecs:.3f} EECs in {sq.wall_s:.2f} s, "
          f"{sq.n_iterations} iterations, converged={sq.converged} ({sq.message}); "
          f"ratio {sq.wall_s / t_cv:.1f}x")

    from yieldao.yields.scenarios import grid_convergence
    steps = grid_convergence(setup, prof, 0.5)
    for pts, y, change in steps:
        print(f"time grid {pts} points: stable yield {y:.4f} EECs"
              + ("" if change is None else f" (change {100 * change:+.3f} %)"))

    if args.no_scenarios:
        return
    mags = cmap.magnitudes[::4] if args.quick else None
    t0 = time.perf_counter()
    res = run_scenarios(setup, scenarios=("stable", "lgs", "no-ao", "ngs-weighted", "ngs"),
                        lgs_magnitudes=mags)
    t_sc = time.perf_counter() - t0
    s = summary_table(res)
    print(f"all scenarios, both floors: {t_sc:.1f} s")
    cols = ["scenario", "floor_fraction", "lgs_magnitude", "yield_eecs", "relative_yield",
            "n_targets", "bound_gap_eecs"]
    pick = s[(s["scenario"] != "lgs") | s["lgs_magnitude"].isin([-4.0, 0.0, 3.0, 5.0, 8.0,
                                                                 11.0])]
    print(pick[cols].to_string(index=False, float_format=lambda x: f"{x:.4g}"))


if __name__ == "__main__":
    main()
