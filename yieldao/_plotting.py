"""Shared figure helpers: a headless pyplot, an atomic PNG writer and a legend placed
outside the axes (so that it never hides a curve)."""
from __future__ import annotations

from pathlib import Path

from ._io import atomic_path

__all__ = ["pyplot", "save_figure", "legend_outside", "DPI"]

#: Resolution of every PNG the package writes [dots per inch].
DPI = 110


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path, dpi: int = DPI) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix, PNG by default).

    The bounding box is fitted to every artist (``bbox_inches="tight"``), so titles,
    colour bars and legends placed outside the axes are never clipped; callers need not
    (and should not, it costs a second layout pass) call ``tight_layout`` first.
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=path.suffix.lstrip(".") or "png")
    return path


def legend_outside(ax, handles=None, labels=None, title: str | None = None, y: float = 1.0,
                   **kwargs):
    """A legend to the right of ``ax``, top edge at axes fraction ``y``; returns it.

    ``handles``/``labels`` default to the labelled artists of ``ax``. Several calls with
    decreasing ``y`` stack several legends (each is an artist of ``ax``).
    """
    from matplotlib.legend import Legend

    if handles is None:
        handles, auto = ax.get_legend_handles_labels()
        labels = auto if labels is None else labels
    elif labels is None:
        labels = [h.get_label() for h in handles]
    kwargs.setdefault("fontsize", 7)
    leg = Legend(ax, handles, labels, loc="upper left", bbox_to_anchor=(1.02, y),
                 borderaxespad=0.0, title=title, title_fontsize=kwargs["fontsize"], **kwargs)
    ax.add_artist(leg)
    leg.set_clip_on(False)            # add_artist clips to the axes patch; it lies outside
    return leg
