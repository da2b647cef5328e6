"""Issue 29: no silent wrong answer from a catalogue or a cube, every error before the work
and in the user's words. Each case goes through the command line, as a user would."""
import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from astropy.io import fits

import yieldao.pipeline.commands.contrast as contrast_cmd
import yieldao.pipeline.commands.wavefront as modes_cmd
from yieldao.cli import main
from yieldao.contrast.fits_io import to_fits
from yieldao.yields.catalog import default_catalog_path, load_catalog
from yieldao.yields.examples import example_contrast_map


def _cube(path, shape=(64, 32, 32), dtype=np.float32, scale=1e-11, seed=0):
    cube = (np.random.default_rng(seed).normal(size=shape) * scale).astype(dtype)
    np.save(path, cube)
    return path


def _files(folder: Path) -> list:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()) \
        if folder.exists() else []


# ----------------------------------------------------------------------------- catalogue
def test_a_catalogue_listing_every_star_twice_gives_the_same_yield(tmp_path, capsys):
    cat = pd.read_csv(default_catalog_path())
    small = cat[cat["distance_pc"] < 7.0]
    small.to_csv(tmp_path / "once.csv", index=False)
    pd.concat([small, small]).to_csv(tmp_path / "twice.csv", index=False)
    to_fits(example_contrast_map(magnitudes=[-4.0, 0.0, 4.0]), tmp_path / "ao.fits")
    stable = {}
    for name in ("once", "twice"):
        out = tmp_path / name
        assert main(["yield", "--contrast", str(tmp_path / "ao.fits"), "--scenario",
                     "stable", "--catalog", str(tmp_path / f"{name}.csv"), "--planets", "200",
                     "--out", str(out), "--no-progress",
                     "--set", "yields.mission_time_yr=0.2"]) == 0
        stable[name] = pd.read_csv(out / "summary.csv").yield_eecs.tolist()
        printed = capsys.readouterr().out
        assert f"{2 * len(small) if name == 'twice' else len(small)} rows" in printed
    assert stable["twice"] == stable["once"]
    dropped = pd.read_csv(tmp_path / "twice" / "dropped_stars.csv")
    dup = dropped[dropped.reason.str.startswith("duplicate")]
    assert len(dup) == len(load_catalog(tmp_path / "once.csv"))


def test_a_renamed_copy_at_the_same_position_is_a_duplicate_and_a_binary_is_not(tmp_path):
    cat = pd.read_csv(default_catalog_path()).head(40).copy()
    twin = cat.iloc[[3]].copy()
    twin["star_name"], twin["hip_name"] = "alias of row 3", ""
    companion = cat.iloc[[5]].copy()           # a companion 0.5" away, 2 mag fainter
    companion["star_name"], companion["hip_name"] = "companion", ""
    companion["v_mag"] += 2.0
    companion["dec_deg"] += 0.5 / 3600
    pd.concat([cat, twin, companion]).to_csv(tmp_path / "c.csv", index=False)
    got = load_catalog(tmp_path / "c.csv")
    reasons = dict(got.dropped)
    assert reasons["alias of row 3"].startswith("duplicate of")
    assert "companion" in set(got.name)


