"""Regression: the report's headline numbers (tests/baselines/repro_headline.csv) against a
fresh computation. Regenerate the file with the command in its header after a deliberate
change."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mgsim.analysis.baseline import REGENERATE, headline_rows, read_baseline

BASELINE = Path(__file__).resolve().parent / "baselines" / "repro_headline.csv"
RTOL = 1e-6
ATOL = 1e-9


@pytest.mark.slow
def test_headline_numbers_match_the_baseline() -> None:
    assert REGENERATE in BASELINE.read_text(encoding="utf-8").splitlines()[0]
    stored = {(c, m): v for c, m, v in read_baseline(BASELINE)}
    fresh = {(c, m): v for c, m, v in headline_rows()}
    assert stored.keys() == fresh.keys()
    moved = [
        f"{c} {m}: baseline {stored[c, m]!r}, now {v!r}"
        for (c, m), v in fresh.items()
        if not _close(v, stored[c, m])
    ]
    assert not moved, "\n".join(moved)


def _close(a: float, b: float) -> bool:
    """Equal within the baseline's tolerance (two nans are equal)."""
    return math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL) or (math.isnan(a) and math.isnan(b))


def test_a_moved_number_is_caught(tmp_path: Path) -> None:
    """A perturbed copy of the baseline (one value off by 1e-5, relative) is flagged."""
    text = BASELINE.read_text(encoding="utf-8").splitlines()
    rows = read_baseline(BASELINE)
    case, metric, value = rows[0]
    copy = tmp_path / "perturbed.csv"
    copy.write_text(
        "\n".join(
            line.replace(repr(value), repr(value * (1 + 1e-5)), 1)
            if line.endswith(repr(value))
            else line
            for line in text
        ),
        encoding="utf-8",
    )
    stored = {(c, m): v for c, m, v in read_baseline(BASELINE)}
    perturbed = {(c, m): v for c, m, v in read_baseline(copy)}
    assert stored[case, metric] != perturbed[case, metric]
    assert [k for k in stored if not _close(stored[k], perturbed[k])] == [(case, metric)]
