"""Geometry search for the 20 %-band APLCs of the off-axis HWO presets (``hwo-eac1-like``,
``hwo-37-hex``): Lyot stop, mask and LP settings that raise the core throughput while the
dark hole (3.5-12 lambda0/D, 20 % band, 9 wavelengths) still verifies at 2N.

The shipped HWO recipes (``design_default._off_axis_recipe``: LUVOIR-A's mask 3.82
lambda0/D, unobscured Lyot disc of 0.95 x the inscribed diameter, 64 x 64 cells, bound
1.8e-10) verify but give a core throughput of ~0.10 at 10 lambda0/D against 0.23 for
LUVOIR-B. Each trial here is one LP of
:func:`yieldao.coronagraph.apodizer_design.design_apodizer` on the preset's area-exact
pupil without struts ("xy" symmetry), starting from the preset's recipe
(:func:`yieldao.coronagraph.design_default.design_params`), followed by
:func:`yieldao.coronagraph.design_default.verify_design` (static dark-hole mean over 20 %,
9 wavelengths, at ``n`` px, at ``2n`` and at ``2n`` with the image sampled twice as
finely; core throughput in a 0.7 lambda0/D aperture at 10 lambda0/D, normalised by the
energy entering the telescope pupil, so Lyot stops of any size compare fairly). Every
trial appends one JSON line to the log.

    python studies/hwo_geometry_search.py --telescope hwo-eac1-like --log LOG.jsonl \\
        --trial "name=ref512,n=512" --trial "name=lyot85,n=512,lyot_out=0.85"
    python studies/hwo_geometry_search.py --telescope hwo-37-hex --log LOG.jsonl \\
        --trial "name=best,lyot_out=0.85,fpm_lod=3.82,iwa=1,save=1" --out DIR
    python studies/hwo_geometry_search.py --log LOG.jsonl --table     # summarise a log
    python studies/hwo_geometry_search.py --telescope hwo-eac1-like --diagnose
        # where the shipped design loses its light (pupil / Lyot stop / apodizer budget)

Trial keys: name (label), tel (preset, default ``--telescope``), lyot_out (Lyot-stop
outer diameter as a fraction of the preset's *inscribed* diameter; > 1 allowed), lyot_in
(inner obscuration, same reference), fpm_lod (mask radius in lambda0/D at band centre,
D = circumscribed) or fpm_mas, c (per-pixel bound), cells (apodizer cells across), n
(constraint pupil px; verification at n and 2n), obj ("peak" or "transmission"), gap
(gap padding of the design pupil), bw / nwl (design band and its wavelengths), iwa (1:
also the core-throughput curve and inner working angle on the sensitivity grid), save (1:
write the apodizer FITS into ``--out``).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from yieldao.coronagraph.apodizer import resample_area, write_apodizer
from yieldao.coronagraph.apodizer_design import design_apodizer
from yieldao.coronagraph.aplc import fpm_radius_lod, lyot_stop
from yieldao.coronagraph.design_default import (_throughput_curve, design_params,
                                                luvoir_pupil_transmission, verify_design)
from apodizer_design_search import parse_trial
from yieldao.defaults import MAS_PER_RAD, TELESCOPE_PRESETS

#: Trial keys that map directly onto CoronagraphParams fields.
_FIELDS = {"bw": ("design_bandwidth_fraction", float), "nwl": ("design_n_wavelengths", int),
           "c": ("design_contrast", float), "cells": ("design_apodizer_npix", int),
           "n": ("design_pupil_npix", int), "obj": ("design_objective", str),
           "gap": ("design_gap_padding", float), "fpm_mas": ("fpm_radius_mas", float)}




def trial_params(spec: dict, telescope: str):
    """(CoronagraphParams, TelescopeParams) of a trial: the preset's recipe with the
    trial's overrides. Lyot fractions are given relative to the inscribed diameter; the
    stop's reference diameter is raised to the array width when the stop is larger."""
    name = spec.get("tel", telescope)
    tel = TELESCOPE_PRESETS[name]
    params = design_params(f"{name}-20pct")
    kw = {_FIELDS[k][0]: _FIELDS[k][1](v) for k, v in spec.items() if k in _FIELDS}
    d_ins, d = tel.inscribed_diameter_m, tel.circumscribed_diameter_m
    lyot_out = float(spec.get("lyot_out", params.lyot_outer_fraction))
    lyot_in = float(spec.get("lyot_in", params.lyot_inner_fraction))
    ref = d_ins if lyot_out <= 1.0 else d
    kw.update(lyot_reference_diameter_m=ref, lyot_outer_fraction=lyot_out * d_ins / ref,
              lyot_inner_fraction=lyot_in * d_ins / ref)
    if "fpm_lod" in spec:
        kw["fpm_radius_mas"] = float(spec["fpm_lod"]) * params.band_center_m / d * MAS_PER_RAD
    return dataclasses.replace(params, **kw), tel


