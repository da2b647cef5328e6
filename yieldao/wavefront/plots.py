"""Figures of the wavefront stage: the paper's Figures 1-2 (modes, PSDs) and 9-10."""
from __future__ import annotations

import numpy as np

from .._plotting import cached_figure, pyplot, save_figure
from .products import ModalBasis, ModalPSD

__all__ = ["plot_modes", "plot_psds", "mode_mosaic"]


def mode_mosaic(maps: np.ndarray, cols: int, gap: int) -> np.ndarray:
    """Tile (n, N, N) maps row by row into one image, ``cols`` per row and ``gap`` NaN
    pixels between them (NaN is drawn transparent), padding the last row with NaN."""
    n, h, w = maps.shape
    rows = -(-n // cols)
    out = np.full((rows * (h + gap) - gap, cols * (w + gap) - gap), np.nan)
    for i in range(n):
        r, c = divmod(i, cols)
        out[r * (h + gap):r * (h + gap) + h, c * (w + gap):c * (w + gap) + w] = maps[i]
    return out


@cached_figure()
def plot_modes(basis: ModalBasis, path, n_modes: int = 10):
    """First ``n_modes`` spatial modes, each labelled with its % of the total variance.

    The modes are orthonormal over the pupil (paper appendix eq. 12
    (``orthonormalbasis``): unit RMS, dimensionless), so all panels share one symmetric
    colour scale and one colour bar. The panels are tiles of one image
    (:func:`mode_mosaic`) in one axes: a grid of one axes per mode draws the same picture
    but costs 5x more (2.7 s against 0.5 s a figure here, matplotlib's per-axes layout).
    """
    plt = pyplot()
    n = min(n_modes, basis.n_modes)
    cols = min(n, 5)
    maps = np.where(basis.mask, basis.modes[:n], np.nan)
    lim = float(np.nanmax(np.abs(maps)))
    h, w = maps.shape[1:]
    gap = max(h, w) // 6                # room for the titles between the rows
    # row 0 at the top: panel r's image rows run bottom-up (origin "lower") inside it;
    # a band of ``gap`` rows above the first row holds its titles
    mosaic = mode_mosaic(maps[:, ::-1], cols, gap)
    mosaic = np.vstack([np.full((gap, mosaic.shape[1]), np.nan), mosaic])
    # fixed layout [inches]: the image at 2.2 in per panel, then the colour bar
    inch = 2.2 / (w + gap)
    img_w, img_h = mosaic.shape[1] * inch, mosaic.shape[0] * inch
    fig_w, fig_h = img_w + 1.4, img_h + 0.5
    fig = plt.figure(figsize=(fig_w, fig_h))
    ax = fig.add_axes((0.05 / fig_w, 0.05 / fig_h, img_w / fig_w, img_h / fig_h))
    cax = fig.add_axes(((img_w + 0.25) / fig_w, (0.05 + 0.05 * img_h) / fig_h,
                        0.2 / fig_w, 0.9 * img_h / fig_h))
    im = ax.imshow(mosaic, cmap="RdBu_r", vmin=-lim, vmax=lim)
    ax.set_axis_off()
    for i in range(n):
        r, c = divmod(i, cols)
        x0, y0 = c * (w + gap), r * (h + gap) + gap
        ax.text(x0 + w / 2, y0 - gap / 6, f"mode {i + 1}", ha="center", va="bottom",
                fontsize=9)
        ax.text(x0 + 0.02 * w, y0 + 0.02 * h, f"{100 * basis.variance_fraction[i]:.1f}%",
                va="top", fontsize=9)
    fig.colorbar(im, cax=cax, label="mode value (unit RMS over the pupil)")
    ax.set_title(f"PCA modes of series {basis.name} (% of the total OPD variance)")
    save_figure(fig, path)
    plt.close(fig)


@cached_figure()
def plot_psds(psd: ModalPSD, path, n_modes: int = 10):
    """One-sided PSDs [pm^2/Hz] of the first modes on log-log axes."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    f = psd.freq_hz[1:]
    for i in range(min(n_modes, psd.n_modes)):
        ax.loglog(f, psd.psd_m2_per_hz[i, 1:] * 1e24, lw=0.9, label=f"mode {i + 1}")
    ax.set_xlabel("temporal frequency [Hz]")
    ax.set_ylabel("one-sided PSD [pm$^2$/Hz]")
    ax.set_title(f"Modal PSDs, series {psd.name}")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    save_figure(fig, path)
    plt.close(fig)
