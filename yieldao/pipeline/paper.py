"""Numbers the reference paper states, with where it states them (for the demo report)."""

#: (key, value, where in Potier et al. 2022)
PAPER = {
    "B_first3_pct": (76.0, "section 2.2: first three modes of B"),
    "B_first8_pct": (96.0, "section 2.2: eight first modes of B"),
    "B_line_16p5_pct": (20.0, "section 2.2: the 16.5 Hz vibration"),
    "random_10_pct": (31.5, "section 4.4: 10 first modes"),
    "random_40_pct": (70.0, "section 4.4: 40 first modes"),
    "B_integrator_helps_below_V": (1.0, "section 4.1.1: AO helps for V < 1 (1 kHz)"),
    "B_integrator_halves_at_V": (-2.3, "section 4.1.1: sigma halved at V = -2.3"),
    "B_predictive_helps_below_V": (8.0, "section 4.1.2 / Fig. 7: predictive, 100 Hz, V < 8-10"),
    "C_sigma_V0_pm": (30.0, "abstract: 100 pm RMS -> 30 pm RMS with a V = 0 star"),
    "B_openloop_dynamic": (9.45e-11, "section 4.2: B dynamics alone, open loop"),
    "B_mean_intensity": (9.5e-11, "section 2.3: B mean intensity in the dark hole"),
    "B_truncation_diff_mean": (4.2e-13, "section 2.3: B full cube - first 10 PCs, mean"),
    "B_truncation_diff_std": (8.8e-13, "section 2.3: B full cube - first 10 PCs, std"),
    "truncation_relative_diff": (0.01, "section 2.3: B full cube vs its first 10 PCs, "
                                       "mean difference < 1 % (4.2e-13 of the dynamic "
                                       "9.5e-11)"),
    "B_mode1_de2_10pm": (1.0e-10, "Table 1: B mode 1, dark-hole |dE|^2 for 10 pm RMS"),
    "B_mode3_de2_10pm": (0.9e-10, "Table 1: B mode 3, dark-hole |dE|^2 for 10 pm RMS"),
    "B_mode8_de2_10pm": (0.3e-10, "Table 1: B mode 8, dark-hole |dE|^2 for 10 pm RMS"),
    "C_V5_128px_100Hz": (1e-9, "section 4.4.1: C, V = 5, 128 px, 100 Hz"),
    "C_contrast_gain_V0": (15.0, "abstract: contrast improved by a factor 15 (C, V = 0)"),
    "stable_yield_f0.1": (34.1, "section 4.3: no aberration, best post-processing"),
    "stable_yield_f0.5": (30.1, "section 4.3: no aberration, worst case"),
    "stable_floor_ratio": (34.1 / 30.1, "section 4.3: stable yields 34.1 (floor 1/10) over "
                                        "30.1 (floor 1/2)"),
    "noao_rel_f0.1": (0.249, "section 4.3: 75.1 % loss without AO"),
    "noao_rel_f0.5": (0.053, "section 4.3: 94.7 % loss without AO"),
    "lgs_m4_rel": (0.924, "section 4.3: LGS at -4 recovers > 92.4 %"),
    "lgs_0_rel": (0.472, "section 4.3: LGS brighter than 0 recovers >= 47.2 %"),
    "ngs_weighted_f0.5": (0.117, "section 4.3: NGS-weighted, floor 1/2"),
    "ngs_weighted_f0.1": (0.422, "section 4.3: NGS-weighted, floor 1/10"),
    "ngs_paper_sample_f0.5": (0.117, "section 4.3: NGS-weighted, floor 1/2 (stated sample: "
                                     "ten V = 3 and ninety V = 5 stars)"),
    "ngs_paper_sample_f0.1": (0.422, "section 4.3: NGS-weighted, floor 1/10 (stated sample: "
                                     "ten V = 3 and ninety V = 5 stars)"),
}