def budget(apodizer: np.ndarray, params, tel, n: int = 512) -> dict:
    """Where the light goes (fractions of the pupil's open area on an n-px grid): the
    pupil inside the Lyot stop, the apodized pupil, the apodized pupil inside the stop,
    and the unocculted peak (sum P A L)^2 / (N^2 sum P) -- the core throughput's scale."""
    pupil = luvoir_pupil_transmission(n, telescope=tel)
    apod = resample_area(apodizer, n)
    lyot = lyot_stop(n, params.lyot_inner_fraction, params.lyot_outer_fraction,
                     min(params.lyot_reference_diameter_m / tel.circumscribed_diameter_m, 1))
    s = pupil.sum()
    return {"pupil_in_lyot": float((pupil * lyot).sum() / s),
            "apodized": float((pupil * apod).sum() / s),
            "apodized_in_lyot": float((pupil * apod * lyot).sum() / s),
            "peak_clear_lyot": float((pupil * lyot).sum() ** 2 / (n ** 2 * s)),
            "peak_apodized": float((pupil * apod * lyot).sum() ** 2 / (n ** 2 * s))}


def run_trial(spec: dict, telescope: str, out: Path | None = None) -> dict:
    """One LP + verification at 2N; returns the log record."""
    params, tel = trial_params(spec, telescope)
    d_ins = tel.inscribed_diameter_m
    t0 = time.perf_counter()
    pupil = luvoir_pupil_transmission(params.design_pupil_npix, params.design_gap_padding,
                                      telescope=tel)
    design = design_apodizer(pupil, params, symmetry="xy",
                             diameter_m=tel.circumscribed_diameter_m)
    rec = {"trial": spec, "telescope": tel.name,
           "lyot_out_of_inscribed": params.lyot_outer_fraction
           * params.lyot_reference_diameter_m / d_ins,
           "lyot_in_of_inscribed": params.lyot_inner_fraction
           * params.lyot_reference_diameter_m / d_ins,
           "fpm_lod": fpm_radius_lod(params, tel.circumscribed_diameter_m),
           "overrides": {k: getattr(params, k) for k in (
               "lyot_inner_fraction", "lyot_outer_fraction", "lyot_reference_diameter_m",
               "fpm_radius_mas", "design_objective", "design_apodizer_npix",
               "design_pupil_npix", "design_gap_padding", "design_bandwidth_fraction",
               "design_n_wavelengths")},
           **{k: getattr(params, v[0]) for k, v in _FIELDS.items()},
           **design.record()}
    if design.transmission > 0:
        cells = design.apodizer.astype(np.float32).astype(float)     # as a FITS holds it
        t1 = time.perf_counter()
        rec["verification"] = verify_design(cells, params, params.design_pupil_npix,
                                            telescope=tel)
        rec["verify_time_s"] = round(time.perf_counter() - t1, 1)
        rec["budget"] = budget(cells, params, tel)
        if spec.get("iwa") == "1":
            curve = _throughput_curve(cells, params, tel)
            rec["iwa_lod"] = curve["iwa_lod"]
            rec["max_core_throughput"] = curve["max_core_throughput"]
            rec["throughput_curve"] = {"separation_lod": curve["separation_lod"],
                                       "core_throughput": curve["core_throughput"],
                                       "pupil_npix": curve["pupil_npix"]}
        if spec.get("save") == "1" and out is not None:
            v = rec["verification"]
            fname = out / f"aplc_apodizer_{spec.get('tel', telescope).replace('-', '_')}_" \
                          f"{spec.get('name', 'trial')}.fits"
            write_apodizer(fname, cells, {
                "MADE_BY": "studies/hwo_geometry_search.py", "TRIAL": json.dumps(spec),
                "TELESCOP": tel.name, "CONTRAST": params.design_contrast,
                "OBJECTIVE": params.design_objective, "CELLS": cells.shape[0],
                "N_PIX": params.design_pupil_npix, "LYOT_IN": params.lyot_inner_fraction,
                "LYOT_OUT": params.lyot_outer_fraction,
                "LYOT_REF": params.lyot_reference_diameter_m,
                "FPM_MAS": params.fpm_radius_mas, "MEAN": v["static_mean_n"],
                "MEAN_2N": v["static_mean_2n"], "CORE10": v["core_throughput_10lod"],
                "PASSED": v["passed"]})
            rec["file"] = str(fname)
    rec["wall_s"] = round(time.perf_counter() - t0, 1)
    return rec


