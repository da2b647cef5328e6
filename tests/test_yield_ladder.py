"""The yield ladder (studies/yield_ladder.py, issue 10): every rung switches exactly one
YieldParams field to a new value, so each step of the table is one assumption."""
from __future__ import annotations

import dataclasses

from studies import yield_ladder as ladder
from yieldao.defaults import YieldParams


def test_every_rung_changes_exactly_one_field():
    fields = {f.name for f in dataclasses.fields(YieldParams)}
    rungs = ladder.ladder_params(YieldParams())
    assert len(rungs) == len(ladder.LADDER) and rungs[0][1] == {}
    assert set(ladder.BASE_CHANGES) <= fields
    prev = rungs[0][3]
    for name, change, source, p, diffs in rungs[1:]:
        assert len(change) == 1, name
        (key, new), = change.items()
        assert key in fields, name
        assert source, name
        changed = [f for f in fields if getattr(p, f) != getattr(prev, f)]
        assert changed == [key], (name, changed)
        assert diffs == [(key, getattr(prev, key), new)] and getattr(prev, key) != new
        prev = p


def test_the_ladder_starts_from_the_dynamic_default_and_names_the_conventions():
    rungs = ladder.ladder_params(YieldParams())
    assert rungs[0][3].survey_model == "dynamic"
    changed = {k for _, change, *_ in rungs for k in change}
    assert {"exozodi_distance", "noise_floor_reference", "count_rule",
            "collecting_area_m2", "optics_throughput", "quantum_efficiency"} <= changed
    side = ladder.side_params(YieldParams())
    assert [s[3].survey_model for s in side[:2]] == ["single-visit", "single-visit"]
    assert side[1][3].detection_epochs == YieldParams().min_visits


def test_change_text_names_old_and_new():
    rungs = ladder.ladder_params(YieldParams())
    txt = ladder._change_text(rungs[4][4], None)
    assert txt == "optics_throughput: 0.35 -> 0.3248"
