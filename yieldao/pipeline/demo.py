"""``yieldao demo``: the paper end to end on the embedded defaults.

Series A, B, C and random -> PCA modes and PSDs (Table 1, Figs. 1-2) -> AO on B
(integrator 1 kHz and predictive 100 Hz, Figs. 6-8) -> contrast maps for A/B/C with no AO,
integrator and predictive at the best of 100 Hz / 1 kHz (Fig. 10), the WFS-sampling and
loop-rate sweep on C (Fig. 12) and the random-segment case (Fig. 13) -> yields on C
(stable, LGS curve with and without AO, NGS weighted, NGS per star; floors 1/2 and 1/10;
Fig. 11) and a relative-yield comparison of A/B/C. Every stage reads the previous stage's
products through the public APIs; the expensive products are kept in the product store
``OUT/cache`` (:mod:`yieldao.pipeline.store`), so a second run only rewrites the tables,
figures and the report.

This module is the recipe's order of work: what is computed is data in
:mod:`~yieldao.pipeline.recipe` (:class:`DemoSettings`, the scenarios, the conventions),
where it runs is :mod:`~yieldao.pipeline.executor`, and each stage's products, tables and
figures are :mod:`yieldao.pipeline.stages`. Reduced Monte-Carlo and grid sizes of the
default run (``DemoSettings``; ``--full`` gives the paper's): EECs per star 1000 (1e4),
LGS yield sweep every 1 mag (0.5).
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from .._io import MANIFEST_NAME, atomic_path, write_manifest
from .._jit import precompile
from ..ao import optimize as ao_optimize
from ..ao import stability as ao_stability
from ..defaults import Config
from ..wavefront import products as wavefront_products
from ..yields import completeness as yields_completeness
from ..yields import optimizer as yields_optimizer
from ..yields import population as yields_population
from ..yields import revisits as yields_revisits
from .executor import Jobs, StageClock
from .recipe import DemoSettings, demo_magnitudes
from .report import write_report
from .results import DemoResults
from .stages.ao import lqg_residuals, ao_stage, rate_study, sensor_study
from .stages.contrast import contrast_maps, contrast_outputs, design_jobs, scenarios_cached
from .stages.validation import validation_stage
from .stages.stability import stability_stage
from .stages.wavefront import wavefront_jobs, wavefront_stage
from .stages.yields import yield_runs, yield_stage

# the stages' entry points, importable from here as before the split (studies, tests)
from .recipe import CONVENTION_STEPS, contrast_scenarios
from .stages.contrast import contrast_stage
from .stages.yields import better_control, margins_option, run_yields_cached

__all__ = ["DemoSettings", "run_demo", "DEMO_KERNELS", "wavefront_stage", "ao_stage",
           "rate_study", "sensor_study", "contrast_stage", "contrast_maps",
           "contrast_outputs", "yield_stage", "contrast_scenarios", "run_yields_cached",
           "better_control", "margins_option", "CONVENTION_STEPS"]


#: The compiled kernels the demo's processes call, in the order they first need them.
DEMO_KERNELS = (wavefront_products.KERNELS + ao_optimize.KERNELS + ao_stability.KERNELS
                + yields_completeness.KERNELS + yields_optimizer.KERNELS
                + yields_population.KERNELS + yields_revisits.KERNELS)


def run_demo(out_dir, config: Config = Config(), settings: DemoSettings = DemoSettings(),
             progress: bool = True) -> DemoResults:
    """Run the whole pipeline; write CSV tables, PNG figures and ``report.md``.

    Returns the typed :class:`~yieldao.pipeline.results.DemoResults` (its flat form,
    :meth:`~yieldao.pipeline.results.DemoResults.to_dict`, is ``results.json``).

    With ``settings.scheduler`` "auto" (default, on a multi-core machine) or "processes"
    the pieces run on a process pool (:func:`yieldao._pool.process_pool`: "forkserver",
    else "spawn"), so a script that calls this must guard its entry point with ``if
    __name__ == "__main__":`` (Python's rule for both start methods); ``scheduler="serial"``
    needs no guard.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # the output set is complete when MANIFEST.json is there: removed now, written last
    (out / MANIFEST_NAME).unlink(missing_ok=True)
    cache = str(out / "cache")
    mags = demo_magnitudes(config)
    t_start = time.perf_counter()
    stages = StageClock(progress, 5 + bool(settings.stability))
    # a rerun that finds every contrast scenario cached runs in this process: starting
    # the pool's workers would cost more than the whole rerun (warm target 10 s)
    warm = scenarios_cached(config, settings, cache)
    jobs = Jobs("serial" if warm else settings.scheduler, settings.n_workers)
    failed = True
    # one BLAS thread here as in the pool's workers (one_blas_thread): the pieces run in
    # parallel on processes, and BLAS results depend (at ~1e-9) on the thread count, so a
    # serial and a pooled demo give the same numbers; restored on return
    blas = threadpool_limits(1)
    try:
        # the series (on the pool), then the time-domain check, which depends on no other
        # stage and runs beside all of them (the pool takes jobs in submission order)
        series = wavefront_jobs(config, settings, cache, jobs)
        check = jobs.submit(validation_stage, out, config, settings, cache)
        if not warm:
            # while the workers start and compute the series, this process compiles every
            # kernel into numba's on-disk cache (or loads it), so that the workers load
            # them instead of each compiling them (~8 s per process in a new environment)
            precompile(DEMO_KERNELS)
        # once the series are in the cache, the pool starts the predictive designs and the
        # Kalman controller of Fig. 7 (the AO stage's one optimisation that no contrast
        # scenario shares; into the residual cache) while this process draws Figs. 1-2
        lqg = jobs.submit(lqg_residuals, config, settings, series["B"].result(), cache)
        for done in series.values():
            done.result()
        designs = design_jobs(config, settings, cache, jobs)
        products, table1, wavefront = wavefront_stage(out, config, settings, cache, series)
        stages.done("wavefront")
        # the contrast sweep runs before the AO figures: its scenarios optimise (on the
        # process pool) most of the controllers the AO stage and the loop-rate study draw,
        # which then come from the shared residual cache; the order changes no number
        maps, by = contrast_maps(config, settings, cache, progress, jobs, designs)
        runs = yield_runs(config, settings, by, cache, jobs)   # on the pool meanwhile
        comparison, contrast = contrast_outputs(out, config, settings, maps, cache)
        stages.done("contrast")
        lqg.result()
        ao = ao_stage(out, config, settings, products, cache)
        rates = rate_study(config, settings, products, cache)
        sensors = sensor_study(config, settings, products, cache)
        stages.done("ao")
        _, yields, single, ycomp, yconv, ycontrol = yield_stage(out, config, settings, by,
                                                                cache, runs)
        stages.done("yields")
        study = None
        if settings.stability:
            study = stability_stage(out, config, settings, cache, jobs, progress)
            stages.done("stability")
        validation = check.result()
        stages.done("check")
        failed = False
    finally:
        jobs.close(failed)
        stages.close()
        blas.restore_original_limits()
    conv = None if yconv is None else {
        r["convention"]: {k: float(v) for k, v in r.items()
                          if k not in ("convention", "change") and v == v}   # not NaN
        for r in yconv.to_dict("records")}
    results = DemoResults(wavefront, ao, tuple(map(float, mags)), rates, sensors, contrast,
                          yields, single, validation, dataclasses.asdict(settings),
                          time.perf_counter() - t_start, dict(stages.times), conv)
    with atomic_path(out / "results.json") as tmp:
        Path(tmp).write_text(json.dumps(results.to_dict(), indent=2, default=float))
    write_report(out, results, table1, comparison, ycomp, config, yconv, ycontrol, study)
    write_manifest(out)
    return results
