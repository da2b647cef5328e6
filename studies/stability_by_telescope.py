"""Beyond the paper (issue 30): the dynamic wavefront error each telescope tolerates.

The study of :mod:`yieldao.pipeline.stability` (the same as ``yieldao stability``): for
each telescope preset and each series shape (B, C: the synthetic families drawn on that
telescope's own segments with Table 1's variance fractions), the series is scaled by k and
contrast maps without AO and with predictive control (the telescope's own shipped APLC)
feed the yield engine; the requirement of each option (no AO, NGS, LGS at V = -4) is the
largest open-loop RMS [pm] at which the yield relative to the telescope's own stable yield
still reaches 90 % and 50 %.

    python studies/stability_by_telescope.py --out studies-out/stability_by_telescope \\
        --set loop.magnitude_step=1
    python studies/stability_by_telescope.py --telescopes luvoir-a,luvoir-b --shapes C

Writes ``stability_by_telescope.csv`` (relative yield vs RMS), ``..._summary.csv`` (the
requirements), a Markdown table and ``stability_by_telescope.png``.
"""
import argparse
from pathlib import Path

from yieldao.config import load_config
from yieldao.defaults import (STABILITY_FLOOR, STABILITY_SCALES, STABILITY_SHAPES,
                              TELESCOPE_PRESETS)
from yieldao.pipeline.stability import run_stability, write_stability_outputs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="studies-out/stability_by_telescope")
    ap.add_argument("--cache", default=None)
    ap.add_argument("--telescopes", default=",".join(TELESCOPE_PRESETS))
    ap.add_argument("--shapes", default=",".join(STABILITY_SHAPES))
    ap.add_argument("--scales", default=",".join(f"{k:g}" for k in STABILITY_SCALES),
                    help="RMS scale factors k")
    ap.add_argument("--floor", type=float, default=STABILITY_FLOOR)
    ap.add_argument("--planets", type=int, default=1000, help="EECs per star")
    ap.add_argument("--scheduler", default="auto",
                    help="auto, serial, processes or a Dask address tcp://host:port")
    ap.add_argument("--config", default=None)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = run_stability(args.telescopes.split(","), args.shapes.split(","),
                          [float(v) for v in args.scales.split(",")],
                          load_config(args.config, args.overrides), out, floor=args.floor,
                          n_planets_per_star=args.planets, scheduler=args.scheduler,
                          store=args.cache or str(out / "cache"))
    print(write_stability_outputs(study, out, "stability_by_telescope",
                                  f"Dynamic WFE each telescope tolerates (floor {args.floor:g})"),
          end="")
    return study.summary


if __name__ == "__main__":
    main()
