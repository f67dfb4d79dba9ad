"""Markdown pieces of the reproduction report, built from plain records."""

from __future__ import annotations

import math
from collections.abc import Sequence

from mgsim.analysis.cases import Record
from mgsim.analysis.eigen import Spectrum
from mgsim.analysis.experiments import A_IJ, PAPER_TABLE3, SecondaryRecord


def num(x: float, digits: int = 4) -> str:
    """A number for a table: ``digits`` significant digits; nan as an em dash."""
    if not math.isfinite(x):
        return "—"
    return f"{x:.{digits}g}"


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _cell(r: Record) -> str:
    if r.error is not None:
        return "diverges"
    flag = "" if r.stable else " (unstable)"
    return f"{num(r.peak_line, 3)} / {num(r.peak_v_dev, 2)}{flag}"


def table3_pi(pi: Record) -> str:
    """Table III's PI row, paper beside ours."""
    p_line, p_v = PAPER_TABLE3["pi"]
    return "**PI controller**\n\n" + table(
        ["", "Max. mag. of transient line current", "Max. mag. of transient bus voltage"],
        [
            ["paper", f"{p_line} pu", f"{p_v} pu"],
            ["mgsim, at the samples", f"{num(pi.peak_line)} pu", f"{num(pi.peak_v_dev)} pu"],
            [
                "mgsim, between samples",
                f"{num(pi.peak_line_between)} pu",
                f"{num(pi.peak_v_dev_between)} pu",
            ],
        ],
    )


def table3_proposed(recs: Sequence[Record], title: str) -> str:
    """Table III's proposed-controller rows (one per a_ij), paper beside ours."""
    rows = []
    for a, r in zip(A_IJ, recs, strict=True):
        paper = PAPER_TABLE3.get(a)
        ok = r.error is None
        rows.append(
            [
                f"{a:g}",
                f"{paper[0]} pu" if paper else "(not in the paper)",
                f"{num(r.peak_line)} pu" if ok else "diverges",
                f"{num(r.peak_line_between)} pu" if ok else "",
                f"{paper[1]} pu" if paper else "",
                f"{num(r.peak_v_dev)} pu" if ok else "diverges",
                f"{num(r.peak_v_dev_between)} pu" if ok else "",
            ]
        )
    body = table(
        [
            "Consensus weight a_ij",
            "line current: paper",
            "line current: mgsim",
            "mgsim between samples",
            "bus voltage: paper",
            "bus voltage: mgsim",
            "mgsim between samples",
        ],
        rows,
    )
    return f"**Proposed controller — {title}**\n\n{body}"


def table3_paper_layout(pi: Record, proposed: Sequence[tuple[str, Sequence[Record]]]) -> str:
    """Table III in the paper's layout: the PI table once, then one proposed-controller table
    per ``(title, records over A_IJ)``."""
    parts = [table3_pi(pi), *(table3_proposed(recs, title) for title, recs in proposed)]
    return "\n\n".join(parts)


def readings_table(sweeps: dict[str, list[Record]]) -> str:
    """Every reading over a_ij: cells 'peak line / peak |v - v*|' [pu]."""
    rows = []
    for label, recs in sweeps.items():
        if len(recs) == 1:
            continue
        worst = max((r.radius for r in recs), default=float("nan"))
        rows.append([label, *(_cell(r) for r in recs), num(worst, 8)])
    header = ["reading", *(f"a_ij = {a:g}" for a in A_IJ), "max abs(lambda) over a_ij"]
    return table(header, rows)


def pi_table(recs: Sequence[Record]) -> str:
    """The PI readings: peak line, voltage, steady line, stability."""
    rows = [
        [
            r.label,
            num(r.peak_line),
            num(r.peak_v_dev),
            num(r.steady_line),
            num(r.sharing_error, 3),
            num(r.radius, 8),
            num(r.slowest, 3),
        ]
        for r in recs
    ]
    return table(
        [
            "PI reading",
            "peak line [pu]",
            "peak abs(v - v*) [pu]",
            "final line flow [pu]",
            "sharing error at 2.5 s [pu]",
            "max abs(lambda)",
            "slowest Re s [1/s]",
        ],
        rows,
    )