# ----------------------------------------------------------------------------- cubes
@pytest.mark.parametrize("dtype", [np.int16, np.bool_])
def test_integer_and_boolean_cubes_are_refused_naming_the_dtype(tmp_path, capsys, dtype):
    path = _cube(tmp_path / "c.npy", dtype=dtype, scale=100.0)
    assert main(["modes", "--series", str(path), "--frame-rate", "400",
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "floating point" in err and np.dtype(dtype).name in err
    assert _files(tmp_path / "o") == []


def test_a_float16_cube_that_underflows_says_its_dtype(tmp_path, capsys):
    path = _cube(tmp_path / "c.npy", dtype=np.float16, scale=1e-11)
    assert main(["modes", "--series", str(path), "--frame-rate", "400",
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "float16" in capsys.readouterr().err


def test_more_modes_than_frames_is_an_error_naming_the_range(tmp_path, capsys):
    path = _cube(tmp_path / "c.npy")
    assert main(["modes", "--series", str(path), "--frame-rate", "400", "--n-modes",
                 "100000", "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "1-64" in capsys.readouterr().err


def test_time_axis_and_frame_rate_options(tmp_path, capsys):
    ambiguous = _cube(tmp_path / "a.npy", shape=(20, 30, 40))
    assert main(["modes", "--series", str(ambiguous), "--frame-rate", "400",
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "--time-axis" in capsys.readouterr().err
    last = _cube(tmp_path / "l.npy", shape=(32, 32, 50))
    # time last: 50 frames -> at most 50 modes (auto finds it; --time-axis says it)
    assert main(["modes", "--series", str(last), "--frame-rate", "400", "--time-axis",
                 "last", "--n-modes", "51", "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert "1-50" in capsys.readouterr().err
    assert main(["modes", "--series", str(last), "--time-axis", "first", "--frame-rate",
                 "400", "--n-modes", "4", "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2                    # 32 frames of 32 x 50: not square
    capsys.readouterr()
    assert main(["modes", "--series", str(last), "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert "--frame-rate" in capsys.readouterr().err       # the rate is not in a .npy
    # --rate is the loop rate everywhere: `modes` has no loop, so no --rate
    assert main(["modes", "--series", str(last), "--rate", "400", "--out",
                 str(tmp_path / "o")]) == 2


def test_non_ascii_paths_and_names_work(tmp_path, capsys):
    src = tmp_path / "dir with space" / "ünï"
    src.mkdir(parents=True)
    path = _cube(src / "cübe ß.npy")
    out = tmp_path / "out ü" / "x y"
    assert main(["modes", "--series", str(path), "--frame-rate", "400", "--n-modes", "4",
                 "--out", str(out), "--no-progress"]) == 0
    with fits.open(out / "modes.fits") as hdul:
        assert hdul[0].header["SERIES"] == "c\\xfcbe \\xdf"          # escaped, readable
        assert "\\xfc" in hdul[0].header["SRCNAME"]


# ----------------------------------------------------------------------------- options
@pytest.mark.parametrize("argv, needle", [
    (["yield", "--contrast", "x.fits", "--floor", "1.5"], "--floor"),
    (["yield", "--contrast", "x.fits", "--set", "yields.noise_floor_fractions=[0.0]"],
     "yields.noise_floor_fractions"),
    (["contrast", "--set", "coronagraph.bandwidth_fraction=0"], "coronagraph.bandwidth_fraction"),
    (["contrast", "--mags", "5,0"], "--mags"),
    (["contrast", "--set", "wfs.read_noise_e=-1"], "wfs.read_noise_e"),
    (["contrast", "--rates", "0,100"], "--rates"),
    (["modes", "--frame-rate", "-3"], "--frame-rate"),
    (["contrast", "--set", "loop.magnitude_min=12"], "loop.magnitude_min"),
    (["contrast", "--set", "yields.survey_model='one-visit'"], "yields.survey_model"),
])
def test_bad_values_are_refused_at_start_naming_the_key(tmp_path, capsys, monkeypatch, argv,
                                                         needle):
    def no_work(*a, **k):
        raise AssertionError("work started before the input was validated")
    monkeypatch.setattr(contrast_cmd, "run_sweep", no_work)
    t0 = time.perf_counter()
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    assert time.perf_counter() - t0 < 5
    assert needle in capsys.readouterr().err
    assert _files(tmp_path / "o") == []


# ----------------------------------------------------------------------------- faults
def test_an_unexpected_exception_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    def broken(*a, **k):
        raise ZeroDivisionError("boom")
    monkeypatch.setattr(modes_cmd, "plot_psds", broken)          # after the tables are written
    path = _cube(tmp_path / "c.npy")
    out = tmp_path / "o"
    assert main(["modes", "--series", str(path), "--frame-rate", "400", "--n-modes", "4",
                 "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("yieldao modes: internal error: ZeroDivisionError: boom")
    assert "--debug" in err[-1] and "Traceback" not in "\n".join(err)
    assert _files(out) == []                    # no half-written output set (the CSV was)
    with pytest.raises(ZeroDivisionError):
        main(["modes", "--series", str(path), "--frame-rate", "400", "--n-modes", "4",
              "--out", str(out), "--no-progress", "--debug"])


def test_a_failed_rerun_keeps_the_previous_output_set_whole(tmp_path, monkeypatch):
    path = _cube(tmp_path / "c.npy")
    out = tmp_path / "o"
    argv = ["modes", "--series", str(path), "--frame-rate", "400", "--n-modes", "4",
            "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    before = {p: (out / p).read_bytes() for p in _files(out)}
    monkeypatch.setattr(modes_cmd, "plot_psds", lambda *a, **k: 1 / 0)
    assert main(argv[:6] + ["8"] + argv[7:]) == 1
    assert {p: (out / p).read_bytes() for p in _files(out)} == before


def test_sigterm_ends_like_ctrl_c(tmp_path):
    out = tmp_path / "o"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    proc = subprocess.Popen([sys.executable, "-m", "yieldao.cli", "modes", "--series", "C",
                             "--out", str(out), "--no-progress"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8.0)                                     # inside the series / PCA
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "terminated" in err and "rerun the same command" in err
    assert "Traceback" not in err
    left = [p.name for p in out.rglob("*")] if out.exists() else []
    assert not [n for n in left if n.endswith(".part") or n.startswith(".incomplete")], left


# ----------------------------------------------------------------------------- yield input packages (issue 36)
@pytest.fixture(scope="module")
def small_yip(tmp_path_factory):
    """A small but real yield input package (64-px LUVOIR-A APLC, 3 wavelengths; +-13
    lambda/D, the yield's working angles), as ``yieldao contrast --yip-magnitude`` writes."""
    import dataclasses

    from yieldao.contrast.export import write_yield_input_package
    from yieldao.coronagraph.aplc import make_aplc
    from yieldao.coronagraph.apodizer import default_apodizer
    from yieldao.coronagraph.design_default import luvoir_pupil_transmission
    from yieldao.coronagraph.throughput import offaxis_photometry
    from yieldao.defaults import CoronagraphParams
    params = dataclasses.replace(CoronagraphParams(), image_half_width_lod=13.0, n_wavelengths=3)
    model = make_aplc(luvoir_pupil_transmission(64), default_apodizer(64), params)
    sky_sep = np.arange(0.0, 13.01, 0.25)
    _, _, sky = offaxis_photometry(model, sky_sep)
    return write_yield_input_package(tmp_path_factory.mktemp("yip") / "pkg", model,
                                     sky_throughput=(sky_sep, sky),
                                     offsets_lod=np.arange(0.0, 13.01, 0.5),
                                     stellar_diameters_lod=(0.0, 0.1))


def _edited_yip(src: Path, dst: Path, name: str, key: str, value) -> Path:
    import shutil
    shutil.copytree(src, dst)
    with fits.open(dst / name, mode="update") as hdul:
        if value is None:
            del hdul[0].header[key]
        else:
            hdul[0].header[key] = value
    return dst


@pytest.mark.parametrize("name, key, value, needle", [
    ("stellar_intens.fits", "PIXSCALE", 0.0, "PIXSCALE = 0.0 must be > 0"),
    ("stellar_intens.fits", "PIXSCALE", -0.25, "PIXSCALE = -0.25 must be > 0"),
    ("stellar_intens.fits", "PIXSCALE", "nan", "PIXSCALE = nan must be finite"),
    ("stellar_intens.fits", "PIXSCALE", None, "has no PIXSCALE header card"),
    ("stellar_intens.fits", "PIXSCALE", "a third", "PIXSCALE = 'a third' is not a number"),
    ("stellar_intens.fits", "D", 0.0, "D = 0.0 must be > 0 [m]"),
    ("stellar_intens.fits", "LAMBDA", None, "has no LAMBDA header card"),
    ("stellar_intens.fits", "MINLAM", 0.7, "MINLAM = 0.7 must be below MAXLAM"),
    ("stellar_intens.fits", "XCENTER", 300.0, "XCENTER = 300 must be a pixel"),
    ("offax_psf.fits", "PIXSCALE", 0.5, "offax_psf.fits PIXSCALE = 0.5 differs"),
])
def test_a_yip_with_a_bad_header_is_a_one_line_input_error(small_yip, tmp_path, capsys, name,
                                                           key, value, needle):
    # issue 36: PIXSCALE = 0 was an internal error (exit 1) from deep inside yippy
    bad = _edited_yip(small_yip, tmp_path / "bad", name, key, value)
    assert main(["yield", "--yip", str(bad), "--scenario", "stable", "--no-progress",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("yieldao yield: error: --yip "), err
    assert name in err[0] and needle in err[0], err[0]
    assert _files(tmp_path / "o") == []


def test_dynamic_scale_without_yip_and_contrast_is_said_to_be_ignored(small_yip, tmp_path,
                                                                     capsys):
    # issue 36: --dynamic-scale scales the maps' dynamic term added to a YIP; without
    # --yip (or without the maps) it was silently ignored
    cat = pd.read_csv(default_catalog_path())
    cat[cat["distance_pc"] < 6.0].to_csv(tmp_path / "cat.csv", index=False)
    to_fits(example_contrast_map(magnitudes=[-4.0, 0.0, 4.0]), tmp_path / "ao.fits")
    common = ["--scenario", "stable", "--catalog", str(tmp_path / "cat.csv"), "--planets",
              "50", "--no-progress", "--set", "yields.mission_time_yr=0.2"]
    assert main(["yield", "--contrast", str(tmp_path / "ao.fits"), "--dynamic-scale", "2",
                 *common, "--out", str(tmp_path / "map")]) == 0
    err = capsys.readouterr().err
    assert "yieldao yield: warning: --dynamic-scale 2 is ignored" in err
    assert "--yip" in err and "Traceback" not in err
    assert main(["yield", "--contrast", str(tmp_path / "ao.fits"), *common,
                 "--out", str(tmp_path / "plain")]) == 0
    assert "warning" not in capsys.readouterr().err           # not given: nothing said
    if importlib.util.find_spec("yippy") is None:
        return
    assert main(["yield", "--yip", str(small_yip), "--dynamic-scale", "0.5", *common,
                 "--out", str(tmp_path / "yip")]) == 0
    err = capsys.readouterr().err
    assert "--dynamic-scale 0.5 is ignored" in err and "--contrast" in err
    assert "Traceback" not in err
