"""What the full-resolution metrics changed in the report (a section of ``reproduction.md``).

Until the metrics read every control sample, Table III's peaks were taken on the stored
samples only (every 10th control sample by default) and missed the fast peaks right after the
step. :data:`BEFORE` keeps the headline numbers of that version (``tests/baselines/
repro_headline.csv`` before it was regenerated); :func:`changes` sets them beside the numbers
of this run and recomputes the verdicts that moved with them.
"""

from __future__ import annotations

from mgsim.analysis import report as rp
from mgsim.analysis.cases import Record
from mgsim.analysis.study import BD, Study, by_a

BOUND = (0.001, 0.01)
"""Section 7's stated bound: line current within ``BOUND[0]`` pu of its final flow and
``|v - v*| <= BOUND[1]`` pu after the load step."""

BEFORE: dict[str, tuple[float, float]] = {
    "PI (Table II, feed-forward 0.95)": (0.028304582532662333, 0.010260342462682372),
    "proposed a_ij=0": (1.6243018681414716, 0.15047804217742194),
    "proposed a_ij=0.7": (1.5078278781357723, 0.14952214622630214),
    "as printed 0.7": (1.6247852934567861, 0.15048199340265148),
    "backward 0.7": (0.0340848697403341, 0.002436848743090962),
    "variant 0.7": (0.034094605740069464, 0.004709936958383606),
    "six_dg defaults": (1.3143039522630846, 0.08689184558742152),
    "six_dg variant": (0.08180954186528956, 0.005030271306810318),
}
"""Baseline case -> (peak line current, peak ``|v - v*|``) [pu] on the stored samples (every
10th control sample), from the baseline file before the metrics read every sample."""


def within(peak_line: float, steady_line: float, peak_v_dev: float) -> bool:
    """Whether peaks are within :data:`BOUND` of a run whose final line flow is given."""
    return peak_line - steady_line <= BOUND[0] and peak_v_dev <= BOUND[1]


def verdict(r: Record) -> str:
    """``meets it`` / ``misses it`` (the bound), at the samples and between them."""
    at = within(r.peak_line, r.steady_line, r.peak_v_dev)
    between = within(r.peak_line_between, r.steady_line, r.peak_v_dev_between)
    if at == between:
        return "meets it" if at else "misses it"
    return "meets it at the samples but misses it between them" if at else "misses it"


def baseline_records(st: Study) -> dict[str, Record]:
    """The records of :data:`BEFORE`'s cases in this run (labels of the baseline file)."""
    six_default, _, six_var = st.six_records
    return {
        "PI (Table II, feed-forward 0.95)": st.pi,
        "proposed a_ij=0": by_a(st.default, 0.0),
        "proposed a_ij=0.7": by_a(st.default, 0.7),
        "as printed 0.7": st.at("as printed: sign +, a_ij absolute", 0.7),
        "backward 0.7": st.at(BD, 0.7),
        "variant 0.7": by_a(st.variant, 0.7),
        "six_dg defaults": six_default,
        "six_dg variant": six_var,
    }


def _moved_table(recs: dict[str, Record]) -> str:
    """Old (stored samples) against new (every sample, between samples) headline peaks."""
    rows = []
    for label, r in recs.items():
        line, v = BEFORE[label]
        rows.append(
            [
                label,
                f"{rp.num(line)} → {rp.num(r.peak_line)}",
                rp.num(r.peak_line_between),
                f"{rp.num(v)} → {rp.num(r.peak_v_dev)}",
                rp.num(r.peak_v_dev_between),
                f"{r.peak_v_dev / v:.2f}",
            ]
        )
    header = [
        "case (baseline label)",
        "peak line [pu]: stored → every sample",
        "between samples",
        "peak abs(v - v*) [pu]: stored → every sample",
        "between samples",
        "abs(v - v*) new / old",
    ]
    return rp.table(header, rows)


def _verdicts(recs: dict[str, Record]) -> str:
    """One bullet per baseline case whose verdict against :data:`BOUND` changed."""
    out = []
    for label, r in recs.items():
        line, v = BEFORE[label]
        old = "meets it" if within(line, r.steady_line, v) else "misses it"
        new = verdict(r)
        if new != old:
            out.append(
                f"* {label}: {old} (section 7's bound) on the stored samples"
                f" (abs(v - v*) {rp.num(v, 3)} pu); now it {new}"
                f" ({rp.num(r.peak_v_dev, 3)} pu at the samples,"
                f" {rp.num(r.peak_v_dev_between, 3)} pu between them)."
            )
    return "\n".join(out) if out else "* No verdict against section 7's bound changed."


def _pi_claims(pi: Record) -> list[str]:
    """Bullets on the PI's claims that the samples alone no longer support."""
    out = []
    if pi.peak_line <= pi.steady_line < pi.peak_line_between:
        out.append(
            f"* The PI's line currents stay below their final flow at the samples"
            f" ({pi.peak_line:.4f} vs {pi.steady_line:.4f} pu) but not between them"
            f" ({pi.peak_line_between:.4f} pu): sections 1 and 2 now say so."
        )
    after = pi.extra.get("v_dev_s", float("nan")) - pi.extra.get("event_s", float("nan"))
    if after < 0.01:
        out.append(
            f"* The PI's peak abs(v - v*) ({pi.peak_v_dev:.4f} pu) comes {1e3 * after:.1f} ms"
            " after the step, a fast dip; section 2 called it the voltage PI's slow recovery."
        )
    return out


def changes(st: Study) -> str:
    """Section 0: what changed with full-resolution metrics (old -> new, claims revised)."""
    recs = baseline_records(st)
    pi, v07 = st.pi, by_a(st.variant, 0.7)
    v_ratio = [r.peak_v_dev / BEFORE[k][1] for k, r in recs.items()]
    surging = [k for k, r in recs.items() if r.peak_line - r.steady_line > BOUND[0]]
    surge_move = max(abs(recs[k].peak_line / BEFORE[k][0] - 1) for k in surging)
    pi_move = pi.peak_line / BEFORE[_PI][0] - 1
    claims = "\n".join([_verdicts(recs), *_pi_claims(pi)])
    return f"""\
## What changed with full-resolution metrics

The metrics now read every control sample (T_s = 100 us), not only the stored ones (every
10th by default), and give the peaks of the exact solution between samples as well (columns
"between samples": the largest value inside the sample intervals of the window, never below
the at-sample peak). The fast transients of the first milliseconds after the step fell
between the stored samples: the peak abs(v - v*) of the pinned cases moved by a factor of
{min(v_ratio):.2f} to {max(v_ratio):.2f}, the PI's peak line current by {100 * pi_move:+.1f} %,
and the line-current surges of the designs that have one by at most {100 * surge_move:.2f} %.
Headline numbers (`tests/baselines/repro_headline.csv`; stored samples before, every sample
now):

{_moved_table(recs)}

Claims that changed with them:

{claims}
* The variant's abs(v - v*) against the PI's: {_ratio(pi.peak_v_dev, v07.peak_v_dev)} at
  the samples, {_ratio(pi.peak_v_dev_between, v07.peak_v_dev_between)} between them
  (before: {_ratio(BEFORE[_PI][1], BEFORE["variant 0.7"][1])}).
"""


_PI = "PI (Table II, feed-forward 0.95)"


def _ratio(pi: float, variant: float) -> str:
    """'x.x times lower' (or higher) for the variant's value against the PI's."""
    if variant <= pi:
        return f"{pi / variant:.1f} times lower"
    return f"{variant / pi:.1f} times higher"
