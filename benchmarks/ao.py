"""AO-stage speed: all modes x 31 magnitudes x 2 rates (targets: integrator <= 2 s,
predictive <= 60 s on 2 cores). Prints measured wall-clock times.

Input: analytic one-sided PSDs shaped like the paper's series (power-law drifts plus
Lorentzian vibration lines, 0..200 Hz at 0.2 Hz as Welch on 8000 frames at 400 Hz), or the
synthetic series of the wavefront stage with ``--series B`` (PCA + PSD time not counted).

    python benchmarks/ao.py [--modes 20] [--series C]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from yieldao.ao import best_rate_residuals, parse_magnitudes
from yieldao.wavefront.products import ModalPSD


def analytic_psd(n_modes: int, seed: int = 0) -> ModalPSD:
    rng = np.random.default_rng(seed)
    f = np.linspace(0, 200, 1001)
    rows = []
    for i in range(n_modes):
        var = (5e-12 / (1 + i)) ** 2
        slope = rng.uniform(-3.5, -1.5)
        cont = 1 / (1 + (f / 1.0) ** (-slope))
        cont *= var / np.trapezoid(cont, f)
        f0 = rng.choice([0.9, 16.5, 30.0, 60.0])
        w = 0.1
        line = w / np.pi / ((f - f0) ** 2 + w ** 2)
        line *= var / np.trapezoid(line, f)
        rows.append(cont + line)
    return ModalPSD(f, np.array(rows), 400.0, name=f"analytic-{n_modes}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--modes", type=int, default=20)
    ap.add_argument("--series", default=None)
    args = ap.parse_args()
    if args.series:
        from yieldao.wavefront import generate_series, modal_psd, pca_decompose
        from yieldao.defaults import CONTROLLED_MODES
        basis = pca_decompose(generate_series(args.series, seed=0),
                              n_modes=CONTROLLED_MODES[args.series])
        psd = modal_psd(basis)
    else:
        psd = analytic_psd(args.modes)
    mags = parse_magnitudes("-4:11:0.5")
    for ctrl in ("integrator", "predictive"):
        t0 = time.perf_counter()
        res = best_rate_residuals(psd, mags, (100.0, 1000.0), ctrl)
        dt = time.perf_counter() - t0
        tot = np.sqrt(res.total_residual_variance_m2()) * 1e12
        print(f"{ctrl:10s}: {psd.n_modes} modes x {mags.size} magnitudes x 2 rates "
              f"in {dt:6.2f} s; total residual {tot[0]:.2f} pm at V = -4, "
              f"{tot[mags.size // 2]:.2f} pm at V = {mags[mags.size // 2]:g}")


if __name__ == "__main__":
    main()