def diagnose(telescope: str) -> dict:
    """Light budget of the shipped design of a preset (and LUVOIR-B's for comparison)."""
    from yieldao.coronagraph.apodizer import default_apodizer
    out = {}
    for name in dict.fromkeys((telescope, "luvoir-b")):
        params = design_params(f"{name}-20pct")
        out[name] = budget(default_apodizer(None, params), params, TELESCOPE_PRESETS[name])
    return out


def table(log: Path) -> str:
    """Markdown table of a log (one row per trial)."""
    lines = ["| telescope | trial | Lyot in / out (x D_ins) | mask [l/D] | bound | obj | cells | n "
             "| LP status | LP transm. | mean at N | mean at 2N | 2N, image x2 | passed "
             "| core thr. 10 l/D | IWA [l/D] | LP [s] | wall [s] |",
             "|" + "---|" * 18]
    for text in log.read_text().splitlines():
        r = json.loads(text)
        if "error" in r:
            lines.append(f"| {r.get('telescope', '')} | {r['trial'].get('name', '')} | "
                         f"error: {r['error']} |")
            continue
        v = r.get("verification")
        got = (f"{v['static_mean_n']:.3g} | {v['static_mean_2n']:.3g} | "
               f"{v['static_mean_2n_fine_image']:.3g} | {'yes' if v['passed'] else 'no'} | "
               f"{v['core_throughput_10lod']:.4f}") if v else "no light | | | no | 0"
        iwa = f"{r['iwa_lod']:.2f}" if "iwa_lod" in r else ""
        lines.append(f"| {r['telescope']} | {r['trial'].get('name', '')} | "
                     f"{r['lyot_in_of_inscribed']:.3f} / {r['lyot_out_of_inscribed']:.3f} | "
                     f"{r['fpm_lod']:.2f} | {r['c']:.2g} | {r['obj']} | {r['cells']} | {r['n']} | "
                     f"{r['status']} | {r['transmission']:.4f} | {got} | {iwa} | "
                     f"{r['solve_time_s']:.0f} | {r['wall_s']:.0f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--telescope", default="hwo-eac1-like",
                    choices=sorted(n for n in TELESCOPE_PRESETS if n != "luvoir-a"))
    ap.add_argument("--log", default="hwo_geometry_search_log.jsonl")
    ap.add_argument("--trial", action="append", default=[])
    ap.add_argument("--out", default=None, help="directory of the FITS of trials with save=1")
    ap.add_argument("--table", action="store_true", help="print the log as a table")
    ap.add_argument("--diagnose", action="store_true",
                    help="light budget of the shipped design (pupil, Lyot stop, apodizer)")
    args = ap.parse_args(argv)
    if args.diagnose:
        print(json.dumps(diagnose(args.telescope), indent=1))
    log = Path(args.log)
    out = Path(args.out) if args.out else log.parent
    if args.trial:
        log.parent.mkdir(parents=True, exist_ok=True)
        out.mkdir(parents=True, exist_ok=True)
    for text in args.trial:
        try:
            rec = run_trial(parse_trial(text), args.telescope, out)
        except Exception as exc:        # a failed LP is a result of the search too
            rec = {"trial": parse_trial(text), "telescope": args.telescope,
                   "error": f"{type(exc).__name__}: {exc}"}
        with log.open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        v = rec.get("verification") or {}
        print(args.telescope, text, "->", rec.get("error") or
              f"{rec['status']} T_lp={rec['transmission']:.4f} mean N/2N/2Nf="
              f"{v.get('static_mean_n', 0):.3g}/{v.get('static_mean_2n', 0):.3g}/"
              f"{v.get('static_mean_2n_fine_image', 0):.3g} passed={v.get('passed')} "
              f"core10={v.get('core_throughput_10lod', 0):.4f} iwa={rec.get('iwa_lod', '')} "
              f"LP={rec['solve_time_s']:.0f}s wall={rec['wall_s']}s", flush=True)
    if args.table or (not args.trial and not args.diagnose):
        print(table(log))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
