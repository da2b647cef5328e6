"""Benchmark of the pupil-plane check (issue 12): >= 2000 OPD frames at 128 px propagated
through the compact APLC over the configured band (9 wavelengths by default), batched MFTs.

    OMP_NUM_THREADS=2 PYTHONPATH=. python benchmarks/validate_pupil.py [n_frames]
"""
from __future__ import annotations

import sys
import time

import numpy as np

from yieldao.coronagraph.aplc import dark_hole_mask, make_aplc
from yieldao.coronagraph.apodizer import default_apodizer
from yieldao.coronagraph.long_exposure import long_exposure_intensity
from yieldao.wavefront import make_luvoir_a_pupil


def main(n_frames: int = 2000, n: int = 128):
    t0 = time.perf_counter()
    pupil = make_luvoir_a_pupil(n)
    model = make_aplc(pupil.transmission, default_apodizer(n))
    dh = dark_hole_mask(model.image_lod, 3.5, 12.0)
    t1 = time.perf_counter()
    rng = np.random.default_rng(0)
    maps = rng.normal(size=(20, n, n)) * pupil.mask

    def frames(batch=16):   # 20 random maps x random coefficients, 10 pm RMS
        for s in range(0, n_frames, batch):
            k = min(batch, n_frames - s)
            yield np.einsum("ti,ixy->txy", rng.normal(size=(k, 20)) * 2e-12, maps)
    le = long_exposure_intensity(model, frames(), dh)
    t2 = time.perf_counter()
    print(f"APLC model build ({n} px, {model.n_wavelengths} wavelengths): {t1 - t0:6.1f} s")
    print(f"{le.n_frames} frames propagated (single-precision dynamic field): {t2 - t1:6.1f} s "
          f"(target <= 60 s); dark-hole mean {le.dark_hole_mean(dh):.3e}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
