"""The ``protection`` figure: fault currents, line currents, and when relays and breakers act."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mgsim.plot_rules import Family, draw_components, legend

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from mgsim.results_read import StoredResults


def protection_figure(stored: StoredResults) -> Figure:
    """(a) the fault currents (when the run has faults), (b) the line currents with the
    pickup of the overcurrent relays; on both, the relay operations (dashed, named) and the
    state resets: trips and clearings (dotted)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    data = stored.overview
    faults = stored.fault_i_mag is not None and len(stored.fault_names) > 0
    fig = Figure(figsize=(10, 6.2 if faults else 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = list(fig.subplots(2 if faults else 1, 1, sharex=True, squeeze=False)[:, 0])
    t = data.time
    panels = []
    if faults and stored.fault_i_mag is not None:
        panels.append((stored.fault_names, stored.fault_i_mag, "fault current [pu]",
                       "Fault currents $|i_f|$"))  # fmt: skip
    panels.append((data.line_names, data.line_i_mag, "line current [pu]",
                   "Line current magnitudes $|i_l|$"))  # fmt: skip
    for k, (ax, (names, values, ylabel, title)) in enumerate(zip(axes, panels, strict=True)):
        drawn = draw_components(ax, t, names, [Family(values, "")])
        _mark(ax, stored)
        note = f"; {drawn.note}" if drawn.note else ""
        ax.set_title(f"({'ab'[k]}) {title}{note}", loc="left", fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(True, linewidth=0.4, alpha=0.6)
        legend(ax, drawn.entries, bool(drawn.note), fontsize=7, ncol=3, framealpha=0.8)
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(float(t[0]), float(t[-1]))
    acts = str(stored.attrs.get("protection_actions", ""))
    how = "relays act" if acts else "relays report only"
    fig.suptitle(f"{data.title}: protection ({how})")
    return fig


def _mark(ax: Axes, stored: StoredResults) -> None:
    """Relay operations (red dashed, named at the top) and resets (black dotted)."""
    for trip in stored.trips:
        ax.axvline(trip.time, color="tab:red", linestyle="--", linewidth=0.9)
        ax.annotate(
            trip.relay, (trip.time, 1.0), xycoords=("data", "axes fraction"), rotation=90,
            fontsize=6, color="tab:red", va="top", ha="right",
        )  # fmt: skip
    for reset in stored.resets:
        ax.axvline(reset.time, color="k", linestyle=":", linewidth=0.9)
        ax.annotate(
            reset.what.split(":")[0], (reset.time, 0.0), xycoords=("data", "axes fraction"),
            rotation=90, fontsize=6, va="bottom", ha="left",
        )  # fmt: skip
