"""``yieldao yield`` end to end on a reduced catalogue (fast)."""
import pandas as pd

from yieldao.cli import main
from yieldao.contrast.fits_io import to_fits
from yieldao.yields.catalog import default_catalog_path
from yieldao.yields.examples import example_contrast_map, example_open_loop_map


def _inputs(tmp_path):
    cat = pd.read_csv(default_catalog_path())
    small = cat[cat["distance_pc"] < 7.0]
    small.to_csv(tmp_path / "cat.csv", index=False)
    to_fits(example_contrast_map(magnitudes=[-4.0, 0.0, 4.0, 8.0, 11.0]), tmp_path / "ao.fits")
    to_fits(example_open_loop_map(), tmp_path / "noao.fits")
    return len(small)


def test_cli_writes_tables_and_figures(tmp_path, capsys):
    _inputs(tmp_path)
    out = tmp_path / "out"
    rc = main(["yield", "--contrast", str(tmp_path / "ao.fits"), "--contrast-no-ao",
               str(tmp_path / "noao.fits"), "--floor", "0.5,0.1", "--scenario",
               "stable,lgs,no-ao,ngs-weighted,ngs", "--catalog", str(tmp_path / "cat.csv"),
               "--planets", "400", "--out", str(out), "--set", "yields.mission_time_yr=0.2"])
    assert rc == 0
    for name in ("summary.csv", "allocations.csv", "dropped_stars.csv",
                 "relative_yield_vs_lgs_magnitude.png", "targets_distance_v.png"):
        assert (out / name).stat().st_size > 0
    s = pd.read_csv(out / "summary.csv")
    assert set(s["scenario"]) == {"stable", "lgs", "no-ao", "ngs-weighted", "ngs-paper-sample",
                                  "ngs"}
    assert (s[s["scenario"] == "lgs"].groupby("floor_fraction").size() == 5).all()
    assert s["yield_eecs"].notna().all()
    assert "stable" in capsys.readouterr().out


def test_cli_bad_inputs_exit_2_with_message(tmp_path, capsys):
    _inputs(tmp_path)
    rc = main(["yield", "--contrast", str(tmp_path / "ao.fits"), "--floor", "half",
               "--out", str(tmp_path / "o")])
    assert rc == 2 and "--floor" in capsys.readouterr().err
    rc = main(["yield", "--contrast", str(tmp_path / "missing.fits"), "--out",
               str(tmp_path / "o")])
    assert rc == 2 and "does not exist" in capsys.readouterr().err
    rc = main(["yield", "--contrast", str(tmp_path / "ao.fits"), "--catalog",
               str(tmp_path / "cat.csv"), "--planets", "100", "--out", str(tmp_path / "o"),
               "--set", "yields.mission_time_yr=0.0001"])
    assert rc == 2 and "cannot pay for a single target" in capsys.readouterr().err


def test_a_rerun_reads_the_yields_from_the_store_and_a_new_catalogue_does_not(
        tmp_path, capsys, monkeypatch):
    """Issue 37: ``yieldao yield`` kept no product store, so a rerun cost as much as the
    first run. The results are kept in OUT/cache by the content of every input; a rerun
    computes nothing and prints the same table, and a catalogue with other rows (same
    file name) recomputes."""
    import yieldao.pipeline.stages.yields as stage
    n = _inputs(tmp_path)
    argv = ["yield", "--contrast", str(tmp_path / "ao.fits"), "--scenario", "stable,lgs",
            "--catalog", str(tmp_path / "cat.csv"), "--planets", "100", "--no-progress",
            "--out", str(tmp_path / "out"), "--set", "yields.mission_time_yr=0.2"]
    assert main(argv) == 0
    first = capsys.readouterr().out
    cold = (tmp_path / "out" / "summary.csv").read_bytes()
    calls = []
    real = stage.prepare
    monkeypatch.setattr(stage, "prepare", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert main(argv) == 0
    assert calls == [] and capsys.readouterr().out == first
    assert (tmp_path / "out" / "summary.csv").read_bytes() == cold
    cat = pd.read_csv(tmp_path / "cat.csv")
    cat.iloc[: n // 2].to_csv(tmp_path / "cat.csv", index=False)
    assert main(argv) == 0
    assert calls == [1] and capsys.readouterr().out != first
