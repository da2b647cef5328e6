"""``report.md`` of the demo: each reproduced figure and table beside the paper's number."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import __version__
from .._io import atomic_path
from ..ao.rates import NOISE_MODELS
from ..coronagraph.apodizer import default_apodizer_record
from ..defaults import (STABILITY_FLOOR, STABILITY_MARGINS, TELESCOPE_PRESETS, TelescopeParams,
                        table1_dynamic_contrast, table1_rows)
from .paper import CLAIMS, PAPER, check_claim, tolerance_text
from .results import DemoResults, YieldSummary
from .stability import stability_markdown


def _fmt(v, spec="{:.3g}"):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "—"
    return spec.format(v)


def _row(label, ours, key, spec="{:.3g}"):
    paper, where = PAPER[key]
    return f"| {label} | {_fmt(ours, spec)} | {_fmt(paper, spec)} | {where} |"


def _yield_row(label, values, key, spec="{:.3f}", paper=None):
    """Row of the yield table: ours (``values``, keyed by floor fraction) at floors 1/2 and
    1/10, then the paper's from PAPER.

    PAPER holds either one value per floor (``key_f0.5``, ``key_f0.1``) or a single
    bound (``key``, e.g. the LGS recoveries), formatted with ``paper``.
    """
    ours = " | ".join(_fmt((values or {}).get(f), spec) for f in (0.5, 0.1))
    if paper is not None and "{" not in paper:
        ref = paper
    elif f"{key}_f0.5" in PAPER:
        ref = ", ".join(_fmt(PAPER[f"{key}_f{f}"][0], spec) for f in ("0.5", "0.1"))
    else:
        ref = paper.format(PAPER[key][0])
    return f"| {label} | {ours} | {ref} |"


def _coronagraph_sentence(c) -> str:
    """The band and the apodizer the contrast maps were computed with."""
    return (f"APLC apodizer `{c.apodizer}` over a {100 * c.bandwidth_fraction:.0f} % band at "
            f"{c.band_center_m * 1e9:.0f} nm ({c.n_wavelengths} wavelengths; paper: 20 %), "
            f"mask {c.fpm_radius_mas:g} mas, Lyot stop {100 * c.lyot_inner_fraction:.1f} % / "
            f"{100 * c.lyot_outer_fraction:.1f} % of {c.lyot_reference_diameter_m:g} m")


def _apodizer_text(c) -> str:
    """The default design in a paragraph: what it is, its measured figures, its geometry."""
    rec = default_apodizer_record(c)
    text = (f"Coronagraph: `{c.apodizer}`, an open-solver LP design of this package (grey, "
            "64 x 64 cells, constraints on a 1024-px area-exact pupil), not the LUVOIR-A "
            "design the paper used (FALCO/PROPER, binary, Gurobi-class optimisation); its "
            "throughput and static contrast change absolute yields.")
    if rec:
        v, b = rec["verification"], rec["band_11wl"]
        text += (f" Over the paper's 20 % band it gives a mean static dark-hole contrast of "
                 f"{v['static_mean_n']:.2g} on {v['pupil_npix']} px and "
                 f"{v['static_mean_2n']:.2g} on {2 * v['pupil_npix']} px (9 wavelengths; "
                 f"{b['mean_dark_hole_contrast']:.2g} at 11), a core throughput of "
                 f"{v['core_throughput_10lod']:.3f} at 10 lambda/D and an inner working angle "
                 f"of {rec['throughput_curve']['iwa_lod']:.2f} lambda/D.")
    if (abs(c.lyot_outer_fraction - 0.982) > 1e-6 or abs(c.lyot_inner_fraction - 0.12) > 1e-6
            or abs(c.fpm_radius_mas - 26.5) > 1e-6):
        text += (f" Its geometry (mask {c.fpm_radius_mas:g} mas, Lyot stop "
                 f"{100 * c.lyot_inner_fraction:.1f} % / {100 * c.lyot_outer_fraction:.1f} %) "
                 "differs from Table 2's (26.5 mas, 12 % / 98.2 %): with Table 2's geometry "
                 "the converged LP finds no usable design over 20 % (no light at the bound "
                 "that makes the dark hole; the design search, trial by trial, is "
                 "`yieldao/data/aplc_design_search.md`).")
    return text


def write_report(out: Path, res: DemoResults, table1, comparison, ycomp, config,
                 yconv=None, ycontrol=None, stability=None) -> Path:
    """Write ``out/report.md`` from the demo's results and tables, one section per stage
    (each a small function returning its lines)."""
    lines = (_header_lines(res, config) + _wavefront_lines(res.wavefront, table1)
             + _ao_lines(res.ao) + _coronagraph_section(config.coronagraph)
             + _contrast_lines(res.contrast, comparison, config)
             + _yield_lines(res, ycomp, config) + _convention_lines(res, yconv)
             + _control_lines(ycontrol) + _stability_lines(stability, res, config)
             + claims_section(res, config) + _DIFFERENCES + validation_lines(out))
    path = out / "report.md"
    with atomic_path(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n")
    return path


def _stability_lines(study, res: DemoResults, config) -> list:
    """The stability-by-telescope study (issue 30) when the demo ran it
    (``--stability``), with the demo telescope's C-shaped row at k = 1 beside the demo's
    own yields."""
    head = ["## Beyond the paper: the dynamic WFE each telescope tolerates", ""]
    if study is None:
        return head + ["Not run in this demo: `yieldao demo --stability` adds it (every "
                       "telescope preset, ~3.5 min more on 2 cores), or `yieldao stability` "
                       "runs it alone.", ""]
    t = study.table
    own = next((k for k, v in TELESCOPE_PRESETS.items() if v == config.telescope), None)
    row = t[(t.telescope == own) & (t["shape"] == "C") & np.isclose(t.rms_scale, 1.0)]
    lines = head + [stability_markdown(study), "![stability](stability/stability.png)", ""]
    y, f = res.yields, STABILITY_FLOOR
    if len(row) and f in y.no_ao_rel:
        r = row.iloc[0]
        lines += [f"The {own} C-shaped row at k = 1 is the demo's own C series (floor {f:g}): "
                  f"stable {r.stable_eecs:.1f} EECs (demo {y.stable_eecs[f]:.1f}), no AO "
                  f"{r['no AO']:.3f} (demo {y.no_ao_rel[f]:.3f}), NGS {r['NGS']:.3f} (demo "
                  f"{_fmt((y.ngs_rel or {}).get(f), '{:.3f}')}), LGS V = -4 "
                  f"{r['LGS V=-4']:.3f} (demo {y.lgs_m4_rel[f]:.3f})"
                  + (f"; the paper's LUVOIR-A values (section 4.3): stable "
                     f"{PAPER['stable_yield_f0.1'][0]:g} EECs (single-visit survey), no AO "
                     f"{PAPER['noao_rel_f0.1'][0]:g}, LGS V = -4 >= {PAPER['lgs_m4_rel'][0]:g}"
                     " (the yield section sets them beside ours)" if own == "luvoir-a" else "")
                  + ".", ""]
    return lines


def _telescope_banner(config) -> list:
    """For a demo run on another telescope than the paper's: its name, and that every
    paper number beside ours is LUVOIR-A's (reference, not a check)."""
    t = config.telescope
    if t == TelescopeParams():
        return []
    return [f"**Telescope: {t.name}** ({t.circumscribed_diameter_m:g} m circumscribed, "
            f"{t.inscribed_diameter_m:g} m inscribed, {t.n_segments} segments; {t.source}). "
            "The paper's numbers beside ours are LUVOIR-A's: they are shown for reference, "
            "and a pass or fail against them is not a check of this telescope.", ""]


