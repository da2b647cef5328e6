"""Wavefront-stage benchmark: generation and PCA of full-size series (8000 x 128 x 128).

Prints wall time and the peak of memory allocated by numpy (tracemalloc), relative to the
float32 cube itself. Targets (issue 2): generation in seconds; PCA of the leading 50 modes
<= 5 s with peak <= 2x the float32 cube on 2 cores.

    python benchmarks/wavefront.py [--cases A,B,C,random]
"""
from __future__ import annotations

import argparse
import time
import tracemalloc

from yieldao.wavefront import generate_series, modal_psd, pca_decompose
from yieldao.wavefront.pupil import make_luvoir_a_pupil


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="A,B,C,random")
    ap.add_argument("--n-modes", type=int, default=50)
    args = ap.parse_args()
    t = time.perf_counter()
    pupil = make_luvoir_a_pupil(128)
    print(f"pupil 128x128 (8x8 supersampled): {time.perf_counter() - t:.2f} s")
    for case in args.cases.split(","):
        tracemalloc.start()
        t = time.perf_counter()
        series = generate_series(case, seed=0, pupil=pupil)
        t_gen = time.perf_counter() - t
        _, peak_gen = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        cube_mb = series.opd_m.nbytes / 2 ** 20
        tracemalloc.start()
        t = time.perf_counter()
        basis = pca_decompose(series, args.n_modes)
        t_pca = time.perf_counter() - t
        _, peak_pca = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        t = time.perf_counter()
        modal_psd(basis)
        t_psd = time.perf_counter() - t
        print(f"series {case}: cube {cube_mb:.0f} MB | generate {t_gen:.2f} s "
              f"(peak {peak_gen / 2 ** 20:.0f} MB = {peak_gen / 2 ** 20 / cube_mb:.2f} x cube) | "
              f"PCA {args.n_modes} modes {t_pca:.2f} s (extra peak {peak_pca / 2 ** 20:.0f} MB; "
              f"cube + extra = {1 + peak_pca / 2 ** 20 / cube_mb:.2f} x cube) | PSD {t_psd:.2f} s")


if __name__ == "__main__":
    main()
