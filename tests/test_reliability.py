"""Issue 29: no silent wrong answer from a catalogue or a cube, every error before the work
and in the user's words. Each case goes through the command line, as a user would."""
import importlib.util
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
from yieldao.cli import build_parser, main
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


# ----------------------------------------------------------------------------- front door (issue 36)
def test_a_setup_pruned_for_one_floor_refuses_a_smaller_one():
    """Issue 36: prepare() prunes the planets no scenario detects at min(floors) and
    run_scenarios() took other floors: measured on 9424db0, the stable yield at floor
    0.02 was 7.33 EECs from a setup pruned at 2.0 against 7.89 from one pruned at 0.02.
    The setup records its floor; a smaller one is refused naming both."""
    from yieldao.defaults import YieldParams
    from yieldao.errors import InputError
    from yieldao.yields.scenarios import prepare, run_scenarios
    cat = load_catalog()
    cat = cat.subset(cat.distance_pc < 8.0, "test: d < 8 pc")
    p = YieldParams(n_planets_per_star=200, mission_time_yr=0.25, survey_model="single-visit")
    cmap = example_contrast_map()
    coarse = prepare(cmap, catalog=cat, params=p, floor_fractions=(2.0,))
    fine = prepare(cmap, catalog=cat, params=p, floor_fractions=(0.02, 2.0))
    assert (coarse.pruned_for_floor, fine.pruned_for_floor) == (2.0, 0.02)
    assert coarse.n_planets_pruned > fine.n_planets_pruned
    with pytest.raises(InputError, match=r"0\.02.*pruned for \(2\)"):
        run_scenarios(coarse, (0.02,), ("stable",))
    at_fine = run_scenarios(fine, (0.02,), ("stable",))[0].yield_eecs
    # the floors it was pruned for (and larger) still run, and the pruning is exact: the
    # planets only a floor below 2 detects contribute nothing at 2 (same LP, same grid)
    at_two = [run_scenarios(s, (2.0,), ("stable",))[0].yield_eecs for s in (coarse, fine)]
    assert at_two[0] == pytest.approx(at_two[1], rel=1e-6)
    assert at_fine > at_two[0]