def secondary_table(s: SecondaryRecord) -> str:
    """P_G* and delta* before/after the step, paper beside ours."""
    rows = []
    for k in range(3):
        rows.append(
            [
                f"DG{k + 1}",
                f"{s.paper_p_before[k]}",
                num(s.p_before[k]),
                f"{s.paper_p_after[k]}",
                num(s.p_after[k]),
                f"{s.paper_delta_before[k]}",
                num(s.delta["susceptance"][0][k], 3),
                num(s.delta["reactance_only"][0][k], 3),
                f"{s.paper_delta_after[k]}",
                num(s.delta["susceptance"][1][k], 3),
                num(s.delta["reactance_only"][1][k], 3),
            ]
        )
    return table(
        [
            "",
            "P_G* before: paper",
            "mgsim",
            "P_G* after: paper",
            "mgsim",
            "delta* before [rad]: paper",
            "mgsim (b = x/(r²+x²))",
            "mgsim (b = 1/x)",
            "delta* after: paper",
            "mgsim (b = x/(r²+x²))",
            "mgsim (b = 1/x)",
        ],
        rows,
    )


def record_table(recs: Sequence[Record]) -> str:
    """Generic table of records."""
    rows = [
        [
            r.label,
            num(r.peak_line) if r.error is None else "diverges",
            num(r.peak_v_dev) if r.error is None else "",
            num(r.peak_line_between) if r.error is None else "",
            num(r.peak_v_dev_between) if r.error is None else "",
            num(r.steady_line),
            num(r.peak_line - r.steady_line, 3) if r.error is None else "",
            num(r.sharing_error, 3) if r.error is None else "",
            num(r.radius, 8),
            num(r.slowest, 4),
        ]
        for r in recs
    ]
    return table(
        [
            "case",
            "peak line [pu]",
            "peak abs(v - v*) [pu]",
            "peak line between samples [pu]",
            "peak abs(v - v*) between samples [pu]",
            "final line flow [pu]",
            "peak − final [pu]",
            "final sharing error [pu]",
            "max abs(lambda)",
            "slowest Re s [1/s]",
        ],
        rows,
    )


def base_table(rows: Sequence[dict[str, object]]) -> str:
    """Base study: base quantities and 'line / voltage' for PI, default, variant."""
    out = []
    for row in rows:
        recs = row["records"]
        assert isinstance(recs, list)
        out.append(
            [
                str(row["base"]),
                num(float(str(row["i_base"])), 4),
                num(float(str(row["z_base"])), 4),
                num(float(str(row["line_z_pu"])), 3),
                num(float(str(row["filter_x_pu"])), 3),
                num(float(str(row["sag_bound"])), 3),
                *(_cell(r) for r in recs),
            ]
        )
    return table(
        [
            "S_base, V_LL",
            "I_base [A]",
            "Z_base [ohm]",
            "line abs(z) L12 [pu]",
            "filter X_f [pu]",
            "Δi/(C_f K_v) [pu]",
            "PI",
            "proposed (defaults, a_ij 0.7)",
            "variant (a_ij 0.7)",
        ],
        out,
    )


def slow_real_parts(sp: Spectrum, count: int | None = 3) -> list[float]:
    """Re s [1/s] of the slowest modes, a complex pair once, slowest first (None: all)."""
    out = [m.s.real for m in sp.modes if m.s.imag >= 0]
    return out if count is None else out[:count]


def slow_modes_table(spectra: Sequence[tuple[float, Spectrum]], count: int = 3) -> str:
    """The slowest modes against a_ij."""
    rows = []
    for a, sp in spectra:
        seen: list[str] = []
        for m in sp.modes:
            if m.s.imag < 0:
                continue
            seen.append(
                f"{m.s.real:.3g}{'' if m.frequency_hz < 1e-3 else f' ± {m.frequency_hz:.3g} Hz'}"
            )
            if len(seen) == count:
                break
        rows.append([f"{a:g}", num(sp.radius, 8), *seen])
    return table(
        ["a_ij", "max abs(lambda)", *(f"mode {k + 1}: Re s [1/s]" for k in range(count))], rows
    )


def moved_modes_table(first: tuple[float, Spectrum], last: tuple[float, Spectrum]) -> str:
    """Every mode (a pair once, k-th slowest) at two a_ij values, and how much it moved."""
    (a0, s0), (a1, s1) = first, last
    m0 = [m for m in s0.modes if m.s.imag >= 0]
    m1 = [m for m in s1.modes if m.s.imag >= 0]
    rows = []
    for k, (x, y) in enumerate(zip(m0, m1, strict=False)):
        ratio = y.s.real / x.s.real if x.s.real else float("nan")
        rows.append(
            [
                str(k + 1),
                f"{num(x.s.real, 4)} ± {num(x.frequency_hz, 3)} Hz",
                f"{num(y.s.real, 4)} ± {num(y.frequency_hz, 3)} Hz",
                f"{ratio:.3f}",
            ]
        )
    return table(
        [
            "k-th slowest mode",
            f"a_ij = {a0:g}: Re s [1/s], f",
            f"a_ij = {a1:g}: Re s [1/s], f",
            f"Re s ratio ({a1:g} / {a0:g})",
        ],
        rows,
    )
