"""The dynamic wavefront error each telescope tolerates (issue 30): ``yieldao stability``.

For each telescope (a preset of :data:`yieldao.defaults.TELESCOPE_PRESETS` or a user's
pupil file) and each series shape (B, C: the synthetic families drawn on that telescope's
own segments with Table 1's variance fractions), the series is scaled by k (open-loop RMS
= k x 9.9 or 114 pm) and, at each k, contrast maps without AO and with predictive control
(the paper's best of 100 Hz / 1 kHz, Zernike WFS of 64 px, the telescope's own APLC) feed
the yield engine. The requirement of each option -- no AO, NGS (each star its own guide
star), LGS at V = -4 -- is the largest open-loop RMS at which the yield relative to the
telescope's own stable yield still reaches 90 % (and 50 %), interpolated in log RMS
between the scales (">" when met over the whole range, "<" when never).

Both halves run on the sweep API (:func:`yieldao.pipeline.sweep.run_sweep`): the contrast
maps as :class:`~yieldao.pipeline.scenario.SweepTask`, the yields as :class:`YieldTask`,
serially, on local processes or on a Dask cluster, each finished task saved at once (an
interrupted study resumes), the numbers the same whichever way it runs.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .._io import atomic_path, content_key, markdown_table
from .._plotting import pyplot, save_figure
from ..defaults import (SERIES_TOTAL_RMS_PM, STABILITY_FLOOR, STABILITY_SHAPES,
                        STABILITY_TARGETS, Config, YieldParams)
from ..errors import InputError
from .scenario import (PAPER_RATES_HZ, WFS_NPIX, ContrastScenario, SweepTask,
                       compute_contrast, scenario_sweep_compute)
from .stages.yields import run_yields_cached
from .sweep import run_sweep
from .telescopes import with_telescope

__all__ = ["OPTIONS", "TARGETS", "SHAPES", "YieldTask", "StabilityStudy", "stability_tasks",
           "run_stability", "requirement", "summarise", "plot_stability",
           "stability_markdown", "write_stability_outputs", "STABILITY_FLOOR"]

#: (column label, yield scenario) of the options compared.
OPTIONS = (("no AO", "no-ao"), ("NGS", "ngs"), ("LGS V=-4", "lgs"))
#: Fractions of the stable yield a requirement keeps; the shapes scaled.
TARGETS, SHAPES = STABILITY_TARGETS, STABILITY_SHAPES
#: The LGS magnitude of the "LGS" option [mag] (the paper's brightest LGS case).
LGS_MAGNITUDE = -4.0


@dataclass(frozen=True)
class YieldTask:
    """One (telescope, shape, scale) point of the yield half: the contrast tasks of its
    predictive and open-loop maps (their maps come from the product store the contrast
    half filled), the survey parameters and the noise-floor fraction (picklable,
    content-keyed)."""

    telescope: str
    shape: str
    rms_scale: float
    with_ao: SweepTask
    no_ao: SweepTask
    params: YieldParams
    floor: float

    def label(self) -> str:
        return f"yield-{Path(self.telescope).stem}-{self.shape}-k{self.rms_scale:g}"

    def cache_key(self) -> str:
        return content_key(self.telescope, self.shape, self.rms_scale,
                           self.with_ao.cache_key(), self.no_ao.cache_key(), self.params,
                           self.floor)


def yield_task_compute(task: YieldTask) -> dict:
    """Module-level (picklable) sweep function: stable EECs and the relative yield of
    each of :data:`OPTIONS` (in their order)."""
    maps = [compute_contrast(t.scenario, t.config, t.store) for t in (task.with_ao, task.no_ao)]
    summ, _ = run_yields_cached(*maps, task.params, (task.floor,), np.array([LGS_MAGNITUDE]),
                                ("stable",) + tuple(s for _, s in OPTIONS), task.with_ao.store)
    rel = [float(summ[summ.scenario == s].relative_yield.iloc[0]) for _, s in OPTIONS]
    stable = float(summ[summ.scenario == "stable"].yield_eecs.iloc[0])
    return {"stable_eecs": np.array([stable]), "relative_yield": np.array(rel)}


def stability_tasks(telescopes, shapes, scales, config: Config, seed: int = 0,
                    store: str | None = None, configs: dict | None = None) -> list:
    """The contrast half: one :class:`SweepTask` per telescope, shape, scale and
    controller (open loop, predictive), each with its telescope's configuration
    (``configs``: telescope -> configuration, when the caller has them; else
    :func:`~yieldao.pipeline.telescopes.with_telescope` of ``config``)."""
    configs = configs or {tel: with_telescope(config, tel) for tel in telescopes}
    tasks = []
    for tel in telescopes:
        tcfg = configs[tel]
        mags = tuple(tcfg.loop.magnitude_grid())
        for shape in shapes:
            for k in scales:
                for c in ("open", "predictive"):
                    tasks.append(SweepTask(ContrastScenario(
                        shape, c, PAPER_RATES_HZ, WFS_NPIX, mags, seed=seed,
                        rms_scale=float(k)), tcfg, store))
    return tasks


@dataclass(frozen=True)
class StabilityStudy:
    """The study's product: ``table`` (one row per telescope, shape and scale: open-loop
    RMS [pm], stable EECs, relative yield of each option) and ``summary`` (the
    requirement [pm] of each telescope, shape and option at each of :data:`TARGETS`)."""

    table: pd.DataFrame
    summary: pd.DataFrame
    floor: float
    scales: tuple
    n_planets_per_star: int


def _check(telescopes, shapes, scales, floor):
    if not telescopes:
        raise InputError("--telescopes: give at least one telescope")
    bad = [s for s in shapes if s not in SHAPES]
    if bad or not shapes:
        raise InputError(f"--shapes {','.join(shapes)}: each must be one of {list(SHAPES)}")
    scales = [float(k) for k in scales]
    if len(scales) < 2 or any(not k > 0 for k in scales) or np.any(np.diff(scales) <= 0):
        raise InputError(f"--scales {scales}: at least two, > 0 and increasing (the "
                         "requirement is interpolated between them)")
    if not 0 < floor <= 1:
        raise InputError(f"--floor {floor} must be in (0, 1]")
    return scales


def run_stability(telescopes, shapes, scales, config: Config, out, *,
                  floor: float = STABILITY_FLOOR,
                  n_planets_per_star: int = YieldParams.n_planets_per_star, seed: int = 0,
                  store: str | None = None,
                  scheduler=None, n_workers: int | None = None, progress: bool = True,
                  connect_timeout_s: float = 10.0) -> StabilityStudy:
    """Run the study (both halves on the sweep API; finished tasks under ``out``, the
    products in ``store``, default ``out/cache``)."""
    scales = _check(list(telescopes), list(shapes), scales, floor)
    out = Path(out)
    # the yield tasks read the maps from the store the contrast tasks filled
    store = store or str(out / "cache")
    configs = {tel: with_telescope(config, tel) for tel in telescopes}
    tasks = stability_tasks(telescopes, shapes, scales, config, seed, store, configs)
    kw = dict(scheduler=scheduler, n_workers=n_workers, progress=progress,
              connect_timeout_s=connect_timeout_s)
    run_sweep(tasks, scenario_sweep_compute, out / "contrast", desc="contrast maps", **kw)
    by = {(t.config.telescope, t.scenario.series, t.scenario.rms_scale, t.scenario.controller):
          t for t in tasks}
    ytasks = []
    for tel in telescopes:
        tcfg = configs[tel]
        params = dataclasses.replace(tcfg.yields, n_planets_per_star=int(n_planets_per_star))
        for shape in shapes:
            for k in scales:
                key = (tcfg.telescope, shape, k)
                ytasks.append(YieldTask(tel, shape, k, by[key + ("predictive",)],
                                        by[key + ("open",)], params, float(floor)))
    done = run_sweep(ytasks, yield_task_compute, out / "yields", desc="yields", **kw)
    rows = []
    for t in ytasks:
        r = done[t]
        row = {"telescope": t.telescope, "shape": t.shape, "rms_scale": t.rms_scale,
               "open_loop_rms_pm": SERIES_TOTAL_RMS_PM[t.shape] * t.rms_scale,
               "stable_eecs": float(r["stable_eecs"][0])}
        row.update({label: float(v) for (label, _), v in zip(OPTIONS, r["relative_yield"])})
        rows.append(row)
    table = pd.DataFrame(rows)
    return StabilityStudy(table, summarise(table), float(floor), tuple(scales),
                          int(n_planets_per_star))


def requirement(rms_pm: np.ndarray, rel: np.ndarray, target: float) -> str:
    """Largest RMS with ``rel >= target``, linear in log RMS between the samples ("> x"
    when the last sample meets it, "< x" when none does)."""
    ok = np.flatnonzero(np.asarray(rel) >= target)
    if ok.size == 0:
        return f"< {rms_pm[0]:.3g}"
    i = ok.max()
    if i == len(rel) - 1:
        return f"> {rms_pm[-1]:.3g}"
    t = (rel[i] - target) / (rel[i] - rel[i + 1])
    return f"{np.exp(np.log(rms_pm[i]) + t * np.log(rms_pm[i + 1] / rms_pm[i])):.3g}"


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    """The requirement of each telescope, shape and option at each of :data:`TARGETS`."""
    rows = []
    for (tel, shape), g in table.groupby(["telescope", "shape"], sort=False):
        g = g.sort_values("open_loop_rms_pm")
        for label, _ in OPTIONS:
            row = {"telescope": tel, "shape": shape, "option": label,
                   "stable_eecs": round(float(g.stable_eecs.iloc[0]), 2)}
            for target in TARGETS:
                row[f"rms_pm_{int(round(100 * target))}pct"] = requirement(
                    g.open_loop_rms_pm.to_numpy(), g[label].to_numpy(), target)
            rows.append(row)
    return pd.DataFrame(rows)


def plot_stability(table: pd.DataFrame, path) -> None:
    """Relative yield vs open-loop RMS, one panel per shape, one colour per telescope and
    one line style per option, the 90 % and 50 % levels drawn."""
    plt = pyplot()
    shapes = list(dict.fromkeys(table["shape"]))
    fig, axes = plt.subplots(1, len(shapes), figsize=(5.5 * len(shapes), 4), squeeze=False)
    colours = {tel: f"C{i % 10}" for i, tel in enumerate(dict.fromkeys(table.telescope))}
    for ax, shape in zip(axes[0], shapes):
        for tel, g in table[table["shape"] == shape].groupby("telescope", sort=False):
            for (label, _), style in zip(OPTIONS, ("o:", "s--", "^-")):
                ax.plot(g.open_loop_rms_pm, 100 * g[label], style, color=colours[tel],
                        label=f"{Path(tel).stem}, {label}")
        ax.set(xscale="log", xlabel=f"open-loop RMS of the {shape}-shaped series [pm]",
               ylabel="relative EEC yield [%]", title=f"series {shape}")
        for level in TARGETS:
            ax.axhline(100 * level, color="0.6", lw=0.8)
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=6)
    save_figure(fig, path)


def stability_markdown(study: StabilityStudy) -> str:
    """The summary as a Markdown table with its reading conventions."""
    return (f"Each row: the largest open-loop RMS of the B- or C-shaped series [pm] at which "
            f"the yield relative to the telescope's own stable yield still reaches 90 % / "
            f"50 % (floor {study.floor:g} of the raw contrast, {study.n_planets_per_star} "
            f"EECs per star), interpolated in log RMS between the scales "
            f"{', '.join(f'{k:g}' for k in study.scales)}; \"> x\" met over the whole range, "
            f"\"< x\" never.\n\n" + markdown_table(study.summary))


def write_stability_outputs(study: StabilityStudy, out, stem: str = "stability",
                            title: str = "Dynamic wavefront error each telescope tolerates"
                            ) -> str:
    """Write ``<stem>.csv`` (the table), ``<stem>_summary.csv``, ``<stem>.md`` and
    ``<stem>.png`` atomically into ``out``; returns the Markdown text."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, frame in ((f"{stem}.csv", study.table), (f"{stem}_summary.csv", study.summary)):
        with atomic_path(out / name) as tmp:
            frame.to_csv(tmp, index=False, float_format="%.5g")
    text = f"# {title}\n\n" + stability_markdown(study)
    with atomic_path(out / f"{stem}.md") as tmp:
        Path(tmp).write_text(text)
    plot_stability(study.table, out / f"{stem}.png")
    return text