PAPER.update({
    "relaxation_g0.2": (3.0, "section 3.3.1: 100 Hz, no noise, 1 Hz: 10 pm -> 30 pm at g = 0.2"),
    "relaxation_g0.6": (10.0, "section 3.3.1: 10 pm -> 100 pm at g = 0.6"),
    "B_integrator_mode1_until_V": (1.0, "section 4.1.1: all gains 0 fainter than V = 1"),
    "B_integrator_mode1_only_from_V": (0.2, "section 4.1.1: only mode 1 controlled for "
                                             "0.2 < V < 1"),
    "B_pred_helps_contrast_below_V": (8.0, "section 4.2: predictive reduces B's modes 1, 3 "
                                           "for V < 8"),
    "C_sigma_Vm4_pm": (10.0, "abstract: 100 pm -> 10 pm RMS with an LGS of V = -4"),
    "C_pred_contrast_Vm4": (1e-10, "section 4.2: 1e-10 in the 100 pm scenario with an LGS"),
    "C_best_rate_faint": (100.0, "section 4.4.1: 100 Hz best for NGS with V >= 3 (a "
                                 "conflict inside the paper: its eq. 32 makes photon noise "
                                 "independent of T)"),
    "rate_crossover_V_photon+RON": (3.0, "section 4.4.1: 1 kHz best only for V < 3 (the "
                                         "package's noise, photon + read noise)"),
    "rate_crossover_V_1/T": (3.0, "section 4.4.1: 1 kHz best only for V < 3 (read: noise PSD "
                                  "proportional to 1/T)"),
    "C_pred_contrast_V0": (1e-10, "section 4.4.1: 0 < V <= 3 remains > 1e-10"),
    "ron_ratio_V11": (0.06, "section 4.4.1: sigma_RON^2 / (F T) at V = 11, 128 px, 10 ms"),
    "ron_limited_above_V": (14.0, "section 4.4.1: read-noise limited above V = 14 (RON 1 e-)"),
    "random_not_corrected": (0.3, "section 4.4.2: 'not sufficiently corrected' even at "
                                  "V = -4 (read: residual > 0.3 x open loop)"),
})


