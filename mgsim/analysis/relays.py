"""The reproduction report's answer to the paper's question: would the relays trip?

Each controller runs the paper's load step with the relays of its shipped scenario
(``protection.relays``, docs/protection.md); the section reports which relay would operate,
or how close the nearest element of each kind came, and the instantaneous setting below
which the load step's surge would operate a high-set element.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from mgsim.analysis import experiments as ex
from mgsim.analysis.cases import Case, build_case
from mgsim.analysis.delay_margin import section as delay_section
from mgsim.api import simulate
from mgsim.assembly import Model
from mgsim.protection import Margin, Trip, nearest_margin
from mgsim.results import results_metrics
from mgsim.scenario.protection import OvercurrentRelay, VoltageRideThrough

if TYPE_CHECKING:
    from mgsim.analysis.study import Study

CASES = (
    ex.PROPOSED,
    ex.PI,
    ex.VARIANT,
    Case("6-DG stand-in, mgsim defaults", "six_dg_inverter.yaml"),
)
"""The controllers and systems of the relay check."""


@dataclass(frozen=True)
class RelayCheck:
    """One case's relays on the load step.

    Attributes
    ----------
    label
        The case.
    settings
        The relays of the scenario, in words.
    peak_line, peak_line_id
        The largest line-current magnitude at the control samples [pu] and its line.
    trips
        The relays that would operate.
    overcurrent, ride_through
        The element of each kind nearest to operating (None: no such relay).
    """

    label: str
    settings: str
    peak_line: float
    peak_line_id: str
    trips: tuple[Trip, ...]
    overcurrent: Margin | None
    ride_through: Margin | None


def _settings(case: Case, horizon: float | None) -> tuple[str, Model]:
    model = build_case(case, horizon)
    words = []
    for r in model.scenario.protection.relays:
        if isinstance(r, OvercurrentRelay):
            high = f", instantaneous {r.instantaneous:g} pu" if r.instantaneous else ""
            words.append(
                f"overcurrent on {r.line} line(s): {r.curve.replace('_', ' ')}, pickup "
                f"{r.pickup:g} pu, TMS {r.time_multiplier:g}{high}"
            )
        elif isinstance(r, VoltageRideThrough):
            bands = ", ".join(f"{b.side} {b.threshold:g} pu {b.duration:g} s" for b in r.bands)
            words.append(f"voltage ride-through on {r.dg} DG(s): {bands}")
    return "; ".join(words) or "none", model


def relay_checks(horizon: float | None = None) -> list[RelayCheck]:
    """Run every case of :data:`CASES` and read its relays."""
    out = []
    for case in CASES:
        settings, model = _settings(case, horizon)
        res = simulate(model)
        report = results_metrics(res)
        i_mag = res.metric_series().line_i_mag
        j = int(i_mag.max(axis=0).argmax())
        out.append(
            RelayCheck(
                case.label,
                settings,
                float(i_mag[:, j].max()),
                res.model.plant.topology.line_ids[j],
                report.trips,
                nearest_margin(report.margins, "OC-"),
                nearest_margin(report.margins, "RT-"),
            )
        )
    return out


def _margin_text(m: Margin | None) -> str:
    if m is None:
        return "no relay"
    if m.progress == 0.0:
        side = "never went " + ("below" if m.element.startswith("under") else "above")
        side += " its threshold"
        return f"{m.relay} {m.element}: {side} (extreme {m.extreme:.4g} pu)"
    return (
        f"{m.relay} {m.element}: {100 * m.progress:.3g} % of its operate time "
        f"(extreme {m.extreme:.4g} pu against {m.threshold:g} pu)"
    )


def _table(checks: list[RelayCheck]) -> str:
    rows = [
        "| case | peak line current [pu] | would operate | nearest overcurrent element "
        "| nearest ride-through band |",
        "|---|---|---|---|---|",
    ]
    for c in checks:
        trips = "; ".join(f"{t.relay} at {t.time:.4f} s ({t.element})" for t in c.trips)
        rows.append(
            f"| {c.label} | {c.peak_line:.4f} ({c.peak_line_id}) | {trips or 'none'} | "
            f"{_margin_text(c.overcurrent)} | {_margin_text(c.ride_through)} |"
        )
    return "\n".join(rows)


def section(st: Study) -> str:
    """Section 9: would the relays trip on the paper's load step?"""
    checks = st.relays
    tripped = [c for c in checks if c.trips]
    answer = (
        "no relay would operate, for any of the controllers"
        if not tripped
        else "relays would operate in " + ", ".join(c.label for c in tripped)
    )
    settings = sorted({c.settings for c in checks})
    surge = ", ".join(f"{c.label}: {c.peak_line:.3g} pu" for c in checks)
    delayed = [c.overcurrent.progress for c in checks if c.overcurrent is not None]
    most = max(delayed, default=0.0)
    return f"""## 9. Would the relays trip? (the paper's question)

The paper motivates its controller by the transient line currents that "might trigger false
protection", and gives no protection settings. Each shipped scenario carries common-practice
settings (NOT from the paper; the reasons are in docs/protection.md): {"; ".join(settings)}.
The relays watch the sampled line currents and bus voltages and report when they would
operate; they do not act on the run.

On the paper's load step {answer}:

{_table(checks)}

The nearest time-delayed overcurrent element integrates {100 * most:.3g} % of its operate time:
the surge stays above pickup for a few milliseconds, and an inverse-time curve near pickup
needs seconds. The answer turns on the instantaneous (high-set) element: one set below the
load step's peak line current would operate on it ({surge}).

{delay_section(st.delays)}"""
