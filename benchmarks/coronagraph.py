"""Coronagraph-stage benchmarks (issue 4): prints measured figures, asserts nothing.

    python benchmarks/coronagraph.py [--lp 32,48,64] [--skip-lp]

1. dE_i for 20 modes x 5 wavelengths on the 128-pixel pupil (target <= 10 s on 2 cores);
2. E0 + throughput curve; the full sensitivity product;
3. apodizer LP size and build / solve time vs resolution (xy symmetry, design band), with
   the propagated mean dark-hole contrast of each solution.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from yieldao.coronagraph.aplc import make_aplc
from yieldao.coronagraph.apodizer import default_apodizer
from yieldao.coronagraph.apodizer_design import design_apodizer, lp_size
from yieldao.coronagraph.design_default import luvoir_pupil_transmission, measure
from yieldao.coronagraph.sensitivity import compute_sensitivity
from yieldao.defaults import CoronagraphParams


def _modes(pupil, n, seed=0):
    rng = np.random.default_rng(seed)
    mask = pupil > 0
    a = rng.standard_normal((mask.sum(), n))
    q, _ = np.linalg.qr(a)
    z = np.zeros((n,) + pupil.shape)
    z[:, mask] = (q * np.sqrt(mask.sum())).T
    return z


def bench_sensitivity():
    params = CoronagraphParams()
    pupil = luvoir_pupil_transmission(128)
    apod = default_apodizer(128)
    z = _modes(pupil, 20)
    model = make_aplc(pupil, apod, params)
    model.field_sensitivities(z[:1])                       # warm-up (BLAS threads)
    t = time.perf_counter()
    de = model.field_sensitivities(z)
    t_de = time.perf_counter() - t
    print(f"dE: {de.shape[0]} modes x {de.shape[1]} wavelengths, 128 px pupil, "
          f"{de.shape[-1]}^2 image: {t_de:.2f} s (target <= 10 s)")
    t = time.perf_counter()
    compute_sensitivity(pupil, z, apod, params)
    print(f"full ContrastSensitivity (E0, 20 dE, throughput at 65 separations): "
          f"{time.perf_counter() - t:.2f} s")


def bench_lp(sizes):
    params = CoronagraphParams()
    for n in sizes:
        pupil = luvoir_pupil_transmission(n)
        n_var, n_con = lp_size(pupil, params, symmetry="xy")
        d = design_apodizer(pupil, params, symmetry="xy")
        m = measure(pupil, d.apodizer, params, params.design_bandwidth_fraction,
                    params.design_n_wavelengths)
        print(f"LP {n:4d} px (xy symmetry): {n_var} variables x {n_con} constraints; "
              f"build {d.build_time_s:.1f} s, solve {d.solve_time_s:.1f} s ({d.solver}); "
              f"transmission {d.transmission:.3f}; mean DH contrast "
              f"{m['mean_dark_hole_contrast']:.2e}, integrated throughput "
              f"{m['integrated_throughput']:.3f}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--lp", default="32,48,64")
    parser.add_argument("--skip-lp", action="store_true")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}")
    bench_sensitivity()
    if not args.skip_lp:
        bench_lp([int(s) for s in args.lp.split(",")])


if __name__ == "__main__":
    main()