def _header_lines(res: DemoResults, config) -> list:
    s = res.settings
    return [
        "# yieldao demo report",
        "",
        *_telescope_banner(config),
        f"yieldao {__version__}; wall time {res.wall_time_s:.0f} s "
        f"(stage ends after: " + ", ".join(f"{k} {v:.0f} s" for k, v in res.stage_times_s.items())
        + "; independent pieces of the stages run together on a process pool). Synthetic series (seed "
        f"{s['seed']}), {_coronagraph_sentence(config.coronagraph)}, ExoCat-1 catalogue. "
        f"Reduced sizes: {s['n_planets_per_star']} EECs per star, LGS yield sweep every "
        f"{s['yield_magnitude_step']:g} mag (`yieldao demo --full` for 10^4 and 0.5).",
        "",
    ]


def _wavefront_lines(w, table1) -> list:
    """Table 1 and Figs. 1-2 (section 2)."""
    lines = [
        "## Wavefront (Table 1, Figs. 1-2)",
        "",
        "![modes B](fig1_modes_B.png) ![PSD B](fig2_psd_B.png)",
        "",
        "| quantity | yieldao | paper | where |",
        "|---|---|---|---|",
        _row("B: first 3 modes [% var]", w.first3_pct["B"], "B_first3_pct"),
        _row("B: first 8 modes [% var]", w.first8_pct["B"], "B_first8_pct"),
        _row("B: 16.5 Hz line [% var]", w.B_line_16p5_pct, "B_line_16p5_pct"),
        _row("random: 10 modes [% var]", w.random_10_pct, "random_10_pct"),
        _row("random: 40 modes [% var]", w.random_40_pct, "random_40_pct"),
        "",
        "Per-mode table (`table1_modes.csv`), RMS in pm and % of variance:",
        "",
        "| series | mode | RMS pm | % var | PSD slope | peaks |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in table1[table1.series.isin(["A", "B", "C"])].iterrows():
        lines.append(f"| {r.series} | {r['mode']} | {r.opd_rms_pm:.2f} | {r.var_pct:.1f} | "
                     f"{r.psd_slope:.2f} | {r.main_peaks} |")
    return lines


def _ao_lines(ao) -> list:
    """Figs. 6-8: AO on series B (section 4.1)."""
    return [
        "",
        "## AO on series B (Figs. 6-8), Zernike WFS 64 px with the apodizer",
        "",
        "![transfer](fig6_transfer_functions.png)",
        "![residuals](fig7_residuals_vs_magnitude_B.png)",
        "![psd](fig8_psd_before_after_B_V3.png)",
        "",
        "| quantity | yieldao | paper | where |",
        "|---|---|---|---|",
        _row("integrator 1 kHz helps for V <", ao.B_integrator_helps_below_V,
             "B_integrator_helps_below_V"),
        _row("integrator 1 kHz halves sigma at V", ao.B_integrator_halves_at_V,
             "B_integrator_halves_at_V"),
        _row("predictive 100 Hz helps for V <", ao.B_predictive_helps_below_V,
             "B_predictive_helps_below_V"),
        "",
        "Total residual [pm] at V = -4 / 0 / 5: integrator 1 kHz "
        + _at(ao.B_integrator_sigma_pm) + "; predictive 100 Hz " + _at(ao.B_predictive_sigma_pm)
        + "; LQG (Kalman) 1 kHz, the reference of Fig. 7 (beyond the paper) "
        + _at(ao.B_lqg_sigma_pm) + ".",
        "",
        "WFS noise propagation diag((G^T G)^-1) over the ideal sensor's, modes 1-8: "
        + ", ".join(f"{v:.1f}" for v in ao.B_wfs_noise_ratio_to_ideal[:8]) + ".",
        "",
    ]


def _contrast_lines(c, comparison, config) -> list:
    """Figs. 10, 12, 13 and the A/B/C comparison (section 4.2)."""
    lines = [
        "## Contrast (Figs. 10, 12, 13)",
        "",
        "![fig10](contrast/fig10_contrast_vs_magnitude.png)",
        "![fig12](contrast/fig12_npix_rate_sweep.png)",
        "![fig13](contrast/fig13_random_segments.png)",
        "",
        "| quantity | yieldao | paper | where |",
        "|---|---|---|---|",
        f"| static dark-hole contrast |E0|^2 | {_fmt(c.static_contrast)} | — | "
        f"`{config.coronagraph.apodizer}`, {100 * config.coronagraph.bandwidth_fraction:.0f} "
        "% band |",
        _row("B open-loop dynamic contrast", c.B_openloop_dynamic, "B_openloop_dynamic"),
        _row("B open-loop mean intensity", c.B_mean_intensity, "B_mean_intensity"),
        _row("C predictive, V = 5, 128 px, 100 Hz", c.C_V5_128px_100Hz, "C_V5_128px_100Hz"),
        _row("C residual at V = 0 [pm]", c.C_sigma_V0_pm, "C_sigma_V0_pm"),
        _row("C contrast gain at V = 0", c.C_contrast_gain_V0, "C_contrast_gain_V0"),
        f"| random segments: residual at V = -4 [pm] | {_fmt(c.random_sigma_Vm4_pm)} | "
        f"\"not sufficiently corrected\" | section 4.4.2 (open loop "
        f"{_fmt(c.random_openloop_pm)} pm) |",
        "",
        "Comparison of A/B/C at 64 px, best of 100 Hz / 1 kHz (`comparison_ABC.csv`):",
        "",
        "| series | controller | V | residual pm | open-loop pm | dark-hole contrast |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in comparison.iterrows():
        lines.append(f"| {r.series} | {r.controller} | {r.magnitude:g} | "
                     f"{r.residual_rms_pm:.2f} | {r.open_loop_rms_pm:.2f} | "
                     f"{r.dark_hole_mean_contrast:.3g} |")
    return lines


def _yield_lines(res: DemoResults, ycomp, config) -> list:
    """Fig. 11, the single-visit case and the A/B/C yields (section 4.3)."""
    y = res.yields
    lines = [
        "",
        "## Yield on series C with predictive control (Fig. 11)",
        "",
        _survey_sentence(y, config),
        "",
        "![fig11](fig11_relative_yield_vs_lgs_magnitude.png)",
        "",
        "| quantity | yieldao (floor 1/2) | yieldao (floor 1/10) | paper (1/2, 1/10) |",
        "|---|---|---|---|",
    ] + _yield_rows(y) + [
        "",
        "Tables: `yields/summary_C_predictive.csv`, `yields/allocations_C_predictive.csv`, "
        "`yields/ngs_weighting_table.csv`, `yields/catalogue_yield_table.csv`.",
    ]
    if res.single_visit is not None:
        v = res.single_visit
        lines += ["", "**Single-visit completeness** (the lower case, `yields.survey_model = "
                  "\"single-visit\"`): the same map, six visits charged per star and only "
                  "the first can detect (Stark et al. 2014's single-visit completeness). "
                  "Table `yields/summary_C_predictive_single_visit.csv`.", "",
                  "| quantity | yieldao (floor 1/2) | yieldao (floor 1/10) | paper (1/2, 1/10) |",
                  "|---|---|---|---|"] + _yield_rows(v)
    if ycomp is not None:
        cols = [c for c in ycomp.columns if c.startswith("lgs_")]
        n_ab = res.settings.get("convention_planets_per_star") or res.settings.get(
            "n_planets_per_star")
        lines += ["", "Relative yields of A/B/C with predictive control "
                  f"({n_ab} EECs per star; `yields/comparison_ABC_yields.csv`):", "",
                  "| series | floor | stable EECs | no AO | NGS | " + " | ".join(
                      c.replace("_rel", "").replace("lgs_", "LGS ") for c in cols) + " |",
                  "|---|---|---|---|---|" + "---|" * len(cols)]
        for _, r in ycomp.iterrows():
            lines.append(f"| {r.series} | {r.floor_fraction:g} | {r.stable_eecs:.1f} | "
                         f"{r.no_ao_rel:.3f} | {r.ngs_rel:.3f} | "
                         + " | ".join(f"{r[c]:.3f}" for c in cols) + " |")
    return lines


#: The report's closing section: why the numbers differ from the paper.
_DIFFERENCES = ["", "## Why the numbers differ from the paper", "",
                "* The LM series are not public: the synthetic series reproduce Table 1's RMS and "
                "% variance, but their spatial modes (hence |dE_i|^2 and the WFS matrix) are "
                "stand-ins; the contrast sensitivity of B's modes 1 and 3 is about half the "
                "paper's (dark-hole mean; the RMS matches).",
                "* Coronagraph: an LP design of this package, not the paper's; its geometry, "
                "verification and why it differs from Table 2 are in the section "
                "'Coronagraph (section 2.3, Table 2)' above.",
                "* Yields: AYO-style engine of this package (Stark et al. 2014-2019 assumptions; "
                "see `yieldao.yields`), ExoCat-1 catalogue, reduced Monte-Carlo sizes. The "
                "photometry (band, collecting area, core and sky throughput, the unocculted "
                "coronagraphic peak that normalises the raw contrast) is the contrast map's "
                "own; the survey model is stated above the yield table (the single-visit "
                "lower case is the second yield table)."]


def _convention_lines(res: DemoResults, yconv) -> list:
    """The measured causes of the yield differences to the paper: each AYO convention
    switched alone (:data:`yieldao.pipeline.demo.CONVENTION_STEPS`)."""
    if yconv is None or yconv.empty:
        return []
    n = res.settings.get("convention_planets_per_star")
    base = yconv.iloc[0]
    lines = ["", "### Why the yields differ from the paper (measured)", "",
             f"Each row switches one convention from the package defaults (stable telescope, "
             f"no AO and LGS V = -4, series C; {n} EECs per star, the defaults re-run at that "
             f"size for a "
             f"like-for-like comparison; `yields/conventions_stable_noao.csv`; the cumulative "
             f"ladder with the detector and overhead upper cases is "
             f"`studies/yield_ladder.py`).", "",
             "| convention | change | stable 1/2 | stable 1/10 | ratio 1/10 over 1/2 | "
             "no AO 1/2 | no AO 1/10 | LGS -4 1/2 | LGS -4 1/10 |",
             "|---|---|---|---|---|---|---|---|---|"]

    def cell(r, key):
        v = r.get(key)
        return "—" if v is None or v != v else f"{v:.3f}"
    for _, r in yconv.iterrows():
        lines.append(f"| {r.convention} | {r.change} | {r['stable_f0.5']:.1f} | "
                     f"{r['stable_f0.1']:.1f} | {r['stable_f0.1'] / r['stable_f0.5']:.3f} | "
                     f"{r['noao_rel_f0.5']:.3f} | {r['noao_rel_f0.1']:.3f} | "
                     f"{cell(r, 'lgs_-4_rel_f0.5')} | {cell(r, 'lgs_-4_rel_f0.1')} |")
    p5, p1 = PAPER["stable_yield_f0.5"][0], PAPER["stable_yield_f0.1"][0]
    lines.append(f"| paper | | {p5} | {p1} | {p1 / p5:.3f} | "
                 f"{PAPER['noao_rel_f0.5'][0]} | {PAPER['noao_rel_f0.1'][0]} | "
                 f">= {PAPER['lgs_m4_rel'][0]} | >= {PAPER['lgs_m4_rel'][0]} |")
    rel = {r.convention: r for _, r in yconv.iterrows()}
    single = rel.get("single-visit completeness")
    char = rel.get("count characterisable EECs only")
    text = []
    if single is not None:
        text.append(f"* **Survey model**: revisits on the orbits detect "
                    f"{base['stable_f0.5'] / single['stable_f0.5']:.2f}x the single-visit "
                    "count in the same two years (a planet inside the IWA or at an unfavourable "
                    "phase at one visit is seen at a later one); "
                    + (f"the paper's {p5} lies below both, so the survey model is not what "
                       "makes ours higher." if single["stable_f0.5"] > p5 else
                       f"the paper's {p5} lies between the two."))
    if char is not None:
        text.append(f"* **Floor sensitivity**: the paper's two floors differ by "
                    f"{p1 / p5:.2f}x ('the yield is mainly limited by the attainable noise "
                    f"floor'); ours by {base['stable_f0.1'] / base['stable_f0.5']:.2f}x. "
                    f"Counting only characterisable EECs gives "
                    f"{char['stable_f0.1'] / char['stable_f0.5']:.2f}x: the 950 nm spectrum "
                    "(IWA 1.7x larger in arcsec, S/N 10 at R = 70) is where the floor binds.")
    noao = [(r.convention, r["noao_rel_f0.5"], r["noao_rel_f0.1"]) for _, r in yconv.iterrows()]
    lo5, hi5 = min(v[1] for v in noao), max(v[1] for v in noao)
    lo1, hi1 = min(v[2] for v in noao), max(v[2] for v in noao)
    text.append(f"* **No AO** (paper {PAPER['noao_rel_f0.5'][0]} / "
                f"{PAPER['noao_rel_f0.1'][0]}): the conventions above span {lo5:.3f}-{hi5:.3f} "
                f"at floor 1/2 and {lo1:.3f}-{hi1:.3f} at 1/10, so no single one explains "
                "the pair: the relative loss is set by the open-loop contrast of series C "
                "through this coronagraph (its synthetic modes and their sensitivities are "
                "stand-ins for the paper's), against which the floor and the survey act.")
    marg = rel.get("AO with the package's stability margins")
    if marg is not None:
        c = res.contrast
        text.append(f"* **AO constraints**: the default is the paper's (coefficient box and "
                    f"closed-loop stability, section 4.1.2), each controller scored with the "
                    f"exact sampled-data model too (`loop.exact_check_tolerance`). With the "
                    f"package's margins (GM >= {STABILITY_MARGINS[0]:g}, PM >= "
                    f"{STABILITY_MARGINS[1]:g} deg) C predictive gives "
                    f"{marg['C_sigma_V-4_pm']:.1f} / {marg['C_sigma_V0_pm']:.1f} pm at V = -4 "
                    f"/ 0 (default {_fmt(c.C_sigma_Vm4_pm)} / {_fmt(c.C_pred_sigma_V0_pm)} pm; "
                    f"paper 10 / 30) and LGS V = -4 relative yields "
                    f"{marg['lgs_-4_rel_f0.5']:.3f} / {marg['lgs_-4_rel_f0.1']:.3f} (default "
                    f"{base['lgs_-4_rel_f0.5']:.3f} / {base['lgs_-4_rel_f0.1']:.3f}, same size).")
    y = res.yields
    if y.ngs_paper_sample_rel is not None and y.ngs_weighted_rel is not None:
        text.append(f"* **NGS weighted** (paper {PAPER['ngs_weighted_f0.5'][0]} / "
                    f"{PAPER['ngs_weighted_f0.1'][0]}): with this target list "
                    f"{y.ngs_weighted_rel[0.5]:.3f} / {y.ngs_weighted_rel[0.1]:.3f}; with the "
                    f"sample the paper states (ten V = 3, ninety V = 5) "
                    f"{y.ngs_paper_sample_rel[0.5]:.3f} / {y.ngs_paper_sample_rel[0.1]:.3f}: "
                    "the method is the paper's, the weights are the target list's "
                    "(`yields/ngs_weighting_table.csv`).")
    text.append("* **Coronagraph**: the default design (core throughput 0.229 at 10 lambda/D, "
                "IWA 4.05 lambda/D; section 'Coronagraph') is not the paper's, whose "
                "Table 2 geometry has no usable 20 % design here; a higher throughput raises "
                "every stable yield.")
    return lines + [""] + text


def _control_lines(ctrl) -> list:
    """What better control buys (beyond the paper): series C under the p = q = 2
    predictive controller, LQG and the bound (:func:`yieldao.pipeline.demo.better_control`)."""
    if ctrl is None or ctrl.empty:
        return []
    lines = ["", "### What better control buys (series C, beyond the paper)", "",
             "![better control](fig_better_control_C.png)", "",
             "The paper's controller (p = q = 2 predictive), the Kalman controller (LQG, "
             "`yieldao.ao.lqg`) and the minimum residual of any causal linear controller "
             "(bound, exact sampled-data model; a reference, not a controller), each through "
             "the same coronagraph and survey (`yields/better_control_C.csv`; the "
             "conventions table's size).", "",
             "| controller | sigma V = -4 / 0 [pm] | contrast V = -4 / 0 | LGS -4 (1/2, 1/10) "
             "| LGS 0 (1/2, 1/10) | NGS weighted (1/2, 1/10) |", "|---|---|---|---|---|---|"]
    for _, r in ctrl.iterrows():
        lines.append(f"| {r.controller} | {r['sigma_V-4_pm']:.1f} / {r['sigma_V0_pm']:.1f} | "
                     f"{r['contrast_V-4']:.3g} / {r['contrast_V0']:.3g} | "
                     f"{r['lgs_-4_rel_f0.5']:.3f}, {r['lgs_-4_rel_f0.1']:.3f} | "
                     f"{r['lgs_0_rel_f0.5']:.3f}, {r['lgs_0_rel_f0.1']:.3f} | "
                     f"{r['ngs_weighted_rel_f0.5']:.3f}, {r['ngs_weighted_rel_f0.1']:.3f} |")
    first, best = ctrl.iloc[0], ctrl.iloc[-1]
    lines += ["", f"The best any linear controller can do lifts the NGS-weighted yield from "
              f"{first['ngs_weighted_rel_f0.1']:.3f} to {best['ngs_weighted_rel_f0.1']:.3f} "
              f"(floor 1/10) and LGS V = 0 from {first['lgs_0_rel_f0.1']:.3f} to "
              f"{best['lgs_0_rel_f0.1']:.3f}: the headroom a better controller can buy."]
    return lines


def _survey_sentence(y: YieldSummary, config) -> str:
    """Which completeness model and which conventions the yield table used."""
    p = config.yields
    if y.survey_model == "dynamic":
        model = (f"**Survey model: dynamic completeness** (`yields.survey_model`): each "
                 f"Monte Carlo EEC is followed on its Keplerian orbit and counts at its first "
                 f"detection; per star the optimiser chooses {p.min_visits}-{p.max_visits} "
                 f"visits, their delay ({', '.join(f'{d:g}' for d in p.revisit_delays_yr)} "
                 f"yr, all within {p.survey_span_yr:g} yr) and the exposure per visit "
                 "(Stark et al. 2015); characterisation is charged at the epoch of detection.")
    else:
        model = ("**Survey model: single-visit completeness** (`yields.survey_model`): "
                 f"{p.min_visits} visits charged, only the first can detect.")
    area = ("the map's collecting area" if p.collecting_area_m2 is None
            else f"{p.collecting_area_m2:g} m^2")
    return (model + f" Conventions (`yields.*`): exozodi at the {p.exozodi_distance} "
            f"distance (`exozodi_distance`), the {p.noise_floor_sigma:g}-sigma floor f x raw "
            f"contrast referenced to the {p.noise_floor_reference} "
            f"(`noise_floor_reference`), counting {p.count_rule} EECs (`count_rule`); "
            f"throughput {p.optics_throughput:g}, QE {p.quantum_efficiency:g}, {area}.")


def _at(sigma_pm: dict, magnitudes=(-4.0, 0.0, 5.0)) -> str:
    """``a / b / c`` of a per-magnitude mapping at ``magnitudes``."""
    return " / ".join(_fmt(sigma_pm.get(v)) for v in magnitudes)


def _yield_rows(y: YieldSummary) -> list:
    rows = [_yield_row("stable telescope [EECs]", y.stable_eecs, "stable_yield", "{:.1f}"),
            _yield_row("relative yield, no AO", y.no_ao_rel, "noao_rel"),
            _yield_row("relative yield, LGS V = -4", y.lgs_m4_rel, "lgs_m4_rel",
                       paper=">= {:.3f}"),
            _yield_row("relative yield, LGS V = 0", y.lgs_0_rel, "lgs_0_rel",
                       paper=">= {:.3f} (V < 0)")]
    if y.ngs_weighted_rel is not None:
        rows.append(_yield_row("relative yield, NGS weighted (this target list)",
                               y.ngs_weighted_rel, "ngs_weighted"))
    if y.ngs_paper_sample_rel is not None:
        rows.append(_yield_row("relative yield, NGS weighted (paper's sample: 10 x V = 3, "
                               "90 x V = 5)", y.ngs_paper_sample_rel, "ngs_paper_sample"))
    if y.ngs_rel is not None:
        rows.append(_yield_row("relative yield, NGS per star", y.ngs_rel, "ngs",
                               paper="(future work in the paper)"))
    return rows


def claims_rows(r: DemoResults) -> list:
    """(label, where, paper, ours, tolerance, status) for every entry of CLAIMS; status is
    "pass", "fail" or "—" (no number)."""
    rows = []
    flat = r.to_dict()
    for key, label, kind, tol in CLAIMS:
        paper, where = PAPER[key]
        ours = flat.get(key)
        ok = check_claim(kind, ours, paper, tol)
        rows.append((label, where, paper, ours, tolerance_text(kind, tol),
                     "—" if ok is None else ("pass" if ok else "FAIL")))
    return rows


def claims_section(r: DemoResults, config) -> list:
    """Claims table (issue 11) and the measured conflicts between statements."""
    rows = claims_rows(r)
    ao, c = r.ao, r.contrast
    n_pass = sum(r[-1] == "pass" for r in rows)
    lines = ["", "## The paper's quantitative AO / contrast claims", "",
             *_telescope_banner(config),
             f"Defaults: no high-pass on the series (`series.highpass_hz` = "
             f"{config.series.highpass_hz:g}), PSD above the data Nyquist "
             f"`loop.psd_extrapolation` = {config.loop.psd_extrapolation}, WFS model "
             f"`wfs.noise_model` = {config.wfs.noise_model}. {n_pass} of {len(rows)} pass.",
             "", "| claim | paper | yieldao | tolerance | status | where |",
             "|---|---|---|---|---|---|"]
    for label, where, paper, ours, tol, status in rows:
        lines.append(f"| {label} | {_fmt(paper)} | {_fmt(ours)} | {tol} | {status} | {where} |")
    # --- conflicts, measured
    t1 = table1_dynamic_contrast("B")
    v0, vm4 = c.C_pred_sigma_V0_pm, c.C_sigma_Vm4_pm
    b0, bm4 = c.C_bound_sigma_V0_pm, c.C_bound_sigma_Vm4_pm
    lines += ["", "Statements that cannot all hold under one model (measured):", "",
              f"* **B open loop**: Table 1 alone gives sum (sigma_i/10 pm)^2 |dE_i|^2 = "
              f"{t1:.3g} for B's ten modes, against {PAPER['B_openloop_dynamic'][0]:.3g} in "
              f"section 4.2 (yieldao: {_fmt(c.B_openloop_dynamic)}): the text's "
              "number needs ~2x the sensitivities of Table 1.",
              f"* **C at V = 0 and V = -4**: 30 pm -> 10 pm is a {(30 / 10) ** 2:.0f}x variance "
              f"drop for {10 ** 1.6:.0f}x more flux. yieldao predictive: {_fmt(v0)} -> "
              f"{_fmt(vm4)} pm ({_fmt(None if not (v0 and vm4) else (v0 / vm4) ** 2)}x); even "
              f"the minimum variance of any linear controller (bound): {_fmt(b0)} -> "
              f"{_fmt(bm4)} pm ({_fmt(None if not (b0 and bm4) else (b0 / bm4) ** 2)}x) "
              "-- the servo error and the uncontrolled modes do not scale with flux. Over "
              "the synthetic C family (line share, continuum slope, damping, line "
              "frequencies within 1-16 Hz, 1 Hz high-pass; `studies/c_series_scan.py`) the "
              "ratio stays <= 1.9 wherever V = -4 <= 12.5 pm; the paper's pair is the "
              "default series with 4x the noise variance of eq. 32 (13.7 / 30.1 pm).",
              _v5_sentence(c),
              _truncation_sentence(r),
              _table1_sentence(c),
              _random_sentence(r.wavefront),
              f"* **B integrator**: 'helps for V < 1' and 'halves sigma at V = -2.3' are "
              f"3.3 mag apart; yieldao {_fmt(ao.B_integrator_helps_below_V)} and "
              f"{_fmt(ao.B_integrator_halves_at_V)} "
              "(the gap is set by the PSD shape, not by the noise level, which shifts both).",
              ]
    rs = r.rate_study
    if rs:
        lines += ["", "### Loop rate: which noise model makes 100 Hz best for V >= 3", "",
                  "Series C, predictive, 64 px, Zernike WFS: faintest V at which 1 kHz still "
                  "beats 100 Hz (paper: 1 kHz only for V < 3). The paper's noise PSD "
                  "2T(S/N)^-2 makes photon noise 2/F independent of T, so only read noise "
                  "or a noise PSD proportional to 1/T can favour the slow loop.", "",
                  "| noise model | crossover V (1 kHz better below) |", "|---|---|"]
        for name, desc in NOISE_MODELS.items():
            got = rs.get(name)
            lines.append(f"| {desc} | {_fmt(None if got is None else got.crossover_V)} |")
        lines += ["", "The package keeps the paper's stated equations (photon + 1 e- read "
                  "noise, `wfs.read_noise_e`): the 1/T model is what reproduces the paper's "
                  "crossover, but the paper writes N = 2T(S/N)^-2; scale the noise yourself "
                  "(`yieldao.ao.rates`) to follow the text instead of the equation."]
    if r.sensors:
        lines += ["", "### Which WFS model reproduces more of the paper's AO claims", "",
                  "The paper's text assumes the beta = 1 ideal Zernike sensor (section 3.2); "
                  "the package's default models the Zernike sensor through the apodizer "
                  "(appendix). B integrator 1 kHz and C predictive (best of 100 Hz / 1 kHz), "
                  "64 px:", "",
                  "| WFS model | B helps for V < | B halves sigma at V | C at V = 0 [pm] | "
                  "C at V = -4 [pm] |", "|---|---|---|---|---|",
                  "| paper | " + " | ".join(_fmt(PAPER[k][0]) for k in (
                      "B_integrator_helps_below_V", "B_integrator_halves_at_V",
                      "C_sigma_V0_pm", "C_sigma_Vm4_pm")) + " |"]
        for kind, v in r.sensors.items():
            name = kind + (" (default)" if v.is_default else "")
            lines.append(f"| {name} | {_fmt(v.B_integrator_helps_below_V)} | "
                         f"{_fmt(v.B_integrator_halves_at_V)} | {_fmt(v.C_sigma_V0_pm)} | "
                         f"{_fmt(v.C_sigma_Vm4_pm)} |")
    bb = ao.B_bound_sigma_pm
    if bb:
        lines += ["", "Best possible linear controller (bound, exact sampled-data model, "
                  "no margins) on B, total residual [pm] at V = -4 / 0 / 5: 1 kHz "
                  + _at(bb.get(1000.0, {})) + "; 100 Hz " + _at(bb.get(100.0, {}))
                  + f". C contrast gain at V = 0 with the bound: "
                  f"{_fmt(c.C_bound_contrast_gain_V0)} (predictive "
                  f"{_fmt(c.C_contrast_gain_V0)})."]
    return lines


def _coronagraph_section(c) -> list:
    """The default APLC beside Table 2's geometry, with its verification at 2N (issue 25)."""
    rec = default_apodizer_record(c)
    lines = ["## Coronagraph (section 2.3, Table 2)", "",
             "| | yieldao default | paper (Table 2, section 2.3) |", "|---|---|---|",
             f"| occulting mask | {c.fpm_radius_mas:g} mas "
             f"({rec.get('fpm_radius_lod', float('nan')):.2f} lambda/D) | 26.5 mas (3.50 "
             "lambda/D) |",
             f"| Lyot stop (of {c.lyot_reference_diameter_m:g} m) | "
             f"{100 * c.lyot_inner_fraction:.1f} % / {100 * c.lyot_outer_fraction:.1f} % | "
             "12 % / 98.2 % |",
             f"| band | {100 * c.bandwidth_fraction:.0f} % at {c.band_center_m * 1e9:.0f} nm "
             f"({c.n_wavelengths} wavelengths) | 20 % at 550 nm |",
             "| dark hole | 3.5-12 lambda/D | 3.5-12 lambda/D |"]
    if rec:
        v, t = rec["verification"], rec["throughput_curve"]
        lines += [f"| static dark-hole mean, {v['pupil_npix']} / {2 * v['pupil_npix']} px | "
                  f"{v['static_mean_n']:.3g} / {v['static_mean_2n']:.3g} | — |",
                  f"| core throughput at 10 lambda/D (0.7 lambda/D aperture) | "
                  f"{v['core_throughput_10lod']:.3f} | — |",
                  f"| inner working angle (half the maximum core throughput) | "
                  f"{t['iwa_lod']:.2f} lambda/D | — |",
                  f"| LP design time (G + solve, 2 cores) | {rec['lp']['build_time_s']:.0f} + "
                  f"{rec['lp']['solve_time_s']:.0f} s | — |"]
    lines += ["", _apodizer_text(c), ""]
    return lines


def _truncation_sentence(r) -> str:
    """Section 2.3's truncation check, like for like, and its measured cause."""
    t = dict(r.validation.truncation or {}) if r.validation else {}
    if not t:
        return "* **Truncation (section 2.3)**: not run."
    paper = PAPER["B_truncation_diff_mean"][0] / PAPER["B_mean_intensity"][0]
    tail, diff = t.get("modal_tail", np.nan), t.get("diff_mean", np.nan)
    ratio = tail / diff if diff else np.nan
    accounted = bool(abs(ratio - 1) <= 0.3)
    return (f"* **Truncation (section 2.3)**: the paper's 4.2e-13 is {100 * paper:.2f} % of "
            f"the dynamic 9.5e-11 (claim < 1 %). yieldao: {_fmt(t.get('diff_mean'))} of a "
            f"dynamic part of "
            f"{_fmt(t.get('dynamic_mean'))}, {_fmt(100 * t.get('relative_diff', np.nan))} %; "
            f"the modal formula's modes beyond the first {int(t.get('n_modes', 10))} give "
            f"{_fmt(t.get('modal_tail'))} ({_fmt(100 * t.get('modal_tail_relative', np.nan))} %)"
            + (" -- the tail accounts for the difference" if accounted else
               f" -- {_fmt(ratio)}x the difference, which it does not account for")
            + ". The tail's sensitivity is aimed at the paper's absolute 4.2e-13 "
            "(`yieldao.pipeline.calibrate`; it lands 16 % above: the orthonormalised modes' "
            "floor); the relative error is larger because B's dynamic part is smaller here "
            "than in the paper (Table 1's modes 1 and 3 exceed this APLC's response, next "
            "item).")


def _table1_sentence(c) -> str:
    """Table 1's third column against the synthetic modes through the default APLC."""
    got = c.B_mode_de2_10pm or ()
    if not got:
        return "* **Table 1, column 3**: not computed."
    paper = [r[3] for r in table1_rows("B")]
    pairs = ", ".join(f"{i}: {g / 1e-10:.2f} ({w:.1f})" for i, (g, w)
                      in enumerate(zip(got, paper), start=1))
    return ("* **Table 1, column 3** (B, |dE|^2 x 1e10 for 10 pm RMS, dark-hole mean at 550 "
            f"nm; paper in brackets): {pairs}. The synthetic modes are calibrated per mode "
            "to this column through the default APLC (`python -m yieldao.pipeline.calibrate`);"
            " modes 1 and 3 are pure segment phasing and still fall short: 10 pm of phasing "
            "in the dark hole gives at most 0.39-0.47e-10 through this design, so B's "
            "contrast-dominant modes are ~2x less sensitive than the paper's.")


def _random_sentence(w) -> str:
    """Section 4.4: the random series' 10- and 40-mode fractions against 120 equal
    independent pistons, whose fractions depend only on the number of samples."""
    n = w.random_implied_samples or {}
    return (f"* **Random segments, 10 and 40 modes**: 120 equal independent pistons (the "
            f"paper's model) put 8.3 % / 33 % of the variance in 10 / 40 modes in "
            f"population; a finite record spreads the sample eigenvalues, so the fractions "
            f"measure its effective number of samples. White samples give the paper's "
            f"{PAPER['random_10_pct'][0]:g} % at {_fmt(n.get('paper_10'))} samples and its "
            f"{PAPER['random_40_pct'][0]:g} % at {_fmt(n.get('paper_40'))}: no one record "
            f"gives both. yieldao's 1/f series ({_fmt(w.random_10_pct)} % / "
            f"{_fmt(w.random_40_pct)} %) implies {_fmt(n.get('yieldao_10'))} and "
            f"{_fmt(n.get('yieldao_40'))} samples (`studies/random_segment_modes.py`). The "
            "paper does not state its pistons' temporal statistics; its pair of numbers "
            "points to unequal segment variances or correlated motions rather than the "
            "stated model, which is what the synthetic series follows.")


def _v5_sentence(c) -> str:
    """C at V = 5 (section 4.4.1): the contrast gain the paper's 1e-9 implies over Table 1's
    open loop, against yieldao's gains with the predictive controller and with the bound
    (the best any linear controller can do on these PSDs)."""
    t1 = table1_dynamic_contrast("C")
    paper = PAPER["C_V5_128px_100Hz"][0]
    gain = (lambda v: None if not v else c.C_openloop_contrast / v)  # noqa: E731
    return (f"* **C at V = 5** (128 px, 100 Hz): the paper's {paper:.2g} is a gain of "
            f"{t1 / paper:.1f} over Table 1's open loop ({t1:.2g}). yieldao (open loop "
            f"{c.C_openloop_contrast:.3g}): predictive {_fmt(c.C_V5_128px_100Hz)} (gain "
            f"{_fmt(gain(c.C_V5_128px_100Hz))}); at 64 px, best rate, predictive "
            f"{_fmt(c.C_pred_contrast_V5)} (gain {_fmt(gain(c.C_pred_contrast_V5))}) and the "
            f"bound {_fmt(c.C_bound_contrast_V5)} (gain {_fmt(gain(c.C_bound_contrast_V5))})"
            + (" -- the bound reaches the paper's gain, so the gap is the p = q = 2 form "
               "of the controller (it persists under the paper's constraints, without the "
               "margins; `studies/predictive_vs_bound.py`), not the disturbance or the "
               "sensor." if (gain(c.C_bound_contrast_V5) or 0) >= t1 / paper
               else " -- even the bound's gain is below the paper's: no linear controller on "
               "these PSDs with this WFS noise reaches the paper's number."))


def validation_lines(out: Path) -> list:
    """Report section of the time-domain check (``out/validation``, issue 12); empty if
    the demo did not run it."""
    import pandas as pd
    d = Path(out) / "validation"
    if not (d / "validation.csv").exists():
        return []
    v = pd.read_csv(d / "validation.csv")
    lines = ["", "## Time-domain check of the analytic model (issue 12)", "",
             "Frame-by-frame closed-loop simulation (WFS frame integration, one frame of "
             "delay, DAC hold, WFS noise) of the optimised controllers on series B, and the "
             "residual OPD frames propagated through the APLC over the band "
             "(`yieldao validate` for the full grid). RMS in pm; `exact` is the "
             "sampled-data closed form (`yieldao.ao.bound.sampled_data_residual_parts`).",
             "", "| controller | V | mode | analytic | simulated | +- | ratio | exact |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in v.iterrows():
        lines.append(f"| {r.controller} | {r.magnitude:g} | {int(r['mode'])} | "
                     f"{r.analytic_rms_pm:.3f} | {r.simulated_rms_pm:.3f} | "
                     f"{r.simulated_rms_err_pm:.3f} | {r.ratio:.3f} | "
                     f"{r.sampled_model_rms_pm:.3f} |")
    if (d / "contrast_check.csv").exists():
        c = pd.read_csv(d / "contrast_check.csv")
        lines += ["", "| controller | V | modal contrast | propagated frames | ratio | "
                  "dynamic part ratio | frames |", "|---|---|---|---|---|---|---|"]
        for _, r in c.iterrows():
            lines.append(f"| {r.controller} | {r.magnitude:g} | {r.modal_contrast:.3e} | "
                         f"{r.simulated_contrast:.3e} | {r.ratio:.3f} | "
                         f"{r.dynamic_ratio:.3f} | {int(r.n_frames)} |")
        lines += ["", "![contrast check](validation/contrast_check.png)"]
    if (d / "truncation_check.csv").exists():
        t = pd.read_csv(d / "truncation_check.csv").set_index("quantity")
        lines += ["", "Truncation check (paper sec. 2.3, B open loop, "
                  f"{int(t.loc['n_modes', 'yieldao'])} PCs vs full cube, "
                  f"{int(t.loc['n_frames', 'yieldao'])} frames):", "",
                  "| quantity | yieldao | paper |", "|---|---|---|"]
        for k, label in (("full_mean", "mean DH intensity, full cube"),
                         ("static_mean", "static |E0|^2"),
                         ("dynamic_mean", "dynamic part (full minus static)"),
                         ("diff_mean", "mean per-frame difference"),
                         ("diff_std", "std of the differences"),
                         ("relative_diff", "difference / dynamic part"),
                         ("modal_tail", "modal formula: modes beyond the first ones"),
                         ("modal_tail_relative", "modal tail / modal dynamic part")):
            if k in t.index:
                lines.append(f"| {label} | {t.loc[k, 'yieldao']:.3g} | "
                             f"{_fmt(t.loc[k, 'paper'])} |")
    return lines