def _one_line_error(capsys, command: str, *needles: str) -> str:
    """The stderr of a refused ``yieldao command``: one line ``yieldao command: error:
    ...`` naming every one of ``needles``, no traceback."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and "internal error" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"yieldao {command}: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, err)
    return lines[0]


@pytest.mark.parametrize("overrides, needle", [
    (["yields.allow_map_mismatch=maybe"], "is not a boolean"),       # read as False
    (["yields.allow_map_mismatch=2"], "is not a boolean"),
    (["series.n_frames=" + "9" * 400], "too large"),                  # internal error
    (["wfs.read_noise_e=" + "9" * 400], "too large"),
    (["loop.rates_hz=100," + "9" * 400], "too large"),
    (["coronagraph.pupil_npix=9000"], "[8, 4096]"),                   # no upper bound
    (["coronagraph.design_pupil_npix=3000"], "[8, 2048]"),          # its 2N check: 6000
])
def test_a_mistyped_config_value_is_a_one_line_error(capsys, overrides, needle):
    assert main(["config", *[a for o in overrides for a in ("--set", o)]]) == 2
    line = _one_line_error(capsys, "config", needle)
    assert overrides[0].split("=")[0] in line and len(line) < 300


def test_spellings_of_a_boolean_are_read_as_such(capsys):
    from yieldao.config import load_config
    for text, value in (("true", True), ("Yes", True), ("on", True), ("1", True),
                        ("false", False), ("NO", False), ("off", False), ("0", False)):
        cfg = load_config(overrides=[f"yields.allow_map_mismatch={text}"])
        assert cfg.yields.allow_map_mismatch is value, text


def test_a_config_file_that_is_not_utf8_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes('[yields]\nmission_time_yr = 1.0 # d\xe9j\xe0\n'.encode("latin-1"))
    assert main(["config", "--config", str(path)]) == 2
    _one_line_error(capsys, "config", "not UTF-8")


def test_the_pupil_size_has_one_bound_in_every_path(tmp_path, capsys):
    """coronagraph.pupil_npix had no upper bound in the config rules while the command
    capped it at 8192 and the renderer at 4096 (an error from deep inside)."""
    from yieldao.defaults import CONFIG_RULES, MAX_PUPIL_NPIX
    for key in ("pupil_npix", "sensitivity_pupil_npix"):
        assert CONFIG_RULES["coronagraph"][key].hi == MAX_PUPIL_NPIX
    assert CONFIG_RULES["coronagraph"]["design_pupil_npix"].hi == MAX_PUPIL_NPIX // 2
    assert main(["coronagraph", "--series", "A", "--pupil-npix", str(MAX_PUPIL_NPIX + 2),
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    _one_line_error(capsys, "coronagraph", "--pupil-npix")


def _rated_cube(path, rate_hz=400.0, n_frames=400):
    cube = (np.random.default_rng(1).normal(size=(n_frames, 32, 32)) * 1e-11).astype("f4")
    fits.PrimaryHDU(cube, header=fits.Header([("RATE_HZ", rate_hz)])).writeto(path)
    return path


def test_a_frame_rate_that_contradicts_the_file_is_refused_unless_told(tmp_path, capsys):
    """--frame-rate silently replaced the file's own RATE_HZ (PSD frequencies scaled
    2.5x); now a conflict is refused, the same rate passes, and --override-frame-rate
    says the given one wins."""
    path = _rated_cube(tmp_path / "c.fits")
    argv = ["modes", "--series", str(path), "--n-modes", "3", "--no-progress"]
    assert main([*argv, "--frame-rate", "1000", "--out", str(tmp_path / "a")]) == 2
    line = _one_line_error(capsys, "modes", "RATE_HZ")
    assert "400 Hz" in line and "1000 Hz" in line and "--override-frame-rate" in line
    assert _files(tmp_path / "a") == []
    assert main([*argv, "--frame-rate", "400", "--out", str(tmp_path / "b")]) == 0
    assert main([*argv, "--frame-rate", "1000", "--override-frame-rate",
                 "--out", str(tmp_path / "c")]) == 0
    f_b, f_c = (pd.read_csv(tmp_path / d / "psd.csv", comment="#").iloc[:, 0].max()
                for d in "bc")
    assert f_b == pytest.approx(200.0) and f_c == pytest.approx(500.0)   # Nyquist
    bad = tmp_path / "bad.fits"
    fits.PrimaryHDU(np.zeros((8, 4, 4), "f4"), header=fits.Header([("RATE_HZ", "fast")])
                    ).writeto(bad)
    assert main(["modes", "--series", str(bad), "--out", str(tmp_path / "d"),
                 "--no-progress"]) == 2
    _one_line_error(capsys, "modes", "RATE_HZ")


@pytest.mark.parametrize("command", ["contrast", "stability", "demo"])
@pytest.mark.parametrize("address", ["tcp://host:99999", "tcp://[::1", "tcp://a b:80",
                                     "tcp://:8786", "nowhere"])
def test_a_malformed_scheduler_is_a_usage_error(tmp_path, capsys, command, address):
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args([command, "--scheduler", address])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "argument --scheduler" in err and "Traceback" not in err


@pytest.mark.parametrize("value", ["nan", "-3", "0", "inf", "soon"])
def test_a_bad_scheduler_timeout_is_a_usage_error(capsys, value):
    for command in ("contrast", "stability"):
        assert main([command, "--scheduler-timeout", value, "--out", "unused"]) == 2
        err = capsys.readouterr().err
        assert "argument --scheduler-timeout" in err and "Traceback" not in err


@pytest.fixture
def not_a_scheduler():
    """A loopback service that answers like a web server, not a Dask scheduler (what an
    unreachable address behind a proxy answered: distributed read it as a 3 EiB frame
    and raised MemoryError, an internal error)."""
    import socket
    import threading
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    srv.settimeout(0.2)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            with conn:
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 4)
    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    stop.set()
    thread.join(2)
    srv.close()


@pytest.mark.parametrize("command", ["contrast", "demo"])
def test_a_service_that_is_not_a_scheduler_is_refused_before_any_work(
        tmp_path, capsys, monkeypatch, not_a_scheduler, command):
    import yieldao.pipeline.commands.demo as demo_cmd
    def no_work(*a, **k):
        raise AssertionError("work started before the scheduler was checked")
    monkeypatch.setattr(contrast_cmd, "run_sweep", no_work)
    monkeypatch.setattr(demo_cmd, "run_demo", no_work)
    extra = ["--series", "A", "--npix", "16", "--scheduler-timeout", "5"] \
        if command == "contrast" else []
    assert main([command, *extra, "--scheduler", not_a_scheduler,
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    _one_line_error(capsys, command, "cannot connect to the Dask scheduler")
    assert main([command, *extra, "--scheduler", "tcp://127.0.0.1:1",   # refused port
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    _one_line_error(capsys, command, "cannot reach the Dask scheduler")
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


def _inside_a_write(tmp_path, code: str, *argv: str):
    """Start ``python -c code READY *argv`` and wait until it says, in the file READY
    (renamed into place), that it is inside an atomic write: (the process, the partial
    file it holds open). No sleep guess: the test signals a process that is certainly
    mid-write."""
    ready = tmp_path / "ready"
    ready.unlink(missing_ok=True)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    proc = subprocess.Popen([sys.executable, "-c", code, str(ready), *argv], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not ready.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the process never reached the write (exit {proc.wait()}): "
                        f"{proc.communicate()[1][-2000:]}")
        time.sleep(0.02)
    part = Path(ready.read_text())
    assert part.is_file() and ".part" in part.name       # mid-write
    return proc, part


def test_sigterm_ends_like_ctrl_c(tmp_path):
    """SIGTERM in the middle of a write (no sleep guess: the command says when it is
    there) ends like Ctrl-C: exit 143, one line, the staging folder and the ``.part`` file
    removed. (It slept 8 s and assumed the command was still running: on a fast machine
    it had finished, exit 0.)"""
    out = tmp_path / "o"
    proc, part = _inside_a_write(tmp_path, BLOCKED_IN_A_WRITE, "modes", "--series", "C",
                                 "--set", "series.n_frames=200", "--set", "series.n_pixels=32",
                                 "--n-modes", "8", "--out", str(out), "--no-progress")
    try:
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


#: A product store's write that blocks inside its atomic write (argv[2]: the file).
BLOCKED_IN_A_STORE_WRITE = textwrap.dedent("""
    import os, sys, time
    from pathlib import Path
    from yieldao._io import atomic_path

    with atomic_path(Path(sys.argv[2])) as tmp:
        tmp.write_bytes(b"half an entry")
        Path(sys.argv[1] + ".tmp").write_text(str(tmp))
        os.replace(sys.argv[1] + ".tmp", sys.argv[1])
        while True:
            time.sleep(0.1)
