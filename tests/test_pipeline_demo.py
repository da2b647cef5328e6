"""The main job end to end: a reduced run in CI, the full-size run marked slow."""
import hashlib
import json
import shutil

import pytest

from conftest import reduced_demo_inputs
from yieldao.cli import main
from yieldao.pipeline import run_demo

EXPECTED_FILES = [
    "report.md", "results.json", "table1_modes.csv", "comparison_ABC.csv",
    "fig1_modes_B.png", "fig2_psd_C.png", "fig6_transfer_functions.png",
    "fig7_residuals_vs_magnitude_B.png", "fig8_psd_before_after_B_V3.png",
    "contrast/fig10_contrast_vs_magnitude.png", "contrast/fig12_npix_rate_sweep.png",
    "contrast/fig13_random_segments.png", "fig11_relative_yield_vs_lgs_magnitude.png",
    "yields/summary_C_predictive.csv", "yields/ngs_weighting_table.csv",
    "yields/catalogue_yield_table.csv", "yields/conventions_stable_noao.csv",
    "yields/summary_C_predictive_single_visit.csv", "yields/better_control_C.csv",
    "fig_better_control_C.png"]


@pytest.fixture(scope="module")
def reduced_run(reduced_demo):
    return reduced_demo


def test_reduced_demo_writes_every_table_figure_and_the_report(reduced_run):
    out, numbers = reduced_run
    for name in EXPECTED_FILES:
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "9.45e-11" in report and "34.1" in report      # paper numbers beside ours
    saved = json.loads((out / "results.json").read_text())
    assert saved["stable_yield_f0.5"] > 0
    # results.json is the typed results' flat form, key for key
    assert saved == json.loads(json.dumps(numbers.to_dict(), default=float))
    assert saved["stable_yield_f0.1"] == numbers.yields.stable_eecs[0.1]
    assert "**Survey model: dynamic completeness**" in report
    assert "**Single-visit completeness**" in report and (
        out / "yields/summary_C_predictive_single_visit.csv").is_file()
    # issue 29: the manifest, written last, lists every output with its SHA-256
    manifest = json.loads((out / "MANIFEST.json").read_text())["files"]
    assert set(EXPECTED_FILES) <= set(manifest) and not any(k.startswith("cache/")
                                                            for k in manifest)
    assert manifest["report.md"]["sha256"] == hashlib.sha256(
        (out / "report.md").read_bytes()).hexdigest()
    assert "floor 1/10 over floor 1/2" in report           # the floor-sensitivity claim
    # issue 26: the measured causes, one convention at a time, each a run of its own
    assert "### Why the yields differ from the paper (measured)" in report
    conv = numbers.conventions
    assert list(conv)[0] == "package defaults" and len(conv) == 7
    base = conv["package defaults"]
    margins = conv["AO with the package's stability margins"]
    assert margins["C_sigma_V-4_pm"] > 0 and margins["stable_f0.5"] == base["stable_f0.5"]
    assert conv["count characterisable EECs only"]["stable_f0.5"] < base["stable_f0.5"]
    assert conv["single-visit completeness"]["stable_f0.5"] < base["stable_f0.5"]
    assert saved["conventions"] == conv
    # issue 27: what better control buys; the bound is the best any linear controller does
    assert "### What better control buys" in report
    import pandas as pd
    ctrl = pd.read_csv(out / "yields/better_control_C.csv").set_index("controller")
    assert list(ctrl.index) == ["predictive p = q = 2", "LQG", "bound (best linear)"]
    bound, pred = ctrl.loc["bound (best linear)"], ctrl.loc["predictive p = q = 2"]
    assert bound["sigma_V0_pm"] <= pred["sigma_V0_pm"] * 1.001


def test_reduced_demo_follows_the_papers_pattern(reduced_run):
    _, n = reduced_run
    y = n.yields
    assert y.floors == (0.5, 0.1)
    for f in y.floors:
        assert y.no_ao_rel[f] < 0.5                        # without AO most yield is lost
        assert y.lgs_m4_rel[f] > y.no_ao_rel[f]            # a bright LGS recovers yield
        assert y.lgs_m4_rel[f] >= y.ngs_weighted_rel[f] - 1e-9
    assert n.contrast.C_contrast_gain_V0 > 1
    # issue 26: the default survey credits revisits on the planets' orbits; the
    # single-visit lower case beside it detects fewer EECs in the same time
    v = n.single_visit
    assert y.survey_model == "dynamic" and v.survey_model == "single-visit"
    for f in y.floors:
        assert y.stable_eecs[f] > 1.2 * v.stable_eecs[f]


