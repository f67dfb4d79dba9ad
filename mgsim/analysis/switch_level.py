"""The reproduction report's switch-level check: does the paper's claim hold that its
controller works on "a detailed switch-level model ... the PWM, 2-level inverter and dq-abc
transformations" (Section IV-B)?

Each case runs on the averaged model and on PWM bridges (:mod:`mgsim.analysis.compare`,
``mgsim compare``) with mgsim's default bridge: one carrier per control sample (10 kHz),
min-max modulation, V_dc 700 V, the angle taken at mid-carrier, no dead time, the averaged
steady state as the start.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mgsim.analysis import experiments as ex
from mgsim.analysis.cases import Case, load_case
from mgsim.analysis.compare import Comparison, compare
from mgsim.analysis.compare_report import verdict
from mgsim.analysis.report import num, table
from mgsim.schedule.truncate import with_horizon

if TYPE_CHECKING:
    from mgsim.analysis.study import Study

CASES = (
    ex.PI,
    ex.PROPOSED,
    ex.VARIANT,
    Case("6-DG stand-in, mgsim defaults", "six_dg_inverter.yaml"),
)
"""The controllers and systems of the switch-level check."""


SCAN = ((ex.PROPOSED, (4, 16)), (ex.VARIANT, (4, 16)))
"""The proposed controller's readings again at more carrier periods per sample."""

Check = tuple[str, int, Comparison]
"""``(case, carrier periods per sample, comparison)``."""


def switch_level_checks(horizon: float | None = None) -> list[Check]:
    """Each case of :data:`CASES` on both models, then the carrier scan :data:`SCAN`
    (``horizon`` [s] shortens the runs)."""
    plan = [(case, 1) for case in CASES] + [(c, n) for c, counts in SCAN for n in counts]
    out = []
    for case, carriers in plan:
        sc = load_case(case.with_overrides(
            "simulation.model=switching", f"simulation.switching.carriers_per_sample={carriers}"
        ))  # fmt: skip
        if horizon is not None and horizon < sc.simulation.horizon:
            sc = with_horizon(sc, horizon)
        out.append((case.label, carriers, compare(sc)))
    return out


def _holds(c: Comparison) -> str:
    if c.switching.failure or c.switching.diverging:
        return "no"
    sw = c.switching.results
    if (
        sw is not None
        and sw.switching is not None
        and sw.switching.overmodulated_share().max() > 0.01
    ):
        return "no"
    return "yes"


def _row(label: str, c: Comparison) -> list[str]:
    rows = {r.signal: r for r in c.rows}
    metric = c.metrics.get("peak_line_current_pu", (float("nan"), float("nan")))
    sw = c.switching.results
    share = sw.switching.overmodulated_share().max() if sw is not None and sw.switching else 0.0
    i_a = rows.get("i_a")
    return [
        label,
        _holds(c),
        num(rows["v_o"].max_difference, 3) if "v_o" in rows else "-",
        num(rows["i_l"].max_difference, 3) if "i_l" in rows else "-",
        f"{100 * i_a.thd:.3g} %" if i_a is not None else "-",
        f"{num(metric[0], 4)} / {num(metric[1], 4)}",
        f"{100 * share:.3g} %",
        f"{c.switching.seconds:.1f} s",
    ]


HEADER = ("case", "holds at switch level", "max abs(dv_o) [pu]", "max abs(di_l) [pu]",
          "THD i_a DG1", "peak line current, averaged / switching [pu]", "over-modulated",
          "wall time")  # fmt: skip
"""Columns of the switch-level table."""


def _scan(checks: list[Check]) -> str:
    """The carrier scan of the proposed controller's readings."""
    scanned = {case.label for case, _ in SCAN}
    rows = [
        [label, f"{n} ({n / 1e-4 / 1e3:g} kHz)", _holds(c),
         num(max((r.max_difference for r in c.rows), default=float("nan")), 3)]
        for label, n, c in checks
        if label in scanned
    ]  # fmt: skip
    return (
        "The same runs of the proposed controller with more carrier periods per control "
        "sample (the controller still samples every 100 us; the modulator turns the command "
        "to abc once per carrier period):\n\n"
        + table(
            (
                "case",
                "carrier periods per sample",
                "holds at switch level",
                "largest state difference at the samples [pu]",
            ),
            rows,
        )
        + "\n"
    )


def section(st: Study) -> str:
    """The Markdown of the switch-level check."""
    checks = [(label, c) for label, n, c in st.switching if n == 1]
    rows = [_row(label, c) for label, c in checks]
    verdicts = "\n".join(f"- **{label}**: {verdict(c)}" for label, c in checks)
    holds = [label for label, c in checks if _holds(c) == "yes"]
    fails = [label for label, c in checks if _holds(c) == "no"]
    return (
        "## Switch-level check: PWM bridges instead of the averaged inverter\n\n"
        'The paper tests its controller "on a detailed switch-level model" with "the PWM, '
        '2-level inverter and dq-abc transformations" (Section IV-B) and reports that it '
        "works. mgsim runs each case again with every inverter a two-level bridge on a 700 V "
        "DC link (NOT from the paper), min-max PWM at one carrier period per 100 us sample "
        "(10 kHz), regular sampling, the dq command turned to abc at mid-carrier, the network "
        "exact between switching instants (docs/switching.md); the controllers and events are "
        "unchanged (`mgsim compare SCENARIO`). Columns: whether the switch-level run holds the "
        "plant (completes, does not diverge, no bridge over-modulates in more than 1 % of its "
        "carrier periods); the largest bus-voltage and line-current differences from the "
        "averaged run at the control samples; DG1's filter-current THD over the last 50 ms; "
        "the peak line current of the first event's window on both models; the worst DG's "
        "over-modulated share of carrier periods; the switch-level run's wall time.\n\n"
        + table(HEADER, rows)
        + "\n"
        + verdicts
        + "\n\n"
        + (f"The claim holds here for: {', '.join(holds)}. " if holds else "")
        + (
            f"It does not hold for: {', '.join(fails)}: with the modulator's sampling and "
            "its pulses in place of the held voltage the loop leaves its operating point "
            "and the bridges saturate. docs/engine.md ('Voltage hold') measures the part of "
            "this that the hold alone explains on the averaged model; the rest is the PWM "
            "itself. The paper gives neither its carrier frequency nor its modulator, so "
            "this is mgsim's reading, measured, not the paper's result.\n"
            if fails
            else "\n"
        )
        + "\n"
        + _scan(st.switching)
    )
