"""The demo's stability-by-telescope stage (issue 30, ``yieldao demo --stability``)."""
from __future__ import annotations

from pathlib import Path

from ...defaults import STABILITY_SHAPES, Config
from ..executor import Jobs
from ..recipe import DemoSettings
from ..stability import StabilityStudy, run_stability, write_stability_outputs


def stability_stage(out: Path, cfg: Config, s: DemoSettings, cache: str, jobs: Jobs,
                    progress: bool) -> StabilityStudy:
    """:func:`~yieldao.pipeline.stability.run_stability` of ``s.stability_telescopes`` on
    the demo's pool and product store (its finished tasks under the cache; the demo
    telescope's C-shaped maps at k = 1 are the demo's own), written to
    ``out/stability``."""
    study = run_stability(list(s.stability_telescopes), STABILITY_SHAPES, s.stability_scales, cfg,
                          Path(cache) / "stability", n_planets_per_star=s.n_planets_per_star,
                          seed=s.seed, store=cache, scheduler=jobs.sweep, progress=progress)
    write_stability_outputs(study, out / "stability")
    return study
