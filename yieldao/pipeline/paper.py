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
    "C_V5_128px_100Hz": (1e-9, "section 4.4.1: C, V = 5, 128 px, 100 Hz"),
    "C_contrast_gain_V0": (15.0, "abstract: contrast improved by a factor 15 (C, V = 0)"),
    "stable_yield_f0.1": (34.1, "section 4.3: no aberration, best post-processing"),
    "stable_yield_f0.5": (30.1, "section 4.3: no aberration, worst case"),
    "noao_rel_f0.1": (0.249, "section 4.3: 75.1 % loss without AO"),
    "noao_rel_f0.5": (0.053, "section 4.3: 94.7 % loss without AO"),
    "lgs_m4_rel": (0.924, "section 4.3: LGS at -4 recovers > 92.4 %"),
    "lgs_0_rel": (0.472, "section 4.3: LGS brighter than 0 recovers >= 47.2 %"),
    "ngs_weighted_f0.5": (0.117, "section 4.3: NGS-weighted, floor 1/2"),
    "ngs_weighted_f0.1": (0.422, "section 4.3: NGS-weighted, floor 1/10"),
}
