"""Paper Fig. 6: |H|^2 and |H_N|^2 of the integrator for several gains (100 Hz, 1 frame).

Writes ``fig06_transfer_functions.csv`` (frequency, gain, |H|^2, |H_N|^2) and the PNG, and
prints the paper's statement of section 3.3.1 (at 1 Hz: 10 pm -> 30 pm with g = 0.2,
-> 100 pm with g = 0.6).

    python studies/fig06_transfer_functions.py --out studies-out/fig06
"""
import numpy as np
import pandas as pd

from _common import setup
from yieldao.ao.plots import plot_transfer_functions
from yieldao.ao.transfer import integrator_coefficients, loop_transfer_functions

out, cache, cfg, s, mags, _ = setup(__doc__.splitlines()[0], "studies-out/fig06")
rate, gains = 100.0, np.array([0.2, 0.4, 0.6, 0.8, 1.0])
f = np.logspace(-2, np.log10(rate / 2), 400)
a, b = integrator_coefficients(gains)
h, hn = loop_transfer_functions(f, 1 / rate, a, b, cfg.loop.pure_delay_frames)
rows = [{"freq_hz": fi, "gain": g, "rejection_sq": abs(h[i, k]) ** 2,
         "noise_transfer_sq": abs(hn[i, k]) ** 2}
        for i, g in enumerate(gains) for k, fi in enumerate(f)]
pd.DataFrame(rows).to_csv(out / "fig06_transfer_functions.csv", index=False,
                          float_format="%.6g")
plot_transfer_functions(out / "fig06_transfer_functions.png", rate_hz=rate,
                        delay_frames=cfg.loop.pure_delay_frames)
h1, _ = loop_transfer_functions(np.array([1.0]), 1 / rate, *integrator_coefficients(
    np.array([0.2, 0.6])), cfg.loop.pure_delay_frames)
relax = 1 / np.abs(h1[:, 0])
print(f"1 Hz disturbance at 100 Hz: 10 pm requirement relaxed to {10 * relax[0]:.0f} pm "
      f"(g = 0.2; paper 30 pm) and {10 * relax[1]:.0f} pm (g = 0.6; paper 100 pm)")
