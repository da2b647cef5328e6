"""Figures of the yield stage (matplotlib, Agg backend, written atomically).

A figure with nothing to show (e.g. ``--scenario stable`` only) is not written: the plot
function warns (:class:`EmptyFigureWarning`, the message names the file and the reason) and
returns None.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .._plotting import cached_figure, legend_outside, pyplot, save_figure

__all__ = ["plot_relative_yield", "plot_targets", "plot_controller_yields",
           "EmptyFigureWarning"]

#: Colour per scenario (Fig. 11): LGS curve and the horizontal reference levels.
_SCENARIO_STYLE = {"lgs": ("k", "lgs: AO on a guide star of magnitude V"),
                   "no-ao": ("tab:red", "no-ao: no AO"),
                   "ngs-weighted": ("tab:green", "ngs-weighted: lgs weighted by target V"),
                   "ngs": ("tab:blue", "ngs: AO on each target's own V")}
#: Line style and marker per floor fraction, in decreasing floor order.
_FLOOR_STYLES = (("-", "o"), ("--", "s"), (":", "^"), ("-.", "D"), ((0, (5, 1, 1, 1)), "v"))


class EmptyFigureWarning(UserWarning):
    """A figure was not written because its input holds nothing to plot."""


def _skip(path, reason: str) -> None:
    warnings.warn(f"{Path(path).name} not written: {reason}", EmptyFigureWarning,
                  stacklevel=3)
    return None


def _fitted_ylim(values, pad: float = 0.06) -> tuple[float, float]:
    """(bottom, top) holding every value with a margin of ``pad`` x the span; not below 0
    unless a value is."""
    lo, hi = float(np.min(values)), float(np.max(values))
    span = max(hi - lo, 0.05 * max(abs(hi), 1.0))
    bottom = lo - pad * span
    if lo >= 0:
        bottom = max(bottom, 0.0)
    return bottom, hi + pad * span


@cached_figure(returns_path=True)
def plot_relative_yield(summary, path) -> Path | None:
    """Relative EEC yield vs LGS magnitude per floor fraction (as [P22] Figure 11,
    ``subsec:yield_performance``).

    Colour = scenario (LGS curve black; no-AO, NGS-weighted and NGS as horizontal levels),
    line style and marker = noise-floor fraction; the two legends sit outside the axes and
    the y-range is fitted to the plotted values. Returns the path, or None (with an
    :class:`EmptyFigureWarning`) when ``summary`` has no LGS, no-AO or NGS row.
    """
    plotted = summary[summary["scenario"].isin(_SCENARIO_STYLE)] if len(summary) else summary
    plotted = plotted[np.isfinite(plotted["relative_yield"])] if len(plotted) else plotted
    if not len(plotted):
        return _skip(path, "no lgs, no-ao, ngs-weighted or ngs scenario in the results "
                           "(Fig. 11 plots the yield relative to the stable telescope)")
    plt = pyplot()
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    floors = sorted(plotted["floor_fraction"].unique(), reverse=True)
    mags = plotted.loc[plotted["scenario"] == "lgs", "lgs_magnitude"]
    for (ls, marker), f in zip(_FLOOR_STYLES * (len(floors) // len(_FLOOR_STYLES) + 1),
                               floors):
        s = plotted[plotted["floor_fraction"] == f]
        lgs = s[s["scenario"] == "lgs"].sort_values("lgs_magnitude")
        if len(lgs):
            ax.plot(lgs["lgs_magnitude"], 100 * lgs["relative_yield"], ls=ls, marker=marker,
                    color=_SCENARIO_STYLE["lgs"][0], ms=3.5, lw=1.4)
        for name in ("no-ao", "ngs-weighted", "ngs"):
            row = s[s["scenario"] == name]
            if len(row):
                ax.axhline(100 * float(row["relative_yield"].iloc[0]), ls=ls,
                           color=_SCENARIO_STYLE[name][0], lw=1.1)
    present = [n for n in _SCENARIO_STYLE if (plotted["scenario"] == n).any()]
    legend_outside(ax, [Line2D([], [], color=_SCENARIO_STYLE[n][0], lw=1.4) for n in present],
                   [_SCENARIO_STYLE[n][1] for n in present], title="scenario (colour)")
    if len(mags):
        ax.set_xlim(mags.min() - 0.5, mags.max() + 0.5)
    return _finish_relative_yield(fig, ax, floors, 100 * plotted["relative_yield"].to_numpy(),
                                  "Relative exo-Earth candidate yield (as [P22] Fig. 11)", path,
                                  marker_size=3.5)


def _finish_relative_yield(fig, ax, floors, values, title: str, path, marker_size: float):
    """The floor legend, fitted y-range, labels and grid of a relative-yield-vs-LGS-V
    figure; writes it (atomically) and returns the path."""
    from matplotlib.lines import Line2D

    plt = pyplot()
    legend_outside(ax, [Line2D([], [], color="0.3", ls=ls, marker=mk, ms=marker_size, lw=1.2)
                        for (ls, mk), _ in zip(_FLOOR_STYLES * len(floors), floors)],
                   [f"{f:g} x raw contrast" for f in floors], y=0.5,
                   title="noise floor (line style)", handlelength=3.0)
    ax.set_ylim(*_fitted_ylim(values))
    ax.set_xlabel("LGS (guide-star) V magnitude")
    ax.set_ylabel("EEC yield relative to a stable telescope [%]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    path = save_figure(fig, path)
    plt.close(fig)
    return path


@cached_figure(returns_path=True)
def plot_targets(allocations, path, scenarios=("stable", "ngs")) -> Path | None:
    """Observed targets on the distance-V plane, coloured by total time [days] on one
    colour scale with one shared colour bar; one panel per (scenario, floor fraction),
    rows = scenarios, columns = floor fractions, shared axes.

    Returns the path, or None (with an :class:`EmptyFigureWarning`) when no target of
    ``scenarios`` was observed.
    """
    a = allocations[allocations["scenario"].isin(scenarios)] if len(allocations) else \
        allocations
    if not len(a):
        return _skip(path, f"no observed target in the scenarios {', '.join(scenarios)}")
    plt = pyplot()
    from matplotlib.colors import LogNorm

    rows = [s for s in scenarios if (a["scenario"] == s).any()]
    cols = sorted(a["floor_fraction"].unique(), reverse=True)
    size = (3.0 * len(cols) + 1.2, 2.7 * len(rows) + 0.5)
    fig, axes = plt.subplots(len(rows), len(cols), figsize=size, squeeze=False, sharex=True,
                             sharey=True, layout="constrained")
    t_day = a["total_time_s"] / 86400.0
    norm = LogNorm(vmin=max(float(t_day.min()), 1e-3), vmax=max(float(t_day.max()), 1e-2))
    sc = None
    for r, scen in enumerate(rows):
        for c, f in enumerate(cols):
            ax = axes[r, c]
            s = a[(a["scenario"] == scen) & (a["floor_fraction"] == f)]
            sc = ax.scatter(s["distance_pc"], s["v_mag"], c=s["total_time_s"] / 86400.0,
                            s=8, cmap="viridis", norm=norm)
            ax.set_title(f"{scen}, floor {f:g}: {len(s)} targets", fontsize=9)
            if r == len(rows) - 1:
                ax.set_xlabel("distance [pc]")
            if c == 0:
                ax.set_ylabel("V [mag]")
            ax.grid(alpha=0.3)
    axes[0, 0].invert_yaxis()                       # shared: brighter stars at the top
    fig.colorbar(sc, ax=axes, label="total observing time [days]", shrink=0.9)
    path = save_figure(fig, path)
    plt.close(fig)
    return path


@cached_figure(returns_path=True)
def plot_controller_yields(summaries, path) -> Path | None:
    """Relative EEC yield vs LGS magnitude of one series under several controllers
    (``summaries``: controller name -> scenario summary table), one colour per controller
    and one line style per floor fraction: what a better controller buys. Returns the
    path, or None (with an :class:`EmptyFigureWarning`) without LGS rows."""
    rows = {k: s[s["scenario"] == "lgs"] for k, s in summaries.items()}
    rows = {k: s for k, s in rows.items() if len(s)}
    if not rows:
        return _skip(path, "no lgs scenario in the controller summaries")
    plt = pyplot()
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colours = ("k", "tab:orange", "tab:purple", "tab:cyan", "tab:olive")
    floors = sorted({f for s in rows.values() for f in s["floor_fraction"].unique()},
                    reverse=True)
    values = []
    for colour, (name, s) in zip(colours, rows.items()):
        for (ls, marker), f in zip(_FLOOR_STYLES, floors):
            lg = s[s["floor_fraction"] == f].sort_values("lgs_magnitude")
            ax.plot(lg["lgs_magnitude"], 100 * lg["relative_yield"], ls=ls, marker=marker,
                    color=colour, ms=3.0, lw=1.3)
            values.extend(100 * lg["relative_yield"].to_numpy())
    legend_outside(ax, [Line2D([], [], color=c, lw=1.4) for c in colours[:len(rows)]],
                   list(rows), title="controller (colour)")
    return _finish_relative_yield(fig, ax, floors, values,
                                  "What better control buys (series C)", path, marker_size=3.0)
