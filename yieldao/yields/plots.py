"""Figures of the yield stage (matplotlib, Agg backend, written atomically)."""
from __future__ import annotations

from pathlib import Path

from .._plotting import save_figure

__all__ = ["plot_relative_yield", "plot_targets"]

_COLORS = ("tab:red", "tab:orange", "tab:blue", "tab:green", "tab:purple")


def plot_relative_yield(summary, path) -> Path:
    """Relative EEC yield vs LGS magnitude per floor fraction (as [P22] Figure 11):
    solid = with AO, dashed = without AO; NGS-weighted and NGS as horizontal markers."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    floors = sorted(summary["floor_fraction"].unique(), reverse=True)
    for color, f in zip(_COLORS, floors):
        s = summary[summary["floor_fraction"] == f]
        lgs = s[s["scenario"] == "lgs"].sort_values("lgs_magnitude")
        if len(lgs):
            ax.plot(lgs["lgs_magnitude"], 100 * lgs["relative_yield"], "o-", color=color,
                    ms=3, label=f"AO (LGS), floor = {f:g} x raw contrast")
        for name, style in (("no-ao", "--"), ("ngs-weighted", ":"), ("ngs", "-.")):
            row = s[s["scenario"] == name]
            if len(row):
                ax.axhline(100 * float(row["relative_yield"].iloc[0]), ls=style, color=color,
                           lw=1, label=f"{name}, floor {f:g}")
    ax.set_xlabel("guide-star V magnitude")
    ax.set_ylabel("EEC yield relative to a stable telescope [%]")
    ax.set_ylim(0, 105)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    path = save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path


def plot_targets(allocations, path, scenarios=("stable", "ngs")) -> Path:
    """Observed targets on the distance-V plane, coloured by total time, one panel per
    (scenario, floor fraction)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    a = allocations[allocations["scenario"].isin(scenarios)] if len(allocations) else \
        allocations
    keys = [] if not len(a) else sorted({(s, f) for s, f in zip(a["scenario"],
                                                                a["floor_fraction"])})
    n = max(len(keys), 1)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    if keys:
        t_day = a["total_time_s"] / 86400.0
        norm = LogNorm(vmin=max(t_day.min(), 1e-3), vmax=max(t_day.max(), 1e-2))
    for ax, key in zip(axes[0], keys):
        s = a[(a["scenario"] == key[0]) & (a["floor_fraction"] == key[1])]
        sc = ax.scatter(s["distance_pc"], s["v_mag"], c=s["total_time_s"] / 86400.0, s=8,
                        cmap="viridis", norm=norm)
        ax.set_title(f"{key[0]}, floor {key[1]:g}: {len(s)} targets", fontsize=9)
        ax.set_xlabel("distance [pc]")
        ax.set_ylabel("V [mag]")
        ax.invert_yaxis()
        fig.colorbar(sc, ax=ax, label="total time [days]")
    fig.tight_layout()
    path = save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path
