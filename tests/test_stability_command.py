"""``yieldao stability`` (issue 30): the stability-by-telescope study as a command on the
sweep API -- its interpolation rule in closed form, the same numbers serially and on
processes, a resumed run, and its k = 1 column equal to the contrast and yield commands
run by hand on the same settings."""
import numpy as np
import pandas as pd
import pytest

from yieldao.cli import main
from yieldao.errors import InputError
from yieldao.pipeline.stability import requirement, run_stability
from yieldao.yields.catalog import default_catalog_path

SMALL = ["--set", "series.n_frames=800", "--set", "series.n_modes=12",
         "--set", "loop.magnitude_step=5"]


def test_the_requirement_is_interpolated_in_log_rms():
    rms = np.array([1.0, 10.0, 100.0])
    # halfway in yield between 1 and 10 pm -> the geometric mean
    assert float(requirement(rms, np.array([1.0, 0.8, 0.1]), 0.9)) == pytest.approx(
        np.sqrt(10.0), rel=1e-3)
    assert float(requirement(rms, np.array([1.0, 0.9, 0.0]), 0.45)) == pytest.approx(
        np.sqrt(1000.0), rel=1e-3)
    assert requirement(rms, np.array([0.95, 0.93, 0.91]), 0.9) == "> 100"
    assert requirement(rms, np.array([0.5, 0.4, 0.1]), 0.9) == "< 1"


def test_bad_study_inputs_are_refused_before_any_work(tmp_path):
    from yieldao.defaults import Config
    for kw, match in (({"shapes": ["D"]}, "shapes"), ({"scales": [1.0]}, "at least two"),
                      ({"scales": [1.0, 0.5]}, "increasing"), ({"floor": 0.0}, "floor")):
        args = {"telescopes": ["luvoir-b"], "shapes": ["B"], "scales": [0.3, 1.0], **kw}
        floor = args.pop("floor", 0.1)
        with pytest.raises(InputError, match=match):
            run_stability(args["telescopes"], args["shapes"], args["scales"], Config(),
                          tmp_path, floor=floor)


def test_the_command_gives_the_same_numbers_serially_on_processes_and_resumed(tmp_path,
                                                                             capsys):
    argv = ["stability", "--telescopes", "luvoir-b", "--shapes", "B", "--scales", "0.3,1",
            "--planets", "200", "--no-progress", *SMALL]
    assert main([*argv, "--scheduler", "serial", "--out", str(tmp_path / "s")]) == 0
    text = capsys.readouterr().out
    assert "| luvoir-b | B | LGS V=-4 |" in text
    assert main([*argv, "--scheduler", "processes", "--workers", "2",
                 "--out", str(tmp_path / "p")]) == 0
    serial = pd.read_csv(tmp_path / "s" / "stability.csv")
    pooled = pd.read_csv(tmp_path / "p" / "stability.csv")
    pd.testing.assert_frame_equal(serial, pooled, check_exact=True)
    for name in ("stability_summary.csv", "stability.md", "stability.png"):
        assert (tmp_path / "s" / name).stat().st_size > 100
    # the same sweep API on a Dask cluster (both halves): the same numbers
    distributed = pytest.importorskip("distributed")
    from yieldao.config import load_config
    cfg = load_config(None, [v for v in SMALL if v != "--set"])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = run_stability(["luvoir-b"], ["B"], [0.3, 1.0], cfg, tmp_path / "d",
                             n_planets_per_star=200, scheduler=client, progress=False)
    pd.testing.assert_frame_equal(dask.table.reset_index(drop=True), serial,
                                  check_exact=False, rtol=1e-4)
    # a rerun finds every task done: nothing is recomputed, the files are the same
    done = sorted(p.name for p in (tmp_path / "s").rglob("*.npz"))
    assert main([*argv, "--scheduler", "serial", "--out", str(tmp_path / "s")]) == 0
    assert sorted(p.name for p in (tmp_path / "s").rglob("*.npz")) == done
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "s" / "stability.csv"), serial)
    # the study's yields at k = 1 are the yield command's on the contrast command's maps
    # (the same settings): the study pairs the right maps and scenarios
    maps = tmp_path / "maps"
    assert main(["contrast", "--telescope", "luvoir-b", "--series", "B", "--controller",
                 "open,predictive", "--rates", "100,1000", "--npix", "64", "--no-progress",
                 "--out", str(maps), *SMALL]) == 0
    assert main(["yield", "--telescope", "luvoir-b",
                 "--contrast", str(next(maps.glob("contrast_B-predictive*.fits"))),
                 "--contrast-no-ao", str(next(maps.glob("contrast_B-open*.fits"))),
                 "--floor", "0.1", "--scenario", "stable,no-ao,ngs,lgs", "--planets", "200",
                 "--no-progress", "--out", str(tmp_path / "y"), *SMALL]) == 0
    y = pd.read_csv(tmp_path / "y" / "summary.csv")
    at1 = serial[serial.rms_scale == 1.0].iloc[0]
    assert at1.stable_eecs == pytest.approx(y[y.scenario == "stable"].yield_eecs.iloc[0],
                                            rel=1e-4)
    for label, scenario in (("no AO", "no-ao"), ("NGS", "ngs")):
        assert at1[label] == pytest.approx(y[y.scenario == scenario].relative_yield.iloc[0],
                                           rel=1e-4), label
    lgs = y[(y.scenario == "lgs") & np.isclose(y.lgs_magnitude, -4.0)]
    assert at1["LGS V=-4"] == pytest.approx(lgs.relative_yield.iloc[0], rel=1e-4)
    assert default_catalog_path().is_file()
