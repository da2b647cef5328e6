"""The pool workers' initializer (yieldao._pool.init_worker): freed memory is
reused for the next arrays, so a large temporary allocated again costs no page faults."""
import subprocess
import sys
import textwrap

import pytest

_PROBE = textwrap.dedent("""
    import resource, sys
    import numpy as np
    from yieldao._pool import reuse_freed_memory
    if sys.argv[1] == "reuse" and not reuse_freed_memory():
        print("unsupported"); raise SystemExit
    def faults():
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    x = np.ones(8_000_000); del x          # a 64 MB temporary, freed
    f0 = faults()
    for _ in range(5):
        y = np.ones(8_000_000); del y      # the same size again, five times
    print(faults() - f0)
""")


def _faults(mode: str) -> str:
    return subprocess.run([sys.executable, "-c", _PROBE, mode], capture_output=True,
                          text=True, check=True).stdout.strip()


def test_freed_memory_is_reused_without_page_faults():
    got = _faults("reuse")
    if got == "unsupported":
        pytest.skip("this C library has no mallopt")
    # 5 x 64 MB is ~78k pages of 4 KiB: reused memory needs almost none, while the
    # default (a fresh mmap per array) faults on every page again (fewer faults with
    # transparent huge pages, which numpy requests: ~4k here, each zeroing 2 MiB)
    assert int(got) < 500
    default = int(_faults("default"))
    if default < 1_000:
        pytest.skip("this C library reuses freed memory by default")
    assert int(got) < default / 4