#: Quantitative AO / contrast statements of the paper checked by the demo's claims table:
#: (key in the demo numbers, label, kind, tolerance). kinds: "rel" |ours/paper - 1| <= tol;
#: "abs" |ours - paper| <= tol; "le" ours <= paper * tol; "ge" ours >= paper * tol;
#: "eq" ours == paper; "factor" paper / tol <= ours <= paper * tol.
CLAIMS = (
    ("relaxation_g0.2", "3.3.1 relaxation 1/|H(1 Hz)|, g = 0.2", "rel", 0.25),
    ("relaxation_g0.6", "3.3.1 relaxation 1/|H(1 Hz)|, g = 0.6", "rel", 0.25),
    ("B_integrator_helps_below_V", "4.1.1 B integrator 1 kHz helps for V <", "abs", 1.0),
    ("B_integrator_mode1_until_V", "4.1.1 B integrator: mode 1 gain > 0 up to V", "abs", 1.0),
    ("B_integrator_mode1_only_from_V", "4.1.1 B integrator: other modes off fainter than V",
     "abs", 1.0),
    ("B_integrator_halves_at_V", "4.1.1 B integrator halves sigma at V", "abs", 1.0),
    ("B_predictive_helps_below_V", "4.1.2 B predictive 100 Hz helps for V <", "abs", 2.0),
    ("B_openloop_dynamic", "4.2 B open-loop dynamic contrast", "factor", 1.5),
    ("B_pred_helps_contrast_below_V", "4.2 B predictive lowers the contrast for V <", "abs",
     1.5),
    ("C_sigma_V0_pm", "abstract/4.2 C residual at V = 0 [pm]", "rel", 0.25),
    ("C_contrast_gain_V0", "abstract C contrast gain at V = 0", "ge", 0.8),
    ("C_sigma_Vm4_pm", "abstract C residual at V = -4 [pm]", "le", 1.5),
    ("C_pred_contrast_Vm4", "4.2 C predictive contrast with LGS V = -4", "le", 2.0),
    ("C_pred_contrast_V0", "4.4.1 C contrast at V = 0 stays above", "ge", 1.0),
    ("C_best_rate_faint", "4.4.1 C best loop rate for V >= 3 [Hz]", "eq", 0.0),
    ("rate_crossover_V_photon+RON", "4.4.1 C: 1 kHz beats 100 Hz up to V (photon + RON)",
     "abs", 1.0),
    ("rate_crossover_V_1/T", "4.4.1 C: 1 kHz beats 100 Hz up to V (noise PSD ~ 1/T)", "abs",
     1.0),
    ("C_V5_128px_100Hz", "4.4.1 C contrast at V = 5, 128 px, 100 Hz", "factor", 2.0),
    ("ron_ratio_V11", "4.4.1 sigma_RON^2/(F T), V = 11, 128 px, 10 ms", "rel", 0.25),
    ("ron_limited_above_V", "4.4.1 read-noise limited above V", "abs", 0.5),
    ("random_10_pct", "4.4.2 random: 10 modes [% var]", "abs", 5.0),
    ("random_40_pct", "4.4.2 random: 40 modes [% var]", "abs", 5.0),
    ("random_not_corrected", "4.4.2 random: residual / open loop at V = -4", "ge", 1.0),
    ("truncation_relative_diff", "2.3 B: full cube vs first 10 PCs, difference / dynamic part <",
     "le", 1.0),
    ("B_mode1_de2_10pm", "Table 1 B mode 1: |dE|^2 at 10 pm (dark-hole mean)", "rel", 0.25),
    ("B_mode3_de2_10pm", "Table 1 B mode 3: |dE|^2 at 10 pm (dark-hole mean)", "rel", 0.25),
    ("B_mode8_de2_10pm", "Table 1 B mode 8: |dE|^2 at 10 pm (dark-hole mean)", "rel", 0.25),
    ("stable_floor_ratio", "4.3 stable yield, floor 1/10 over floor 1/2", "rel", 0.05),
)


def check_claim(kind: str, ours, paper: float, tol: float):
    """True/False, or None when the package has no number."""
    if ours is None or (isinstance(ours, float) and ours != ours):
        return None
    ours = float(ours)
    if kind == "rel":
        return abs(ours / paper - 1.0) <= tol
    if kind == "abs":
        return abs(ours - paper) <= tol
    if kind == "le":
        return ours <= paper * tol
    if kind == "ge":
        return ours >= paper * tol
    if kind == "eq":
        return ours == paper
    if kind == "factor":
        return paper / tol <= ours <= paper * tol
    raise ValueError(f"unknown claim kind {kind!r}")


def tolerance_text(kind: str, tol: float) -> str:
    return {"rel": f"±{100 * tol:g} %", "abs": f"±{tol:g}", "le": f"<= {tol:g} x paper",
            "ge": f">= {tol:g} x paper", "eq": "equal", "factor": f"within x{tol:g}"}[kind]


#: The paper's equation labels (LaTeX source) -> published equation numbers, so that a
#: reader with the PDF can find what a docstring cites ("eq. 27 (``Predictive_controller``)").
#: Derived by counting the numbered display equations of the source in order (appendix
#: included: the journal numbers its appendix equations continuously);
#: ``tests/test_architecture.py`` re-derives it from the source when it is present.
EQUATION_NUMBERS = {
    "input_output": 1, "TFdefinition": 2, "PSDcorrection": 3, "correction_TF": 5,
    "noise_TF": 7, "optimize_SI": 8, "optimize_PC": 9, "modaldecomposition": 11,
    "orthonormalbasis": 12, "temporal_spatial_variance": 16, "MeanContrast_calculation": 20,
    "TF_integrator": 25, "Predictive_controller": 27, "SNR-1": 30, "Pixel_PSD_noise": 32,
    "WFS1": 33, "WFS2": 34, "Covariance_matrix": 36, "Mode_PSD_noise": 37,
}
