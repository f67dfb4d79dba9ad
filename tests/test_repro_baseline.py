"""Regression: the report's headline numbers (tests/baselines/repro_headline.csv) against a
fresh computation. Regenerate the file with the command in its header after a deliberate
change."""

from __future__ import annotations

import math
from pathlib import Path

from mgsim.analysis.baseline import REGENERATE, headline_rows, read_baseline

BASELINE = Path(__file__).resolve().parent / "baselines" / "repro_headline.csv"
RTOL = 1e-6
ATOL = 1e-9


def test_headline_numbers_match_the_baseline() -> None:
    assert REGENERATE in BASELINE.read_text(encoding="utf-8").splitlines()[0]
    stored = {(c, m): v for c, m, v in read_baseline(BASELINE)}
    fresh = {(c, m): v for c, m, v in headline_rows()}
    assert stored.keys() == fresh.keys()
    moved = [
        f"{c} {m}: baseline {stored[c, m]!r}, now {v!r}"
        for (c, m), v in fresh.items()
        if not math.isclose(v, stored[c, m], rel_tol=RTOL, abs_tol=ATOL)
        and not (math.isnan(v) and math.isnan(stored[c, m]))
    ]
    assert not moved, "\n".join(moved)
