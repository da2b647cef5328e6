"""``yieldao demo``: the whole pipeline on the embedded defaults."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from ..._pool import DEFAULT_SCHEDULER
from .args import add_progress_argument, add_scheduler_arguments, add_telescope_argument
from ..sweep import check_scheduler_reachable
from ..telescopes import apply_telescope
from ..demo import DemoSettings, run_demo

COMMAND = "demo"
HELP = ("main job: series A/B/C/random -> modes -> AO -> contrast -> exoEarth yield, "
        "writing every paper table and figure and report.md (paper sections 2-4)")


def add_arguments(p):
    p.add_argument("--out", default="yieldao-out/demo", help="output folder (cache inside)")
    p.add_argument("--full", action="store_true",
                   help="paper sizes: 1e4 EECs per star and a 0.5-mag LGS yield sweep")
    p.add_argument("--seed", type=int, default=0,
                   help="temporal realisation of the synthetic series (default 0)")
    add_scheduler_arguments(p, DEFAULT_SCHEDULER, timeout=False)
    p.add_argument("--stability", action="store_true",
                   help="also run the stability-by-telescope study (every preset; ~3.5 min "
                        "more) and put it in the report (yieldao stability runs it alone)")
    add_telescope_argument(p)
    add_progress_argument(p)


def run(args, config) -> int:
    config = apply_telescope(args, config)
    check_scheduler_reachable(args.scheduler, 10.0)      # a Dask address: before any work
    s = DemoSettings.full() if args.full else DemoSettings()
    s = dataclasses.replace(s, seed=args.seed, scheduler=args.scheduler, n_workers=args.workers,
                            stability=args.stability)
    r = run_demo(Path(args.out), config, s, progress=not args.no_progress)
    print(f"yieldao demo: done in {r.wall_time_s:.0f} s; report: {Path(args.out) / 'report.md'}")
    y = r.yields
    print(f"  survey model: {y.survey_model} completeness (yields.survey_model)")
    for f in y.floors:
        print(f"  floor {f:g}: stable {y.stable_eecs[f]:.1f} EECs; relative: no AO "
              f"{y.no_ao_rel[f]:.3f}, LGS -4 {y.lgs_m4_rel[f]:.3f}, "
              f"NGS weighted {y.ngs_weighted_rel[f]:.3f}, NGS {y.ngs_rel[f]:.3f}")
    if r.single_visit is not None:
        v = r.single_visit
        print("  single-visit completeness (the lower case): stable "
              + ", ".join(f"{v.stable_eecs[f]:.1f}" for f in v.floors) + " EECs; LGS -4 "
              + ", ".join(f"{v.lgs_m4_rel[f]:.3f}" for f in v.floors))
    return 0