def test_warm_rerun_reuses_the_cache(reduced_run, tmp_path):
    out, first = reduced_run
    cfg, settings = reduced_demo_inputs()
    # the rerun goes to a copy of the folder: rerun in place, it rewrote the shared run's
    # results.json (its own stage times), which the tests run after it (in a random
    # order) compared with the cold run's numbers
    warm = shutil.copytree(out, tmp_path / "demo")
    again = run_demo(warm, cfg, settings, progress=False)
    # same numbers from the cache: every yield of the summary (the yield cache stores
    # floats exactly; it had kept 6 digits, so warm reruns reported rounded yields), and
    # the contrast and AO numbers to rounding (the cold run's values went through float
    # sums -- ~24 modal variances -- that the warm run reads back from their cached
    # products: a few eps; house floor 1e-10)
    for name in ("stable_eecs", "no_ao_rel", "lgs_m4_rel", "lgs_0_rel", "ngs_weighted_rel",
                 "ngs_rel"):
        cold, warm = getattr(first.yields, name), getattr(again.yields, name)
        assert (cold is None) == (warm is None)
        for f in first.yields.floors if cold is not None else ():
            assert warm[f] == cold[f], (name, f)
    assert again.contrast.C_sigma_V0_pm == pytest.approx(first.contrast.C_sigma_V0_pm,
                                                         rel=1e-10)
    assert again.wall_time_s < 0.5 * first.wall_time_s


@pytest.mark.slow
def test_full_size_demo(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--no-progress"]) == 0
    assert (tmp_path / "report.md").is_file()


def test_reduced_demo_writes_the_claims_table(reduced_run):
    """Issue 11: every claim of pipeline.paper.CLAIMS has a number, a tolerance and a
    status consistent with check_claim, and the measured conflicts are reported."""
    from yieldao.pipeline.paper import CLAIMS, PAPER, check_claim
    from yieldao.pipeline.report import claims_rows
    out, n = reduced_run
    report = (out / "report.md").read_text()
    assert "## The paper's quantitative AO / contrast claims" in report
    assert "cannot all hold under one model" in report and "crossover V" in report
    rows = claims_rows(n)
    assert len(rows) == len(CLAIMS)
    for (key, label, kind, tol), row in zip(CLAIMS, rows):
        assert row[0] in report
        ok = check_claim(kind, n.claim_value(key), PAPER[key][0], tol)
        assert row[-1] == {None: "—", True: "pass", False: "FAIL"}[ok], key
    # numbers that must exist on the reduced pipeline
    for key in ("relaxation_g0.2", "B_integrator_halves_at_V", "C_sigma_V0_pm",
                "C_contrast_gain_V0", "C_sigma_Vm4_pm", "ron_ratio_V11"):
        assert n.claim_value(key) is not None, key
    # issue 11: the WFS models on the paper's AO claims (the reduced run: the default
    # only; the full demo adds the ideal sensor); the default's row is the demo's own AO
    assert "Which WFS model reproduces more" in report
    z = n.sensors["zernike"]
    assert z.is_default
    assert z.B_integrator_halves_at_V == n.ao.B_integrator_halves_at_V
    # best of the two rates by residual <= the rate the contrast scenario chose
    assert z.C_sigma_V0_pm <= n.contrast.C_pred_sigma_V0_pm * (1 + 1e-9)
    # the bound is below every controller of the same scenario (C, best of two rates)
    assert n.contrast.C_bound_sigma_V0_pm <= n.contrast.C_pred_sigma_V0_pm * 1.02


def test_study_scripts_compile_and_fig07_runs_on_the_demo_cache(reduced_run, tmp_path):
    """Every study script compiles; the Fig. 7-8 study, given the reduced demo's folder,
    cache and configuration, rebuilds its stages from the cached products (its figures are
    the demo's, so the figure cache skips them) and prints the typed AO summary (a study
    calling a stage's old return shape fails here)."""
    import os
    import py_compile
    import subprocess
    import sys
    from pathlib import Path

    from conftest import REDUCED_OVERRIDES
    root = Path(__file__).resolve().parents[1]
    for script in sorted((root / "studies").glob("*.py")):
        py_compile.compile(str(script), doraise=True, cfile=str(tmp_path / "c.pyc"))
    out, _ = reduced_run
    cmd = [sys.executable, str(root / "studies" / "fig07_fig08_ao_series_B.py"),
           "--out", str(out), "--cache", str(out / "cache")]
    for o in REDUCED_OVERRIDES:
        cmd += ["--set", o]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=root,
                         env={**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(root)})
    assert run.returncode == 0, run.stderr[-2000:]
    printed = json.loads(run.stdout)
    assert printed["B_integrator_halves_at_V"] == reduced_run[1].ao.B_integrator_halves_at_V
    assert (out / "fig7_residuals_vs_magnitude_B.png").is_file()
