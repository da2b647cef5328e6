"""Issue 29: no silent wrong answer from a catalogue or a cube, every error before the work
and in the user's words. Each case goes through the command line, as a user would."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from astropy.io import fits

import yieldao.pipeline.commands.contrast as contrast_cmd
import yieldao.pipeline.commands.wavefront as modes_cmd
import yieldao.pipeline.commands.yields as yields_cmd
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
    # the first piece of work of each command is replaced by a trap (it was a clock, < 5 s:
    # on a loaded machine that is slow, not wrong, and it did not see a quick work step)
    started = []

    def no_work(*a, **k):
        started.append(a)
        raise AssertionError("work started before the input was validated")
    monkeypatch.setattr(contrast_cmd, "run_sweep", no_work)
    monkeypatch.setattr(modes_cmd, "get_series", no_work)
    monkeypatch.setattr(yields_cmd, "from_fits", no_work)
    monkeypatch.setattr(yields_cmd, "load_catalog", no_work)
    assert main(argv + ["--out", str(tmp_path / "o")]) == 2
    assert started == []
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


#: ``yieldao`` with its PSD writer replaced by one that opens the atomic write, says so in
#: the ready file (argv[1], renamed into place: never read half-written) and blocks until a
#: signal ends it: the test signals a command that is certainly mid-run, mid-write.
BLOCKED_IN_A_WRITE = textwrap.dedent("""
    import os, sys, time
    from pathlib import Path
    import yieldao.pipeline.commands.wavefront as modes_cmd
    from yieldao._io import atomic_path
    from yieldao.cli import main

    def blocked_write_psd_csv(psd, path):
        with atomic_path(path) as tmp:
            tmp.write_text("half a table")
            Path(sys.argv[1] + ".tmp").write_text(str(tmp))
            os.replace(sys.argv[1] + ".tmp", sys.argv[1])
            while True:
                time.sleep(0.1)

    modes_cmd.write_psd_csv = blocked_write_psd_csv
    sys.exit(main(sys.argv[2:]))
""")


def test_sigterm_ends_like_ctrl_c(tmp_path):
    """SIGTERM in the middle of a write (no sleep guess: the command says when it is
    there) ends like Ctrl-C: exit 143, one line, the staging folder and the ``.part`` file
    removed. (It slept 8 s and assumed the command was still running: on a fast machine
    it had finished, exit 0.)"""
    out, ready = tmp_path / "o", tmp_path / "ready"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    proc = subprocess.Popen([sys.executable, "-c", BLOCKED_IN_A_WRITE, str(ready), "modes",
                             "--series", "C", "--set", "series.n_frames=200",
                             "--set", "series.n_pixels=32", "--n-modes", "8",
                             "--out", str(out), "--no-progress"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not ready.exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                pytest.fail(f"the command never reached the PSD write (exit "
                            f"{proc.wait()}): {proc.communicate()[1][-2000:]}")
            time.sleep(0.02)
        part = Path(ready.read_text())
        assert part.is_file() and ".part" in part.name       # mid-write,
        assert part.parent.name.startswith(".incomplete-")   # in the staging folder
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert "terminated" in err and "rerun the same command" in err
    assert "Traceback" not in err
    left = [str(p.relative_to(out)) for p in out.rglob("*")] if out.exists() else []
    assert not [n for n in left if ".part" in n or ".incomplete" in n], left
    assert not part.exists() and not part.parent.exists()
