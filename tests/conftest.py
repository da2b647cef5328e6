"""Session-wide fixtures: one content-keyed cache folder shared by the end-to-end tests
(series PCA and coronagraph sensitivities are keyed by content, so sharing is safe and
only saves time).

How the suite runs
------------------
``pytest`` (the CI command, ``.ci/run``; ``MPLBACKEND=Agg``) uses pyproject's addopts:
two xdist workers (``-n 2 --dist loadgroup``, the groups below) and, with pytest-randomly
installed (the ``test`` extra), a new random order on every run. The suite passes in
each of the three modes:

* two workers: ``pytest`` (3.5-4 min of wall time on 2 idle cores, measured);
* one process: ``pytest -n 0`` (5 min; its Dask and pool tests still start workers);
* a given random order: ``pytest -p randomly --randomly-seed=12345`` (the header line
  "Using --randomly-seed=N" of every run gives its seed; ``--randomly-seed=last``
  repeats the previous run's order); ``pytest -p no:randomly`` keeps the file order
  (and does not reseed). Each combines with ``-n 0``.

pytest-randomly shuffles the modules, then the tests within each module (a module stays
contiguous, so its module-scoped fixtures are built once); it reseeds ``random`` and
``numpy.random`` before each test (the package and its tests draw from seeded
``numpy.random.default_rng`` generators only). With ``-n 2`` every worker collects the
same shuffled order, and ``--dist loadgroup`` sends each ``xdist_group`` whole to one
worker (the groups with the most tests first, xdist's default; each group's tests in
the shuffled order). So no test may rely on another's side effects: a test that changes a
shared product (the ``reduced_demo`` folder, the ``shared_cache``) works on a copy, and
global state (environment, working folder, module attributes) changes only through
``monkeypatch``.
"""
from pathlib import Path

import pytest


def pytest_collection_modifyitems(config, items):
    """Two xdist workers (pyproject addopts): every test that uses the reduced main job
    runs on one worker (the session fixture is built once), and the other tests go by
    folder (a sub-package's shared fixtures, e.g. the coronagraph models) or by module
    (module-scoped fixtures), so that no expensive fixture is built on both workers."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    root = Path(__file__).resolve().parent
    for item in items:
        if "reduced_demo" in getattr(item, "fixturenames", ()):
            group = "reduced_demo"
        else:
            rel = Path(item.fspath).resolve().relative_to(root)
            group = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        item.add_marker(pytest.mark.xdist_group(SHARED_GROUPS.get(group, group)))


#: Groups that compute the same products into the worker's ``shared_cache`` and so must
#: share a worker: the regression pins of the dark-hole contrasts are the C predictive
#: scenario (1600 frames, 16 px) that ``tests/contrast/test_maps.py``'s module fixture
#: computes; on one worker it is optimised once (about 70 s saved on two workers).
SHARED_GROUPS = {"regression": "contrast"}


@pytest.fixture(scope="session", autouse=True)
def one_blas_thread():
    """One BLAS thread per test process, as in the package's process pools
    (:func:`yieldao.pipeline.sweep.one_blas_thread`): the suite's parallelism is its two
    xdist workers, and OpenBLAS threads on top oversubscribe the cores and spin."""
    import numpy  # noqa: F401  (load numpy's and scipy's BLAS before limiting them)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits
    with threadpool_limits(1):
        yield


@pytest.fixture(scope="session")
def shared_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("yieldao-cache")


#: Reduced main job: 1600 frames (4 s) on the 128-pixel pupil, magnitudes -4..10 every 2,
#: WFS sampling 64 px only for Fig. 12, 300 EECs per star, a time-domain check of 8000
#: frames and 100 pupil frames, the loop-rate study and the WFS comparison for the default
#: models only, 20 controlled modes in the random-segment case (used by the end-to-end and
#: the regression tests).
REDUCED_OVERRIDES = ("series.n_frames=1600", "series.n_modes=24", "loop.magnitude_max=10",
                     "loop.magnitude_step=2")


def reduced_demo_inputs():
    from yieldao.config import apply_overrides
    from yieldao.defaults import Config
    from yieldao.pipeline import DemoSettings
    from yieldao.pipeline.validate import ValidationSettings
    cfg = apply_overrides(Config(), list(REDUCED_OVERRIDES))
    settings = DemoSettings(n_planets_per_star=300, yield_magnitude_step=2.0,
                            npix_sweep=(64,), compare_series_yields=False,
                            validation=ValidationSettings(n_frames=8000, n_realisations=2,
                                                          n_pupil_frames=100,
                                                          n_truncation_frames=100),
                            rate_study_models=("photon+RON",), sensor_study=("zernike",),
                            random_controlled_modes=20, convention_planets_per_star=100)
    return cfg, settings


@pytest.fixture(scope="session")
def reduced_demo(tmp_path_factory):
    from yieldao.pipeline import run_demo
    out = tmp_path_factory.mktemp("demo")
    cfg, settings = reduced_demo_inputs()
    return out, run_demo(out, cfg, settings, progress=False)
