"""Figures of the coronagraph stage (paper Fig. 3 style maps, throughput curve)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_path

__all__ = ["plot_sensitivity"]


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def plot_sensitivity(sens, out, rms_m: float = 10e-12, max_modes: int = 10) -> list[Path]:
    """Write ``E0.png``, ``dE_modes.png`` (|dE_i|^2 for ``rms_m`` RMS, central wavelength,
    as paper Fig. 3), ``static_profile.png`` and ``throughput.png`` into ``out``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    u = sens.image_lod
    ext = [u[0], u[-1], u[0], u[-1]]
    k = sens.central_index
    paths = []

    fig, ax = plt.subplots(figsize=(5, 4.2))
    im = ax.imshow(np.maximum(sens.static_intensity(), 1e-14), origin="lower", extent=ext,
                   norm=LogNorm(1e-12, 1e-6), cmap="inferno")
    ax.set_title(f"|E0|^2 band average (DH mean {sens.static_contrast():.2e})", fontsize=9)
    ax.set_xlabel("x [lambda0/D]")
    ax.set_ylabel("y [lambda0/D]")
    fig.colorbar(im, ax=ax, label="normalised intensity")
    paths.append(out / "E0.png")
    _save(fig, paths[-1])
    plt.close(fig)

    n = min(sens.n_modes, max_modes)
    table = sens.mode_table(rms_m)
    cols = min(n, 5)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.3 * cols, 2.3 * rows), squeeze=False)
    for i, ax in enumerate(axes.ravel()):
        ax.axis("off")
        if i >= n:
            continue
        img = np.abs(sens.de_per_m[i, k]) ** 2 * rms_m ** 2 * sens.dark_hole
        ax.imshow(np.maximum(img, 1e-14), origin="lower", extent=ext,
                  norm=LogNorm(1e-12, 1e-9), cmap="inferno")
        ax.text(0.03, 0.97, f"{i + 1}: {table['rms_de2'][i] * 1e10:.1f}",
                transform=ax.transAxes, va="top", color="w", fontsize=8)
    fig.suptitle(f"|dE_i|^2 for {rms_m * 1e12:g} pm RMS at {sens.wavelengths_m[k] * 1e9:.0f} nm "
                 "(RMS in DH x 1e-10)", fontsize=9)
    paths.append(out / "dE_modes.png")
    _save(fig, paths[-1])
    plt.close(fig)

    sep, prof = sens.azimuthal_profile(sens.static_intensity())
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.semilogy(sep, np.maximum(prof, 1e-14))
    ax.axvspan(3.5, 12.0, color="0.9")
    ax.set_xlabel("separation [lambda0/D]")
    ax.set_ylabel("static contrast |E0|^2")
    paths.append(out / "static_profile.png")
    _save(fig, paths[-1])
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(sens.separation_lod, sens.core_throughput)
    ax.set_xlabel("separation [lambda0/D]")
    ax.set_ylabel("core throughput")
    paths.append(out / "throughput.png")
    _save(fig, paths[-1])
    plt.close(fig)
    return paths
