"""The main job end to end: a reduced run in CI, the full-size run marked slow."""
import json

import pytest

from yieldao.cli import main
from yieldao.config import apply_overrides
from yieldao.defaults import Config
from yieldao.pipeline import DemoSettings, run_demo

#: Reduced run: 1600 frames (4 s) on the 128-pixel pupil, magnitudes -4..10 every 2,
#: WFS sampling 64 px only for Fig. 12, 300 EECs per star.
REDUCED = apply_overrides(Config(), ["series.n_frames=1600", "series.n_modes=24",
                                     "loop.magnitude_max=10", "loop.magnitude_step=2"])
SETTINGS = DemoSettings(n_planets_per_star=300, yield_magnitude_step=2.0, npix_sweep=(64,),
                        compare_series_yields=False)

EXPECTED_FILES = [
    "report.md", "results.json", "table1_modes.csv", "comparison_ABC.csv",
    "fig1_modes_B.png", "fig2_psd_C.png", "fig6_transfer_functions.png",
    "fig7_residuals_vs_magnitude_B.png", "fig8_psd_before_after_B_V3.png",
    "contrast/fig10_contrast_vs_magnitude.png", "contrast/fig12_npix_rate_sweep.png",
    "contrast/fig13_random_segments.png", "fig11_relative_yield_vs_lgs_magnitude.png",
    "yields/summary_C_predictive.csv", "yields/ngs_weighting_table.csv",
    "yields/catalogue_yield_table.csv"]


@pytest.fixture(scope="module")
def reduced_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    numbers = run_demo(out, REDUCED, SETTINGS, progress=False)
    return out, numbers


def test_reduced_demo_writes_every_table_figure_and_the_report(reduced_run):
    out, numbers = reduced_run
    for name in EXPECTED_FILES:
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "9.45e-11" in report and "34.1" in report      # paper numbers beside ours
    assert json.loads((out / "results.json").read_text())["stable_yield_f0.5"] > 0


def test_reduced_demo_follows_the_papers_pattern(reduced_run):
    _, n = reduced_run
    for f in ("0.5", "0.1"):
        assert n[f"noao_rel_f{f}"] < 0.5                  # without AO most yield is lost
        assert n[f"lgs_m4_rel_f{f}"] > n[f"noao_rel_f{f}"]  # a bright LGS recovers yield
        assert n[f"lgs_m4_rel_f{f}"] >= n[f"ngs_weighted_f{f}"] - 1e-9
    assert n["C_contrast_gain_V0"] > 1


def test_warm_rerun_reuses_the_cache(reduced_run):
    out, first = reduced_run
    again = run_demo(out, REDUCED, SETTINGS, progress=False)
    assert again["stable_yield_f0.5"] == first["stable_yield_f0.5"]
    assert again["wall_time_s"] < 0.5 * first["wall_time_s"]


@pytest.mark.slow
def test_full_size_demo(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--no-progress"]) == 0
    assert (tmp_path / "report.md").is_file()
