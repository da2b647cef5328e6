"""Ladder of yield assumptions: from the package defaults toward the AYO/LUVOIR convention,
one assumption at a time (cumulative), stable-telescope EEC yield at both noise floors,
their ratio (the paper: 34.1 / 30.1 = 1.13) and, with ``--contrast-no-ao``, the no-AO
relative yield (the paper: 0.053 / 0.249).

Why the package's stable yield differs from the paper's 30.1 / 34.1 ([P22] sec. 4.3,
``subsec:yield_performance``): each rung changes exactly **one**
:class:`~yieldao.defaults.YieldParams` field, from the value it has after the previous
rung to the value of the source in its ``source`` column, and re-optimises the stable
scenario (static contrast |E0|^2 only, so the result depends on the coronagraph behind
the map, not on its AO). The photometry is the map's (issue 10); the ladder sets
``allow_map_mismatch = True`` once, before the first rung (a no-op while band and area
are the map's), so that the collecting-area rung can override the map. Beside the
ladder (``SIDE``, each one field away from the package defaults): the single-visit
survey model and its independent-phase revisit credit, unequal revisit exposures (the
cost of the equal-exposure approximation) and a finer phase table.

Rungs (cumulative; the script prints each as ``field: old -> new``):

1. ``exozodi_distance``: "orbit" -> "projected": the exozodi surface brightness at the
   planet's projected separation, pyEDITH's convention (the package: [S14] eq. 8 at the
   orbit radius, as EXOSIMS's Stark zodi model).
2. ``noise_floor_reference``: "planet-core" -> "stellar-leakage": the 1-sigma floor as
   f / 5 of the stellar leakage counts in the aperture (EXOSIMS's ppFact) instead of a
   flux ratio f C / 5 in the planet's core.
3. ``collecting_area_m2``: the map's pupil (155.3 m^2, the 120 hexagons) -> 135 m^2, the
   LUVOIR-A area the package quotes from the LUVOIR final report [L19]. (The LUVOIR STDT
   exo-Earth characterisation DRM code below uses ``A_collect = 155.2`` m^2.)
4. ``optics_throughput``: 0.35 -> 0.3248, end-to-end optical throughput excluding the
   coronagraph masks and the detector QE at 550 nm: the "Optics T" of the 510-590 nm bin
   (centre 550 nm) of ``inputs/optical_throughput.txt`` in the LUVOIR STDT Final Report
   Habitable Exoplanet Characterisation DRM, https://github.com/jlustigy/luvoir_hec_drm
   (``scripts/spectroscopy.py``, ``default_luvoir(architecture="A", channel="vis")``
   multiplies it, as ``Tput_lam``, into the coronagraph throughput). The neighbouring
   bins, 450-520 and 580-670 nm, give 0.2995 and 0.2998: over the 20 % band (495-605 nm)
   the mean is ~0.31, so 0.3248 is the generous end.
5. ``quantum_efficiency``: 0.9 -> 0.675 = 0.9 x 0.75, "Detector QE * charge transfer
   term" of the same ``default_luvoir`` (LUVOIR-A and -B, all channels). Its dark current
   (3e-5 e/pix/s), read noise (0) and clock-induced charge (1.3e-3) are the package's
   [S19] values already, so the detector-noise rungs below are upper cases, not
   convention switches.
6. ``count_rule``: "detected" -> "characterisable": count only EECs whose 950 nm spectrum
   can be taken at their detection epoch (the paper counts detected EECs and budgets the
   characterisation, sec. 4.3).
7. ``dark_current_e_pix_s``: 3e-5 -> 0 (upper case).
8. ``cic_e_pix_frame``: 1.3e-3 -> 0 (upper case). Read noise is 0 already (no rung).
9. ``overhead_fixed_s``: 3600 -> 0 (upper case; package: 1 h per observation after
   [S19] sec. 2; the HWO-era AYO input writers use 8381.3 s).
10. ``overhead_multiplier``: 1.1 -> 1.0 (upper case; 1.1 is the AYO convention).
11. ``exclude_binaries_within_arcsec``: 10 -> 0 (upper case; [S19]/[L19] exclude
    companions closer than 10 arcsec).

Not a rung: the detection band. The map (and the default coronagraph design) is the 20 %
band the paper states, so ``detection_bandwidth_fraction`` already equals [P22]'s 20 %.

Sources: [P22] ../shared/reference/potier2022-ao-coronagraph.tex sec. 4.3 ("identical
assumptions to those listed in previous AYO studies", i.e. [S19]); [S19] Stark et al.
2019, JATIS 5, 024009 (arXiv:1904.11988); [S15] Stark et al. 2015, ApJ 808, 149; [L19]
LUVOIR final report (2019); LUVOIR HEC DRM: J. Lustig-Yaeger,
https://github.com/jlustigy/luvoir_hec_drm (commit d0cbce3), ``inputs/optical_throughput.txt``
and ``scripts/spectroscopy.py``. The optics-throughput and QE values of [S19]'s own tables
were not found in readable form here; the DRM code is the sourced stand-in.

    python studies/yield_ladder.py \\
        --contrast DEMO/contrast/contrast_C-predictive-100+1000Hz-64px.fits \\
        --contrast-no-ao DEMO/contrast/contrast_C-open-64px.fits \\
        --out studies/results [--planets 2000]

Writes ``yield_ladder.csv`` and ``yield_ladder.md`` into ``--out`` (atomically) and prints
the table.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from yieldao._io import atomic_path, file_sha256
from yieldao.defaults import YieldParams
from yieldao.pipeline.paper import PAPER as PAPER_NUMBERS

#: Set once before the first rung (not a rung): the ladder overrides the map's area.
BASE_CHANGES = {"allow_map_mismatch": True}

#: (rung name, {one YieldParams field: new value}, source). Cumulative, in this order.
LADDER = (
    ("package defaults (dynamic completeness, map photometry)", {}, "this package"),
    ("exozodi at the projected separation", {"exozodi_distance": "projected"},
     "pyEDITH (package: orbit radius, [S14] eq. 8, EXOSIMS)"),
    ("noise floor on the stellar leakage", {"noise_floor_reference": "stellar-leakage"},
     "EXOSIMS ppFact (package: flux ratio in the planet core)"),
    ("collecting area", {"collecting_area_m2": 135.0},
     "[L19] LUVOIR-A area as quoted by the package (map pupil 155.3 m^2; LUVOIR HEC DRM "
     "A_collect 155.2 m^2)"),
    ("optics throughput (excl. coronagraph, QE)", {"optics_throughput": 0.3248},
     "LUVOIR HEC DRM inputs/optical_throughput.txt, 510-590 nm 'Optics T'"),
    ("detector QE", {"quantum_efficiency": 0.675},
     "LUVOIR HEC DRM default_luvoir: qe = 0.9 x 0.75 (QE x charge transfer)"),
    ("count characterisable EECs only", {"count_rule": "characterisable"},
     "a stricter count (the paper counts detected EECs, sec. 4.3)"),
    ("no dark current", {"dark_current_e_pix_s": 0.0},
     "upper case (package and DRM: 3e-5 e/pix/s, [S19])"),
    ("no clock-induced charge", {"cic_e_pix_frame": 0.0},
     "upper case (package and DRM: 1.3e-3 e/pix/frame, [S19])"),
    ("no fixed overhead", {"overhead_fixed_s": 0.0},
     "upper case (package: 1 h per observation, [S19] sec. 2)"),
    ("no multiplicative overhead", {"overhead_multiplier": 1.0},
     "upper case (package: 1.1, the AYO value)"),
    ("binaries kept", {"exclude_binaries_within_arcsec": 0.0},
     "upper case (package: [S19]/[L19] exclude companions < 10 arcsec)"),
)
#: Beside the ladder: (name, {fields changed from the package defaults}, source).
SIDE = (
    ("single-visit completeness", {"survey_model": "single-visit"},
     "the lower case: six visits charged, only the first detects ([S14])"),
    ("single-visit, any of six visits at independent phases",
     {"survey_model": "single-visit", "detection_epochs": 6},
     "over-credits revisits less than an orbit apart"),
    ("revisit exposures 0.25-2x the first's", {"revisit_exposure_ratios": (0.25, 0.5, 1.0,
                                                                           2.0)},
     "what the equal-exposure approximation costs (AYO optimises each visit's exposure)"),
    ("48 phase samples per orbit", {"orbit_phase_samples": 48},
     "convergence of the phase table (default 24)"),
)
PAPER = {f: PAPER_NUMBERS[f"stable_yield_f{f:g}"][0] for f in (0.1, 0.5)}


def ladder_params(base: YieldParams):
    """The cumulative parameters of every rung: list of (name, changes, source, params,
    [(field, old, new)]). Each rung after the first changes exactly one field."""
    p = dataclasses.replace(base, **BASE_CHANGES)
    out = []
    for name, change, source in LADDER:
        diffs = [(k, getattr(p, k), v) for k, v in change.items()]
        p = dataclasses.replace(p, **change)
        out.append((name, change, source, p, diffs))
    return out


def side_params(base: YieldParams):
    """The rows beside the ladder, each changed from the package defaults only: list of
    (name, changes, source, params, [(field, old, new)])."""
    p0 = dataclasses.replace(base, **BASE_CHANGES)
    return [(name, change, source, dataclasses.replace(p0, **change),
             [(k, getattr(p0, k), v) for k, v in change.items()])
            for name, change, source in SIDE]


def _fmt(field: str, value, cmap) -> str:
    if value is None and field == "collecting_area_m2" and cmap is not None:
        return f"map's {cmap.collecting_area_m2:.1f}"
    return f"{value:g}" if isinstance(value, float) else repr(value)


def _change_text(diffs, cmap) -> str:
    return "; ".join(f"{k}: {_fmt(k, old, cmap)} -> {_fmt(k, new, cmap)}"
                     for k, old, new in diffs) or "(start)"


def _markdown(table, cmap, args, map_sha, total_s) -> str:
    no_ao = "noao_f0.5" in table
    cmd = (f"python studies/yield_ladder.py --contrast {args.contrast}"
           + (f" --contrast-no-ao {args.contrast_no_ao}" if args.contrast_no_ao else "")
           + f" --out {args.out} --planets {args.planets}")
    lines = [
        "# Yield ladder: package defaults -> AYO/LUVOIR convention (stable telescope)",
        "",
        f"Command: `{cmd}`",
        "",
        f"Map: `{cmap.label}` (sha256 {map_sha[:16]}), band {cmap.bandwidth_fraction:g}, "
        f"area {cmap.collecting_area_m2:.1f} m^2, unocculted peak "
        f"{cmap.peak_per_lod2:.4f} per (lambda/D)^2; the stable scenario uses its static "
        f"contrast only. {args.planets} EECs per star (package default 10000). Total "
        f"wall time {total_s:.0f} s (2 shared cores).",
        "",
        "Each rung changes one YieldParams field (cumulative); the rows below the paper's "
        "are each one change away from the package defaults. Sources: see the script's "
        "docstring.",
        "",
        "| rung | change (old -> new) | stable floor 1/2 | stable floor 1/10 | ratio 1/10 "
        "over 1/2 |" + (" no AO rel. 1/2 | no AO rel. 1/10 |" if no_ao else "")
        + " targets (1/10) | source |",
        "|---|---|---|---|---|" + ("---|---|" if no_ao else "") + "---|---|",
    ]

    def row(r):
        noao = (f" {r['noao_f0.5']:.3f} | {r['noao_f0.1']:.3f} |" if no_ao else "")
        return (f"| {r['rung']} | {r['change']} | {r['stable_f0.5']:.2f} | "
                f"{r['stable_f0.1']:.2f} | {r['stable_f0.1'] / r['stable_f0.5']:.3f} |{noao} "
                f"{int(r['targets_f0.1'])} | {r['source']} |")
    for _, r in table[~table.side].iterrows():
        lines.append(row(r))
    lines.append(f"| paper [P22] | | {PAPER[0.5]} | {PAPER[0.1]} | "
                 f"{PAPER[0.1] / PAPER[0.5]:.3f} |"
                 + (f" {PAPER_NUMBERS['noao_rel_f0.5'][0]} | "
                    f"{PAPER_NUMBERS['noao_rel_f0.1'][0]} |" if no_ao else "") + " | |")
    for _, r in table[table.side].iterrows():
        lines.append(row(r))
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contrast", required=True, help="ContrastMap FITS (AO map; the stable "
                    "scenario uses its static contrast and photometry)")
    ap.add_argument("--contrast-no-ao", default=None, help="the open-loop ContrastMap FITS "
                    "of the same coronagraph: adds the no-AO relative yield to every rung")
    ap.add_argument("--out", default="studies-out/ladder")
    ap.add_argument("--planets", type=int, default=2000)
    args = ap.parse_args()
    import pandas as pd

    from yieldao.contrast.fits_io import from_fits
    from yieldao.yields.catalog import load_catalog
    from yieldao.yields.scenarios import prepare, run_scenarios

    t_all = time.perf_counter()
    cmap = from_fits(args.contrast)
    noao = from_fits(args.contrast_no_ao) if args.contrast_no_ao else None
    map_sha = file_sha256(args.contrast)
    cat = load_catalog()
    base = dataclasses.replace(YieldParams(), n_planets_per_star=args.planets)
    rows = []
    scen = ("stable", "no-ao") if noao is not None else ("stable",)
    for side, rungs in ((False, ladder_params(base)), (True, side_params(base))):
        for name, _, source, p, diffs in rungs:
            t0 = time.perf_counter()
            setup = prepare(cmap, catalog=cat, no_ao_map=noao, params=p)
            res = run_scenarios(setup, scenarios=scen)
            row = {"rung": name, "change": _change_text(diffs, cmap), "source": source,
                   "side": side}
            for r in res:
                if r.scenario == "stable":
                    row[f"stable_f{r.floor_fraction:g}"] = r.yield_eecs
                    row[f"targets_f{r.floor_fraction:g}"] = r.n_targets
                else:
                    row[f"noao_f{r.floor_fraction:g}"] = r.relative_yield
            row["wall_s"] = time.perf_counter() - t0
            rows.append(row)
            print(f"{name} [{row['change']}]: " + ", ".join(
                f"floor {f:g} {row[f'stable_f{f:g}']:.2f} EECs" for f in p.noise_floor_fractions)
                + f" ({row['wall_s']:.0f} s)", flush=True)
    total = time.perf_counter() - t_all
    table = pd.DataFrame(rows)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "yield_ladder.csv") as tmp:
        table.to_csv(tmp, index=False)
    with atomic_path(out / "yield_ladder.md") as tmp:
        Path(tmp).write_text(_markdown(table, cmap, args, map_sha, total))
    print(f"\nmap: {cmap.label}; band {cmap.bandwidth_fraction:g}, area "
          f"{cmap.collecting_area_m2:.1f} m^2, unocculted peak {cmap.peak_per_lod2:.4f} "
          f"per (l/D)^2; {args.planets} EECs per star; {total:.0f} s")
    print(table[["rung", "change", "stable_f0.5", "stable_f0.1", "targets_f0.1"]].to_string(
        index=False, float_format=lambda x: f"{x:.2f}"))
    print(f"paper: {PAPER[0.5]} (floor 1/2), {PAPER[0.1]} (floor 1/10)")


if __name__ == "__main__":
    main()