""")


def test_what_a_killed_run_leaves_is_swept_by_the_next(tmp_path, capsys):
    """A run killed by SIGKILL left .incomplete-* staging folders and *.part.npz files
    that later successful runs never removed. Made here by the real writers, killed
    inside them; the next run into the folder removes them and says so, and leaves a
    partial file of a live process (this one) and another host's alone."""
    out = tmp_path / "o"
    cube = _cube(tmp_path / "c.npy")
    argv = ["modes", "--series", str(cube), "--frame-rate", "400", "--n-modes", "4",
            "--out", str(out), "--no-progress"]
    for code, args in ((BLOCKED_IN_A_WRITE, argv),        # a staged command's output
                       (BLOCKED_IN_A_STORE_WRITE, [str(out / "cache" / "x.npz")])):
        proc, _ = _inside_a_write(tmp_path, code, *args)
        proc.kill()
        proc.communicate(timeout=30)
    left = [p.name for p in out.rglob("*")]
    assert any(n.startswith(".incomplete-") for n in left), left
    assert any(".part" in n for n in left), left
    from yieldao._io import _owner_tag
    mine = out / "cache" / f".y.npz.{_owner_tag()}.abcd1234.part.npz"     # live: this pid
    other = out / "cache" / ".y.npz.elsewhere-1.abcd1234.part.npz"         # another host
    old = out / "cache" / ".z.npz.abcd1234.part.npz"                       # no owner, old
    for p in (mine, other, old):
        p.write_bytes(b"x")
    os.utime(old, (time.time() - 2 * 86400,) * 2)
    assert main(["modes", "--series", str(cube), "--frame-rate", "400", "--n-modes", "4",
                 "--out", str(out), "--no-progress"]) == 0
    assert "removed 3 partial file(s)" in capsys.readouterr().err
    left = sorted(p.name for p in out.rglob("*") if p.name.startswith("."))
    assert left == sorted([mine.name, other.name]), left

# ----------------------------------------------------------------------------- user pupil files (issue 36)
def _pupil_file(path, edit=None, n=64):
    """LUVOIR-B's pupil at ``n`` px as a user's file, its primary header (and arrays)
    changed by ``edit(hdul)``."""
    from yieldao.defaults import TELESCOPE_PRESETS
    from yieldao.wavefront.pupil import make_pupil, write_pupil_fits
    write_pupil_fits(make_pupil(n, TELESCOPE_PRESETS["luvoir-b"]), path, off_axis=True)
    if edit is not None:
        with fits.open(path, mode="update") as hdul:
            edit(hdul)
    return path


