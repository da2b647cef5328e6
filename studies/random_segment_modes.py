"""Section 4.4: why the first 10 / 40 PCA modes of the random-segment series hold the
variance they do (paper: 31.5 % / 70 %; yieldao's synthetic series: see the demo report).

The series is 120 independent segment pistons of equal variance (paper section 4.4: "each
segment carries 1/120th of the total variance"). Its *population* covariance is isotropic:
every PCA mode would hold 1/120 of the variance, 10 modes 8.3 %, 40 modes 33 %. A finite
series has a finite number of effectively independent samples, and the sample covariance
of an isotropic process spreads its eigenvalues (Marchenko-Pastur): the first modes gain
what the last lose. So the 10- and 40-mode fractions measure one number, the series'
effective sample count ``N_eff``, not the PCA.

This script (1) computes the fractions of white Gaussian pistons (exact isotropic
population, pixel-count weights of the 128-px LUVOIR-A pupil) vs ``N_eff`` by
Monte-Carlo, (2) finds the ``N_eff`` each of the paper's two numbers implies, (3) runs
yieldao's synthetic random-segment series (seed 0, 8000 frames at 400 Hz, 1/f pistons)
and reports its fractions and the ``N_eff`` they imply, beside the variance-estimate
effective count of its PSD, ``N_eff = T (int S df)^2 / int S^2 df`` (one-sided S).

    python studies/random_segment_modes.py [--out studies/results] [--draws 200]

Writes ``random_segment_modes.csv`` (fractions vs N_eff) and ``random_segment_modes.md``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from yieldao.defaults import Config
from yieldao.pipeline.paper import PAPER
from yieldao.wavefront import series_modes
from yieldao.wavefront.pupil import make_luvoir_a_pupil


def fractions_white(n_eff: int, weights: np.ndarray, draws: int, seed: int) -> np.ndarray:
    """Mean (10-mode, 40-mode) variance fractions of ``draws`` isotropic samples of size
    ``n_eff`` (pistons x pixel-count weights: the pixel-space PCA of piston maps)."""
    rng = np.random.default_rng([seed, n_eff])
    w = np.sqrt(weights / weights.sum())
    out = np.empty((draws, 2))
    for d in range(draws):
        x = rng.standard_normal((n_eff, weights.size))
        x -= x.mean(axis=0)                                  # PCA about the temporal mean
        ev = np.linalg.svd(x * w, compute_uv=False) ** 2
        c = np.cumsum(ev) / ev.sum()
        out[d] = c[9], c[39]
    return out.mean(axis=0)


def implied_n_eff(target_pct: float, n_grid, pct) -> float:
    """N_eff at which the (decreasing) fraction curve crosses ``target_pct`` (log-interp)."""
    pct = np.asarray(pct)
    if not (pct.min() <= target_pct <= pct.max()):
        return float("nan")
    return float(np.exp(np.interp(-target_pct, -pct, np.log(n_grid))))


def psd_effective_samples(psd) -> float:
    """``T (int S df)^2 / int S^2 df`` of the modal PSDs summed (one-sided S)."""
    f = psd.freq_hz
    s = psd.psd_m2_per_hz.sum(axis=0)
    duration = 1.0 / (f[1] - f[0])
    return float(duration * np.trapezoid(s, f) ** 2 / np.trapezoid(s ** 2, f))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="studies/results")
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--cache", default=None, help="a demo's cache (reuses its PCA)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pupil = make_luvoir_a_pupil(128)
    weights = np.bincount(pupil.segment_index[pupil.mask].astype(int),
                          minlength=pupil.n_segments).astype(float)
    weights = weights[weights > 0]
    n_grid = np.unique(np.round(np.geomspace(45, 20000, 32)).astype(int))
    rows = [(n, *(100 * fractions_white(int(n), weights, args.draws, 0))) for n in n_grid]
    table = pd.DataFrame(rows, columns=["n_eff", "pct_10_modes", "pct_40_modes"])
    table.to_csv(out / "random_segment_modes.csv", index=False, float_format="%.4g")
    basis, psd = series_modes("random", Config(), seed=0, n_modes=60, cache_dir=args.cache)
    cum = 100 * np.cumsum(basis.variance_fraction)
    ours = {"10": float(cum[9]), "40": float(cum[39])}
    paper = {"10": PAPER["random_10_pct"][0], "40": PAPER["random_40_pct"][0]}
    imp = {src: {k: implied_n_eff(v[k], table.n_eff, table[f"pct_{k}_modes"])
                 for k in ("10", "40")} for src, v in (("paper", paper), ("yieldao", ours))}
    n_psd = psd_effective_samples(psd)
    lines = [
        "# Random-segment series: variance in the first PCA modes (section 4.4)",
        "",
        f"Command: `python studies/random_segment_modes.py --draws {args.draws}`. Isotropic "
        f"population (120 equal pistons): 10 modes 8.3 %, 40 modes 33.3 %.",
        "",
        "| | 10 modes [%] | 40 modes [%] | N_eff from 10 modes | N_eff from 40 modes |",
        "|---|---|---|---|---|",
        f"| paper | {paper['10']:.1f} | {paper['40']:.1f} | {imp['paper']['10']:.0f} | "
        f"{imp['paper']['40']:.0f} |",
        f"| yieldao synthetic (seed 0) | {ours['10']:.1f} | {ours['40']:.1f} | "
        f"{imp['yieldao']['10']:.0f} | {imp['yieldao']['40']:.0f} |",
        "",
        f"The synthetic series' PSD gives N_eff = T (int S)^2 / int S^2 = {n_psd:.0f} "
        f"(8000 frames, 20 s, 1/f pistons).",
        "",
        "White isotropic pistons vs N_eff (Monte-Carlo, mean of the draws):",
        "",
        "| N_eff | 10 modes [%] | 40 modes [%] |",
        "|---|---|---|",
        *[f"| {r.n_eff} | {r.pct_10_modes:.1f} | {r.pct_40_modes:.1f} |"
          for r in table.itertuples()],
    ]
    (out / "random_segment_modes.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:12]))


if __name__ == "__main__":
    main()
