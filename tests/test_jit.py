"""The package's compiled kernels (``yieldao._jit``): ahead-of-time compilation."""
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from yieldao._jit import array, compiled, precompile, scalar

CHECK = textwrap.dedent("""
    import numpy as np
    from yieldao._jit import precompile
    from yieldao.pipeline.demo import DEMO_KERNELS
    precompile(DEMO_KERNELS)
    assert all(len(k.signatures) == 1 for k in DEMO_KERNELS)
    # every public caller of a kernel, on small inputs
    from yieldao.wavefront import OPDSeries
    from yieldao.ao.optimize import evaluation_grid, transfer_integrals
    from yieldao.ao.stability import acceptable
    from yieldao.yields.catalog import load_catalog
    from yieldao.yields.completeness import (contrast_profiles, planet_photometry,
                                             planet_times_s)
    from yieldao.yields.examples import example_contrast_map
    from yieldao.yields.optimizer import concave_envelope
    from yieldao.defaults import YieldParams
    OPDSeries(np.ones((3, 8, 8), np.float32), np.ones((8, 8), bool), 0.01)
    f = np.linspace(0.0, 200.0, 101)
    grid = evaluation_grid(f, np.ones((2, f.size)) * 1e-24, 400.0)
    transfer_integrals(grid, [[0.3, 0.1]], [[0.2]])
    transfer_integrals(grid, [[0.3, 0.1]], [[0.2]], psd_rows=[1])
    acceptable(1 / 400.0, [[0.3, 0.1], [0.0, 0.0]], [[0.2], [1.0]])
    p = YieldParams(n_planets_per_star=50)
    cat = load_catalog()
    cat = cat.subset(cat.distance_pc < 6.0, "a few stars")
    cmap = example_contrast_map()
    phot = planet_photometry(cat, cmap, p)
    planet_times_s(phot, contrast_profiles(cmap, len(cat), 3.0, p=p), 0.5, 1e6)
    concave_envelope(np.arange(1.0, 6.0), np.sqrt(np.arange(1.0, 6.0)))
    print([len(k.signatures) for k in DEMO_KERNELS])
""")


def test_precompiled_signatures_are_those_the_callers_use():
    """After :func:`precompile`, calling every public wrapper of the demo's kernels adds no
    specialisation: each kernel's declared signature is the one its callers produce (else
    a worker would compile a second one despite the warm-up). In a new process, so that
    no other test's calls are counted."""
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    counts = eval(out.stdout.strip().splitlines()[-1])
    assert counts and all(n == 1 for n in counts), counts


def test_precompile_compiles_the_declared_signature_only_and_skips_undeclared():
    @compiled(signature=(array(np.float64, 1), scalar(np.float64)))
    def scaled_sum(x, k):
        s = 0.0
        for v in x:
            s += v * k
        return s

    @compiled
    def lazy(x):
        return x + 1

    precompile((scaled_sum, lazy))
    assert len(scaled_sum.signatures) == 1 and lazy.signatures == []
    assert scaled_sum(np.arange(4.0), 2.0) == pytest.approx(12.0)
    assert len(scaled_sum.signatures) == 1          # the call used the precompiled one
    precompile((scaled_sum,))                       # already compiled: left as it is
    assert len(scaled_sum.signatures) == 1
