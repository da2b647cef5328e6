"""``yieldao telescopes``: the telescope presets and their geometry (issue 30).

Each preset (:data:`yieldao.defaults.TELESCOPE_PRESETS`) is listed with its stated
diameters beside the ones measured from its segment layout
(:func:`yieldao.wavefront.pupil.inscribed_diameter_m`) and the collecting area of its
rasterised pupil (:func:`yieldao.wavefront.pupil.make_pupil`, exact pixel coverage).
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..._io import atomic_path
from ...defaults import TELESCOPE_PRESETS
from ...coronagraph.throughput import pupil_collecting_area_m2
from ...wavefront.pupil import (inscribed_diameter_m, make_pupil, segment_centers,
                                telescope_from_pupil_file)
from .args import add_telescope_argument, positive_int

COMMAND = "telescopes"
HELP = ("list the telescope presets (LUVOIR-A, LUVOIR-B, HWO-class off-axis apertures) and "
        "optionally a user's pupil file: diameters, segments, collecting area and the "
        "source of each geometry")


def add_arguments(p) -> None:
    p.add_argument("--pupil-npix", type=positive_int, default=512, metavar="N",
                   help="pixels across the pupil that measures the collecting area "
                        "(default 512)")
    p.add_argument("--csv", metavar="FILE", default=None,
                   help="also write the table as CSV")
    add_telescope_argument(p, "also list a pupil FITS file's telescope (its row "
                              "measured from the file)")


def telescope_table(n_pixels: int = 512, extra: dict | None = None) -> pd.DataFrame:
    """One row per preset (and per ``extra`` telescope, e.g. a user's pupil file):
    stated and measured diameters, segments, area, source."""
    rows = []
    for key, t in {**TELESCOPE_PRESETS, **(extra or {})}.items():
        pupil = make_pupil(n_pixels, t)
        centers = segment_centers(t)
        rows.append({
            "preset": key, "name": t.name, "off_axis": t.off_axis,
            "circumscribed_m": t.circumscribed_diameter_m,
            "inscribed_m": t.inscribed_diameter_m,
            "inscribed_from_layout_m": round(inscribed_diameter_m(t), 4),
            "segments": len(centers), "segment_flat_to_flat_m": t.segment_flat_to_flat_m,
            "gap_mm": 1e3 * t.segment_gap_m,
            "area_m2": pupil_collecting_area_m2(pupil.transmission, pupil.diameter_m),
            "photometric_diameter_m": t.photometric_diameter_m, "source": t.source})
    return pd.DataFrame(rows)


def run(args, config) -> int:
    extra = None
    if args.telescope is not None and args.telescope not in TELESCOPE_PRESETS:
        extra = {args.telescope: telescope_from_pupil_file(args.telescope)}
    table = telescope_table(args.pupil_npix, extra)
    show = table.drop(columns=["source"])
    print(show.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print()
    for _, r in table.iterrows():
        print(f"{r.preset}: {r.source}")
    if args.csv:
        with atomic_path(Path(args.csv)) as tmp:
            table.to_csv(tmp, index=False)
    return 0