def _set(card, value):
    def edit(hdul):
        hdul[0].header[card] = value
    return edit


def _dark_segment(hdul):
    seg = hdul["SEGMENTS"].data
    hdul[0].data[seg == 7] = 0.0          # segment 7 labelled but no light on it


@pytest.mark.parametrize("edit, needles", [
    (_set("DIAMETER", 8e6), ["DIAMETER", "8e+06", "[0.5, 100] m"]),
    (_set("DIAMETER", "eight"), ["DIAMETER", "'eight'", "not a number"]),
    (_set("INSCRIBD", "wide"), ["INSCRIBD", "'wide'", "not a number"]),
    (_set("SEGRAD", -0.5), ["SEGRAD", "-0.5"]),
    (_set("OFFAXIS", "maybe"), ["OFFAXIS", "'maybe'", "not a boolean"]),
    (_set("OFFAXIS", 2), ["OFFAXIS", "not a boolean"]),
    (_dark_segment, ["SEGMENTS", "segment 7", "no open pixel"]),
    # the array is 8 m wide, its pupil 8 m across: a stated 9 m is not that raster
    (_set("CIRCUMD", 9.0), ["CIRCUMD", "9 m"]),
    # DIAMETER read as the pupil's diameter on a 10 % padded array shrinks every length
    # of the raster by 10 %: the stated inscribed diameter no longer fits it
    (_set("INSCRIBD", 6.7 * 1.1), ["INSCRIBD", "7.37 m", "array's width"]),
], ids=["DIAMETER-8e6", "DIAMETER-text", "INSCRIBD-text", "SEGRAD-negative", "OFFAXIS-maybe",
        "OFFAXIS-2", "dark-segment", "CIRCUMD-off", "INSCRIBD-off"])
def test_a_bad_pupil_file_card_is_one_line_naming_the_file_and_card(tmp_path, capsys, edit,
                                                                     needles):
    path = _pupil_file(tmp_path / "pupil.fits", edit)
    assert main(["telescopes", "--telescope", str(path), "--pupil-npix", "64"]) == 2
    err = _one_line_error(capsys, "telescopes", "pupil.fits", *needles)
    assert "telescope." not in err          # not a configuration key the user never set


def test_a_truncated_pupil_file_is_one_line_naming_the_file(tmp_path, capsys):
    whole = _pupil_file(tmp_path / "whole.fits").read_bytes()
    for cut in (0.5, 0.9):
        path = tmp_path / f"cut{cut}.fits"
        path.write_bytes(whole[:int(len(whole) * cut)])
        assert main(["telescopes", "--telescope", str(path), "--pupil-npix", "64"]) == 2
        _one_line_error(capsys, "telescopes", path.name, "not a readable pupil FITS file",
                        "truncated")


@pytest.mark.parametrize("value, off_axis", [(True, True), (False, False), ("F", False),
                                             ("false", False), (" T ", True), (0, False),
                                             (1, True)])
def test_offaxis_reads_a_fits_logical_and_its_unambiguous_spellings(tmp_path, value,
                                                                     off_axis):
    from yieldao.wavefront.pupil import telescope_from_pupil_file
    path = _pupil_file(tmp_path / "p.fits", _set("OFFAXIS", value))
    assert telescope_from_pupil_file(path).off_axis is off_axis


def test_a_numeric_string_card_is_read_as_its_number(tmp_path):
    from yieldao.wavefront.pupil import telescope_from_pupil_file
    path = _pupil_file(tmp_path / "p.fits", _set("INSCRIBD", "6.70"))
    assert telescope_from_pupil_file(path).inscribed_diameter_m == 6.7   # float("6.70")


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
    ("stellar_intens.fits", "PIXSCALE", 0.0, "PIXSCALE = 0 [lambda/D per pixel] is outside"),
    ("stellar_intens.fits", "PIXSCALE", -0.25, "PIXSCALE = -0.25 [lambda/D per pixel] is "),
    ("stellar_intens.fits", "PIXSCALE", "nan", "PIXSCALE = 'nan' is not a number"),
    ("stellar_intens.fits", "PIXSCALE", None, "has no PIXSCALE header card"),
    ("stellar_intens.fits", "PIXSCALE", "a third", "PIXSCALE = 'a third' is not a number"),
    ("stellar_intens.fits", "D", 0.0, "D = 0 [m] is outside the allowed range (0, "),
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
    _one_line_error(capsys, "yield", "--yip ", name, needle)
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
