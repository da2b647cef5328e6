"""Issue 28: a cached product is never answered for code that changed. Every cache key
holds ``yieldao._io.source_fingerprint()`` (the package's source and data files), so an
edit of a physics function -- without a version bump -- recomputes on the next run."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import yieldao

SCRIPT = r"""
import json, sys
# the copy, not a development install's finder (an editable install maps "yieldao" to
# its source tree ahead of sys.path)
sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
sys.path.insert(0, sys.argv[2])
from yieldao.config import apply_overrides
from yieldao.defaults import Config
from yieldao.wavefront import series_modes
cfg = apply_overrides(Config(), ["series.n_frames=256", "series.n_pixels=32",
                                 "series.n_modes=4"])
basis, psd = series_modes("A", cfg, cache_dir=sys.argv[1])
print(json.dumps({"psd_sum": float(psd.psd_m2_per_hz.sum()), "file": __import__("yieldao").__file__}))
"""


def _run(pkg_parent: Path, cache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(pkg_parent), NUMBA_CACHE_DIR=str(cache / "numba"))
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(cache), str(pkg_parent)], env=env,
                         check=True,
                         capture_output=True, text=True, timeout=600).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_editing_a_physics_function_recomputes_the_cached_product(tmp_path):
    src = Path(yieldao.__file__).resolve().parent
    copy = tmp_path / "pkg"
    shutil.copytree(src, copy / "yieldao", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first = _run(copy, cache)
    assert Path(first["file"]).resolve().is_relative_to(copy.resolve())   # the copy runs
    again = _run(copy, cache)                     # unchanged code: answered from the cache
    assert again["psd_sum"] == first["psd_sum"]
    n_entries = len([p for p in cache.rglob("*.npz")])
    # a physics edit, the version unchanged: every modal PSD doubled
    psd_py = copy / "yieldao" / "wavefront" / "psd.py"
    psd_py.write_text(psd_py.read_text() + (
        "\n\n_unedited_modal_psd = modal_psd\n\n\n"
        "def modal_psd(*args, **kwargs):\n"
        "    import dataclasses\n"
        "    p = _unedited_modal_psd(*args, **kwargs)\n"
        "    return dataclasses.replace(p, psd_m2_per_hz=2 * p.psd_m2_per_hz)\n"))
    edited = _run(copy, cache)
    assert edited["psd_sum"] == 2 * first["psd_sum"]      # recomputed, not the cached one
    assert len([p for p in cache.rglob("*.npz")]) > n_entries
