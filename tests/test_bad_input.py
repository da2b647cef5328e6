"""Bad input and faults through the command line (issue 15): a clear one-line message,
exit status 2, no traceback, nothing written half-way -- and no silent wrong answer.

Each silent-wrong case (stale cache of an edited cube, pupil/grid mismatch, a list option
split into characters, an edited cache file, a complex cube, ``--n-modes 0``, a high-pass
above Nyquist, an implausible star) fails on the code before issue 15. Cubes are tiny
(64 frames); the whole file runs in well under a minute.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from astropy.io import fits
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from yieldao.cli import main
from yieldao.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
N_FRAMES = 64
#: a fast contrast run: one scenario, two magnitudes, 16-px WFS, 10 modes
FAST = ["--controller", "integrator", "--npix", "16", "--mags", "0,10", "--wfs", "ideal",
        "--set", "series.n_modes=10"]


def run_cli(capsys, *argv):
    """(exit status, stdout, stderr) of ``yieldao argv`` in-process; an exception that
    escapes ``main`` is a traceback the user would see, so it fails the test."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:          # argparse's own errors (exit status 2)
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def assert_one_line_error(rc, err, *needles):
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if "error:" in ln]
    assert len(lines) == 1, err
    assert lines[0].startswith("yieldao ")
    assert "Traceback" not in err
    for n in needles:
        assert n.lower() in lines[0].lower(), lines[0]


