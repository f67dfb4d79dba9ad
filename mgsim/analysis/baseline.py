"""The regression baseline of the report's headline numbers (``tests/baselines/``).

Regenerate with ``.venv/bin/python -m mgsim.analysis.baseline tests/baselines/repro_headline.csv``
after a deliberate change, and say in the commit why the numbers moved.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from mgsim.analysis.cases import TWO_SAMPLE, Case, run_case
from mgsim.analysis.experiments import PI, PROPOSED

REGENERATE = "python -m mgsim.analysis.baseline tests/baselines/repro_headline.csv"
"""The command that rewrites the baseline file."""

CASES = (
    PI,
    PROPOSED.with_overrides("controller.a_ij=0", label="proposed a_ij=0"),
    PROPOSED.with_overrides("controller.a_ij=0.7", label="proposed a_ij=0.7"),
    PROPOSED.with_overrides(
        "controller.consensus_sign=plus", "controller.a_ij_scale=absolute", label="as printed 0.7"
    ),
    PROPOSED.with_overrides("controller.di_ref_dt=backward_difference", label="backward 0.7"),
    Case("variant 0.7", "three_dg.yaml", (TWO_SAMPLE,)),
    Case("six_dg defaults", "six_dg_inverter.yaml"),
    Case("six_dg variant", "six_dg_inverter.yaml", (TWO_SAMPLE,)),
    Case("six_dg genset defaults", "six_dg.yaml"),
)
"""The pinned cases (a_ij = 0.7 where not stated: the scenarios' value)."""

METRICS = (
    "peak_line",
    "peak_v_dev",
    "peak_line_between",
    "peak_v_dev_between",
    "steady_line",
    "sharing_error",
    "radius",
    "slowest",
)
"""Record fields pinned per case (``*_between``: the peaks between samples)."""


def headline_rows() -> list[tuple[str, str, float]]:
    """``(case, metric, value)`` for every pinned case and metric (full horizons)."""
    rows: list[tuple[str, str, float]] = []
    for case in CASES:
        rec, _ = run_case(case)
        rows.extend((case.label, m, float(getattr(rec, m))) for m in METRICS)
    return rows


def read_baseline(path: Path) -> list[tuple[str, str, float]]:
    """Rows of a baseline file (comment lines start with ``#``)."""
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if not ln.startswith("#")]
    reader = csv.DictReader(lines)
    return [(r["case"], r["metric"], float(r["value"])) for r in reader]


def write_baseline(path: Path) -> None:
    """Compute :func:`headline_rows` and write them with a header naming the command."""
    rows = headline_rows()
    with path.open("w", encoding="utf-8", newline="") as f:
        f.write(f"# Headline numbers of docs/reproduction.md. Regenerate: {REGENERATE}\n")
        f.write("# pu of the scenario base (10 kVA, 380 V); radius = max |lambda|; slowest 1/s\n")
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["case", "metric", "value"])
        for case, metric, value in rows:
            w.writerow([case, metric, repr(value)])


if __name__ == "__main__":  # pragma: no cover
    write_baseline(Path(sys.argv[1]))
