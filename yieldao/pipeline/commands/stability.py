"""``yieldao stability``: the dynamic wavefront error each telescope tolerates (issue 30).

Thin layer over :func:`yieldao.pipeline.stability.run_stability`; writes
``stability.csv`` (relative yield vs open-loop RMS), ``stability_summary.csv`` (the
requirements), ``stability.md`` and ``stability.png``. The contrast maps and yields are
sweeps (local processes by default, or a Dask cluster with ``--scheduler tcp://...``);
finished tasks stay in ``OUT/contrast``, ``OUT/yields`` and the product store
``OUT/cache``, so an interrupted study resumes.
"""
from __future__ import annotations

from pathlib import Path

from ..._io import check_output_dir
from ..._pool import DEFAULT_SCHEDULER
from ..stability import run_stability, write_stability_outputs
from ..sweep import check_scheduler_reachable
from .args import (add_progress_argument, add_scheduler_arguments, final_out, float_list,
                   positive_int, str_list, telescope_name)
from ...defaults import (STABILITY_FLOOR, STABILITY_SCALES, STABILITY_SHAPES,
                         TELESCOPE_PRESETS, YieldParams)
from ...errors import InputError

COMMAND = "stability"
#: The outputs appear together or not at all (``yieldao._io.staged_output``).
STAGED_OUTPUT = True
HELP = ("the dynamic WFE (pm RMS of B- and C-shaped series) each telescope tolerates while "
        "keeping 90 % / 50 % of its own stable exoEarth yield, without AO, with NGS and "
        "with an LGS at V = -4")


def _telescope_list(text) -> list:
    return [telescope_name(t) for t in str_list(text)]


_telescope_list.__name__ = "list of telescopes"
_telescope_list.example = "luvoir-a,luvoir-b"


def add_arguments(p) -> None:
    p.add_argument("--telescopes", type=_telescope_list, default=list(TELESCOPE_PRESETS),
                   metavar="T1,T2",
                   help="comma list of presets or pupil FITS files (default: every preset; "
                        "a pupil file needs --set coronagraph.apodizer=...)")
    p.add_argument("--shapes", type=str_list, default=list(STABILITY_SHAPES), metavar="B,C",
                   help="series shapes scaled (default B,C)")
    p.add_argument("--scales", type=float_list, default=list(STABILITY_SCALES), metavar="K",
                   help="RMS scale factors k of the series (default 0.1,0.3,1,3: B 0.99-29.7 "
                        "pm, C 11.4-342 pm)")
    p.add_argument("--floor", type=float, default=STABILITY_FLOOR,
                   help="noise floor as a fraction of the raw contrast (default 0.1)")
    p.add_argument("--planets", type=positive_int, default=YieldParams.n_planets_per_star,
                   metavar="N",
                   help="EECs drawn per star (default 1000, the demo's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic series")
    add_scheduler_arguments(p, DEFAULT_SCHEDULER)
    p.add_argument("--cache", default=None, help="product store (default OUT/cache)")
    add_progress_argument(p)
    p.add_argument("--out", default="yieldao-out/stability", help="output folder")


def run(args, config) -> int:
    if not 0 < args.floor <= 1:
        raise InputError(f"--floor {args.floor:g} must be in (0, 1]")
    if args.cache:
        check_output_dir(args.cache, "--cache")
    if str(args.scheduler).startswith(("tcp://", "tls://")):
        check_scheduler_reachable(args.scheduler, args.scheduler_timeout)
    out = Path(args.out)
    root = final_out(args)          # finished tasks resume from here, not the staging
    study = run_stability(args.telescopes, args.shapes, args.scales, config, root,
                          floor=args.floor, n_planets_per_star=args.planets, seed=args.seed,
                          store=args.cache or str(root / "cache"), scheduler=args.scheduler,
                          n_workers=args.workers, progress=not args.no_progress,
                          connect_timeout_s=args.scheduler_timeout)
    text = write_stability_outputs(study, out)
    print(text, end="")
    print(f"wrote {root}/stability.csv, stability_summary.csv, stability.md, stability.png")
    return 0