@pytest.fixture(scope="module")
def cubes(tmp_path_factory):
    """Tiny OPD cubes: B on the 128-px LUVOIR-A pupil (64 frames), variants and faults."""
    from yieldao.wavefront import generate_series, write_opd_fits
    from yieldao.wavefront.products import OPDSeries
    d = tmp_path_factory.mktemp("cubes")
    s = generate_series("B", seed=0, n_frames=N_FRAMES, n_pixels=128)
    write_opd_fits(s, d / "b128.fits")
    raw = (d / "b128.fits").read_bytes()
    files = {"b128": d / "b128.fits", "dir": d, "series": s}
    (d / "empty.fits").write_bytes(b"")
    (d / "trunc.fits").write_bytes(raw[:len(raw) // 2])
    bad = bytearray(raw)
    bad[0:80] = b"X" * 80
    (d / "corrupt.fits").write_bytes(bytes(bad))
    (d / "text.fits").write_text("time,opd\n0,1e-9\n")
    cube = np.asarray(s.opd_m)
    fits.HDUList([fits.PrimaryHDU(), fits.ImageHDU(cube, name="OPD")]).writeto(
        d / "ext.fits")
    fits.HDUList([fits.PrimaryHDU(), fits.ImageHDU(cube[0], name="OPD")]).writeto(
        d / "ext2d.fits")
    nan_out = cube.copy()
    nan_out[:, ~s.mask] = np.nan
    fits.writeto(d / "nan_outside.fits", nan_out)
    nan_in = nan_out.copy()
    y0, x0 = np.argwhere(s.mask)[len(np.argwhere(s.mask)) // 2]
    nan_in[3, y0, x0] = np.nan
    fits.writeto(d / "nan_inside.fits", nan_in)
    np.save(d / "complex.npy", cube[:, :32, :32].astype(np.complex64) * (1 + 1j))
    np.save(d / "object.npy", np.array([1, "a", None], dtype=object), allow_pickle=True)
    for nf in (5, 30):
        write_opd_fits(OPDSeries(opd_m=cube[:nf], mask=s.mask, sample_interval_s=0.0025,
                                 name="short"), d / f"f{nf}.fits")
    # a circular pupil: 32 px (wrong grid) and 128 px (right grid, wrong pupil)
    for n in (32, 128):
        y, x = np.mgrid[:n, :n] - (n - 1) / 2
        m = np.hypot(x, y) < n / 2
        c = (np.random.default_rng(1).standard_normal((N_FRAMES, n, n)) * 1e-11 * m)
        write_opd_fits(OPDSeries(opd_m=c.astype(np.float32), mask=m,
                                 sample_interval_s=0.0025, name="circ"), d / f"circ{n}.fits")
    return files


# ------------------------------------------------------------ silent wrong answers
def _map(out: Path):
    from yieldao.contrast.fits_io import from_fits
    (f,) = sorted(out.glob("contrast_*.fits"))
    return from_fits(f)


def test_edited_cube_is_not_served_from_the_sweep_cache(cubes, tmp_path, capsys):
    """The sweep's cache key covers the file's content, not only its name: scaling the
    cube by 5 in place must scale the open-loop dynamic contrast by 25 exactly (the
    long-exposure contrast is linear in the modal variances)."""
    cube = tmp_path / "cube.fits"
    cube.write_bytes(cubes["b128"].read_bytes())
    argv = ["contrast", "--series", cube, "--out", tmp_path / "out", *FAST,
            "--controller", "open"]
    assert run_cli(capsys, *argv)[0] == 0
    first = _map(tmp_path / "out")
    with fits.open(cube, mode="update") as hdul:     # edit in place, same name and size
        hdul[0].data *= 5.0
    assert run_cli(capsys, *argv)[0] == 0
    again = _map(tmp_path / "out")
    static = first.static_dark_hole_mean
    assert again.static_dark_hole_mean == pytest.approx(static, rel=1e-9)
    np.testing.assert_allclose(again.dark_hole_mean - static,
                               25.0 * (first.dark_hole_mean - static), rtol=1e-4)


def test_pupil_other_than_the_coronagraphs_is_refused(cubes, tmp_path, capsys):
    # any grid is resampled onto the coronagraph's own (issue 25), but the modes must
    # live on the (LUVOIR-A) pupil of their grid
    d = cubes["dir"]
    rc, _, err = run_cli(capsys, "contrast", "--series", d / "circ32.fits",
                         "--out", tmp_path / "a", *FAST)
    assert_one_line_error(rc, err, "LUVOIR-A pupil", "make_pupil(32, telescope)")
    rc, _, err = run_cli(capsys, "contrast", "--series", d / "circ128.fits",
                         "--out", tmp_path / "b", *FAST)
    assert_one_line_error(rc, err, "LUVOIR-A pupil", "make_pupil(128, telescope)")


def test_list_config_value_is_never_split_into_characters(capsys):
    rc, _, err = run_cli(capsys, "config", "--set", "loop.rates_hz=fast")
    assert_one_line_error(rc, err, "loop.rates_hz", "'fast'")
    rc, out, _ = run_cli(capsys, "config", "--set", "loop.rates_hz=100,2000",
                         "--set", "wfs.pixels_sweep=8,16")
    assert rc == 0
    assert "rates_hz = [100.0, 2000.0]" in out and "pixels_sweep = [8, 16]" in out


@settings(max_examples=30, deadline=None)
@given(st.text(max_size=12))
def test_any_list_text_gives_numbers_or_a_named_error(text):
    from yieldao.config import apply_overrides
    from yieldao.defaults import Config
    try:
        cfg = apply_overrides(Config(), [f"loop.rates_hz={text}"])
    except InputError as exc:
        assert "loop.rates_hz" in str(exc)
    else:
        assert all(isinstance(r, float) for r in cfg.loop.rates_hz)
        assert cfg.loop.rates_hz


def test_edited_cache_file_is_recomputed(tmp_path):
    from yieldao.pipeline.sweep import run_sweep
    calls = []

    def compute(x):
        calls.append(x)
        return {"y": np.arange(3.0) * x}

    run_sweep([2, 3], compute, tmp_path, progress=False)
    (path,) = [p for p in tmp_path.glob("*.npz") if p.name.startswith("2")]
    with np.load(path) as data:
        payload = {k: data[k] for k in data.files}
    payload["y"] = payload["y"] + 1.0        # well-formed, same key, altered values
    with open(path, "wb") as fh:
        np.savez(fh, **payload)
    calls.clear()
    got = run_sweep([2, 3], compute, tmp_path, progress=False)
    assert calls == [2]
    np.testing.assert_array_equal(got[2]["y"], [0.0, 2.0, 4.0])


def test_complex_cube_is_refused_not_truncated(cubes, tmp_path, capsys):
    rc, _, err = run_cli(capsys, "modes", "--series", cubes["dir"] / "complex.npy",
                         "--frame-rate", "400", "--out", tmp_path / "o")
    assert_one_line_error(rc, err, "complex")
    assert not (tmp_path / "o").exists()


def test_zero_modes_and_highpass_above_nyquist_are_refused(cubes, tmp_path, capsys):
    rc, _, err = run_cli(capsys, "modes", "--n-modes", "0", "--out", tmp_path / "o")
    assert_one_line_error(rc, err, "--n-modes", ">= 1")
    rc, _, err = run_cli(capsys, "modes", "--series", "A", "--highpass-hz", "250",
                         "--out", tmp_path / "o")
    assert_one_line_error(rc, err, "Nyquist", "200")
    rc, _, err = run_cli(capsys, "modes", "--series", cubes["b128"], "--highpass-hz", "300",
                         "--out", tmp_path / "o")
    assert_one_line_error(rc, err, "Nyquist")
    assert not (tmp_path / "o").exists()


def _catalog(tmp_path, rows) -> Path:
    import pandas as pd
    path = tmp_path / "cat.csv"
    pd.DataFrame(rows, columns=["star_name", "distance_pc", "v_mag", "lbol_lsun",
                                "teff_k"]).to_csv(path, index=False)
    return path


def test_implausible_or_non_numeric_stars_are_dropped_with_reasons(tmp_path):
    from yieldao.yields.catalog import load_catalog
    cat = load_catalog(_catalog(tmp_path, [
        ("ok", 10.0, 5.0, 1.0, 5800.0), ("near", 0.001, 5.0, 1.0, 5800.0),
        ("bright", 10.0, -30.0, 1.0, 5800.0), ("text", "ten", 5.0, 1.0, 5800.0),
        ("ok2", 8.0, 4.0, 1.0, 5700.0)]))
    assert cat.name.tolist() == ["ok", "ok2"]
    reasons = dict(cat.dropped)
    assert "distance" in reasons["near"] and "0.001" in reasons["near"]
    assert "V magnitude" in reasons["bright"] and "-30" in reasons["bright"]
    assert "row 4" in reasons["text"] and "distance_pc" in reasons["text"] \
        and "'ten'" in reasons["text"]


# ------------------------------------------------------- one-line errors, not tracebacks
@pytest.mark.parametrize("name, needle", [
    ("empty.fits", "not a readable FITS"), ("trunc.fits", "not a readable FITS"),
    ("corrupt.fits", "not a readable FITS"), ("text.fits", "not a readable FITS"),
    ("object.npy", "Python objects"), ("ext2d.fits", "no 3-D image"),
    ("f5.fits", "at least 64"), ("f30.fits", "at least 64"),
    ("nan_inside.fits", "inside the pupil"), ("missing.fits", "neither")])
def test_bad_cube_files_give_one_line(cubes, tmp_path, capsys, name, needle):
    rc, _, err = run_cli(capsys, "modes", "--series", cubes["dir"] / name, "--frame-rate", "400",
                         "--out", tmp_path / "o")
    assert_one_line_error(rc, err, needle)
    assert not (tmp_path / "o").exists()


def test_data_in_an_extension_and_nan_outside_the_pupil_are_read(cubes):
    from yieldao.wavefront import load_opd_series
    ref = load_opd_series(cubes["b128"])
    for name in ("ext.fits", "nan_outside.fits"):
        s = load_opd_series(cubes["dir"] / name, sample_rate_hz=400.0)
        np.testing.assert_array_equal(s.mask, ref.mask)
        np.testing.assert_array_equal(s.opd_m, ref.opd_m)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=6000))
def test_any_bytes_named_fits_give_an_input_error(tmp_path, data):
    from yieldao.wavefront import load_opd_series
    path = tmp_path / "junk.fits"
    path.write_bytes(data)
    with pytest.raises(InputError):
        load_opd_series(path, sample_rate_hz=400.0)


@pytest.mark.parametrize("argv, needles", [
    (["--series", "nope"], ["'nope'", "neither"]),
    (["--npix", "abc"], ["--npix", "'abc'"]),
    (["--npix", "16,0"], ["--npix", ">= 1"]),
    (["--rates", "100,fast"], ["--rates", "'fast'"]),
    (["--workers", "0"], ["--workers", ">= 1"]),
    (["--controller", "pid"], ["controller"]),
    (["--mags", "0:x:1"], ["magnitudes"]),
    (["--yip-magnitude", "3.3", "--mags", "0,10"], ["--yip-magnitude"]),
])
def test_bad_contrast_options_give_one_line(tmp_path, capsys, argv, needles):
    rc, _, err = run_cli(capsys, "contrast", *argv, "--out", tmp_path / "o")
    assert_one_line_error(rc, err, *needles)
    assert not (tmp_path / "o").exists()


def test_unreachable_scheduler_fails_fast(tmp_path, capsys):
    import socket
    with socket.socket() as s:            # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    rc, _, err = run_cli(capsys, "contrast", "--series", "A", "--scheduler",
                         f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "2",
                         "--out", tmp_path / "o", *FAST)
    assert time.perf_counter() - t0 < 10
    assert_one_line_error(rc, err, "Dask scheduler", f"127.0.0.1:{port}")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", [
    ["modes", "--series", "A"], ["contrast", "--series", "A"],
    ["yield", "--contrast", "x.fits"], ["demo"],
    ["coronagraph", "--series", "A"], ["ao", "--series", "A"]])
def test_output_folder_that_is_a_file_is_refused_first(tmp_path, capsys, monkeypatch,
                                                       command):
    # refused before any work: every command's work is a trap (it was a clock, < 5 s,
    # which a loaded machine can miss while starting the demo's pool server)
    from yieldao.cli import _stage_modules
    started = []
    for mod in _stage_modules():
        monkeypatch.setattr(mod, "run", lambda *a, **k: started.append(a) or 0)
    blocker = tmp_path / "file"
    blocker.write_text("I am a file")
    for out in (blocker, blocker / "sub"):
        rc, _, err = run_cli(capsys, *command, "--out", out)
        assert_one_line_error(rc, err, "--out", "is a file")
        assert started == []
    assert blocker.read_text() == "I am a file"


def test_read_only_output_folder_is_refused_first(tmp_path, capsys, monkeypatch):
    import tempfile

    import yieldao._io as yio
    ro = tmp_path / "ro"
    ro.mkdir()
    real = tempfile.mkstemp

    def mkstemp(*a, dir=None, **k):       # root ignores chmod: simulate EACCES
        if Path(dir) == ro:
            raise PermissionError(13, "Permission denied")
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(yio.tempfile, "mkstemp", mkstemp)
    for command in (["yield", "--contrast", "x.fits"], ["modes", "--series", "A"]):
        rc, _, err = run_cli(capsys, *command, "--out", ro / "sub")
        assert_one_line_error(rc, err, "not writable", "Permission denied")
    assert list(ro.iterdir()) == []


def test_ctrl_c_says_where_the_sweep_stopped_and_a_rerun_resumes(cubes, tmp_path, capsys,
                                                                 monkeypatch):
    import yieldao.pipeline.commands.contrast as ccli
    from yieldao.pipeline.scenario import scenario_sweep_compute
    calls = []

    def interrupted(task):
        calls.append(task.scenario.n_pix)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return scenario_sweep_compute(task)

    monkeypatch.setattr(ccli, "scenario_sweep_compute", interrupted)
    args = ["contrast", "--series", cubes["b128"], "--out", tmp_path / "o", *FAST,
            "--controller", "open", "--npix", "16,32"]
    rc, _, err = run_cli(capsys, *args)
    assert rc == 130
    assert "interrupted with 1 of 2 done" in err and "Rerun the same command" in err
    assert "Traceback" not in err
    assert not list((tmp_path / "o").glob("contrast_*.fits"))
    calls.clear()
    rc, _, err = run_cli(capsys, *args)
    assert rc == 0 and calls == [32]          # only the unfinished one


def test_subprocess_has_no_traceback_and_debug_shows_it(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = ["contrast", "--series", "nope", "--out", str(tmp_path / "o")]
    p = subprocess.run([sys.executable, "-m", "yieldao.cli", *argv], capture_output=True,
                       text=True, env=env, cwd=tmp_path)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().startswith("yieldao contrast: error:")
    assert len(p.stderr.strip().splitlines()) == 1
    with pytest.raises(InputError, match="nope"):      # --debug lets the traceback through
        main([*argv, "--debug"])


def test_modes_fits_records_date_version_and_input_hash(cubes, tmp_path, capsys):
    import hashlib

    from yieldao import __version__
    rc, _, err = run_cli(capsys, "modes", "--series", cubes["b128"], "--n-modes", "3",
                         "--out", tmp_path / "m")
    assert rc == 0 and "yieldao modes" in err and "PCA of 64 frames" in err  # tqdm, stderr
    hdr = fits.getheader(tmp_path / "m" / "modes.fits")
    assert hdr["SRCSHA"] == hashlib.sha256(cubes["b128"].read_bytes()).hexdigest()
    assert hdr["CREATOR"] == f"yieldao {__version__}" and hdr["DATE"].startswith("20")
