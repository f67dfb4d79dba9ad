"""Results -> matplotlib Figures, in the layout of the paper's Figs 4, 5 and 8.

Functions here take plain arrays (grouped in small dataclasses), return ``Figure`` objects and
never show or save them; :func:`save_figure` writes a PNG. Uses the non-interactive Agg
canvas, so it works without a display.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from mgsim.atomic import atomic_path
from mgsim.plot_layout import connect_inset, inset_spot, legend_box
from mgsim.plot_rules import Drawn, Family, component_colors, draw_components, legend
from mgsim.png_meta import png_metadata

if TYPE_CHECKING:  # matplotlib is imported by the functions that draw (start-up time)
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FloatArray = NDArray[np.float64]

DPI = 300
"""Resolution of saved figures [dots per inch]: fit for a paper."""


@dataclass(frozen=True)
class OverviewData:
    """What the 4-panel overview figure (like Figs 4 and 5) shows.

    Attributes
    ----------
    time
        Sample times [s], shape (T,).
    bus_names, line_names, dg_names
        Component names, in the order of the array columns.
    bus_v_dq, bus_v_ref_dq
        Bus voltages and their references [pu], shape (T, bus, 2).
    line_i_mag
        Line-current magnitudes [pu], shape (T, line).
    dg_p, dg_p_ref
        Generation and its reference [pu], shape (T, dg).
    dg_v_a_dq
        Inverter voltages (the control inputs) [pu], shape (T, dg, 2).
    event_times
        Times of load events [s], marked on every panel.
    title
        Figure title (the scenario name and controller).
    """

    time: FloatArray
    bus_names: tuple[str, ...]
    line_names: tuple[str, ...]
    dg_names: tuple[str, ...]
    bus_v_dq: FloatArray
    bus_v_ref_dq: FloatArray
    line_i_mag: FloatArray
    dg_p: FloatArray
    dg_p_ref: FloatArray
    dg_v_a_dq: FloatArray
    event_times: tuple[float, ...]
    title: str


@dataclass(frozen=True)
class SecondaryData:
    """What the secondary-control figure (like Fig 8) shows.

    Attributes
    ----------
    update_time
        When each secondary update applied [s], shape (U,).
    K_u
        Utilization level per agent after each update [-], shape (U, dg).
    delta
        Phase-angle references after each update [rad], shape (U, dg).
    dg_names
        DG names in column order.
    t_end
        End of the run [s]: the last update holds until then.
    event_times
        Times of load events [s].
    title
        Figure title.
    """

    update_time: FloatArray
    K_u: FloatArray
    delta: FloatArray
    dg_names: tuple[str, ...]
    t_end: float
    event_times: tuple[float, ...]
    title: str
    iteration_time: FloatArray | None = None
    """When each consensus iteration of each update ran [s], shape (U, M+1); None unless the
    consensus runs explicitly in time."""
    K_u_iterations: FloatArray | None = None
    """Each agent's utilization estimate after each iteration [-], shape (U, M+1, dg)."""
    consensus_error: FloatArray | None = None
    """Largest ``|K_u,i - K_u|`` of each update [-], shape (U,); None in older files."""
    consensus_rate: FloatArray | None = None
    """Per update, the lossless disagreement factor per iteration [-], shape (U,)."""


def _figure(size: tuple[float, float]) -> Figure:
    """A constrained-layout figure on the non-interactive Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _mark_events(ax: Axes, event_times: tuple[float, ...]) -> None:
    for k, t in enumerate(event_times):
        ax.axvline(t, color="0.4", linestyle=":", linewidth=0.9, label="event" if k == 0 else None)


def _finish(
    ax: Axes,
    ylabel: str,
    letter: str,
    title: str,
    drawn: Drawn,
    loc: Literal["best", "upper left"] = "best",
) -> None:
    """Label a panel; its title says what was left out (e.g. "8 of 200 shown")."""
    ax.set_ylabel(ylabel)
    note = f"; {drawn.note}, largest peak deviation" if drawn.note else ""
    ax.set_title(f"({letter}) {title}{note}", loc="left", fontsize=10)
    ax.grid(True, linewidth=0.4, alpha=0.6)
    legend(ax, drawn.entries, bool(drawn.note), fontsize=7, ncol=3, loc=loc, framealpha=0.8)


def _dq(values: FloatArray, symbol: str, linewidth: float = 1.0) -> list[Family]:
    """The d (solid) and q (dash-dot) families of ``values`` (time, k, 2); ``symbol`` is a
    LaTeX name with ``%s`` for the axis letter."""
    return [
        Family(values[:, :, axis], f"${symbol % 'dq'[axis]}$", style, linewidth)
        for axis, style in ((0, "-"), (1, "-."))
    ]


def overview_figure(data: OverviewData, zoom: float | None = None) -> Figure:
    """Draw bus voltages, generation, line currents (with a zoomed inset) and control inputs.

    Each panel draws at most :data:`mgsim.plot_rules.MAX_DRAWN` components (those with the
    largest peak deviation; the others as a grey band) and marks coinciding curves.

    Parameters
    ----------
    data
        The signals to draw.
    zoom
        Width of the inset window after the first event [s]; default 5 % of the run, at
        least 20 ms.
    """
    fig = _figure((10, 8.5))
    axes = fig.subplots(4, 1, sharex=True)
    t = data.time
    ref = Family(data.bus_v_ref_dq[:, :, 0], "$v_{od}^*$", "--", 0.8, 0.7, band=False)
    panels = (
        (data.bus_names, [*_dq(data.bus_v_dq, "v_{o%s}"), ref]),
        (
            data.dg_names,
            [
                Family(data.dg_p, "$P_G$"),
                Family(data.dg_p_ref, "$P_G^*$", "--", 0.8, band=False),
            ],
        ),
        (data.line_names, [Family(data.line_i_mag, "$|i_l|$")]),
        (data.dg_names, _dq(data.dg_v_a_dq, "v_{a%s}")),
    )
    drawn = []
    for ax, (names, families) in zip(axes, panels, strict=True):
        drawn.append(draw_components(ax, t, names, families))
        _mark_events(ax, data.event_times)
    _finish(
        axes[0], "bus voltage [pu]", "a", "Load bus voltages $v_o$ (dq) and references", drawn[0]
    )
    _finish(
        axes[1], "generation [pu]", "b", "Power generation $P_G$ and references $P_G^*$", drawn[1]
    )
    # the zoomed inset goes where the curves and this legend are not
    _finish(
        axes[2], "line current [pu]", "c", "Line current magnitudes $|i_l|$", drawn[2], "upper left"
    )
    _finish(axes[3], "inverter voltage [pu]", "d", "Control inputs $v_a$ (dq)", drawn[3])
    axes[3].set_xlabel("time [s]")
    axes[3].set_xlim(float(t[0]), float(t[-1]))
    if data.event_times and data.line_names:
        _inset(axes[2], data, zoom, drawn[2].picked)
    fig.suptitle(data.title)
    return fig


def _inset(ax: Axes, data: OverviewData, zoom: float | None, picked: list[int]) -> None:
    t = data.time
    t0 = data.event_times[0]
    width = zoom if zoom is not None else max(0.05 * float(t[-1] - t[0]), 0.02)
    lo, hi = t0 - 0.1 * width, t0 + width
    mask = (t >= lo) & (t <= hi)
    if mask.sum() < 2:
        return
    box = inset_spot(ax, avoid=[legend_box(ax)])
    inset = ax.inset_axes(box)
    draw_components(
        inset, t[mask], data.line_names, [Family(data.line_i_mag[mask], "")], picked=picked
    )
    inset.axvline(t0, color="0.4", linestyle=":", linewidth=0.9)
    inset.set_xlim(lo, hi)
    inset.set_title(f"zoom at {t0:g} s", fontsize=7)
    inset.tick_params(labelsize=6)
    inset.grid(True, linewidth=0.3, alpha=0.6)
    connect_inset(ax, inset, box)


def _hold(
    update_time: FloatArray, values: FloatArray, t_end: float
) -> tuple[FloatArray, FloatArray]:
    """Staircase of values held from each update until the next (and until ``t_end``)."""
    times = np.append(update_time, t_end)
    return times, np.vstack([values, values[-1:]])


def secondary_figure(data: SecondaryData) -> Figure:
    """Draw the utilization level [%] and the phase-angle references per DG (like Fig 8).

    Coinciding DGs (often all of them: consensus gives one utilization level) are drawn so
    that every colour shows, and the legend says they overlap.
    """
    timed = data.K_u_iterations is not None and data.iteration_time is not None
    fig = _figure((10, 8.0 if timed else 5.5))
    axes = fig.subplots(3 if timed else 2, 1, sharex=True)
    times, k_u = _hold(data.update_time, data.K_u, data.t_end)
    _, delta = _hold(data.update_time, data.delta, data.t_end)
    drawn = [
        draw_components(ax, times, data.dg_names, [Family(v, "")], drawstyle="steps-post")
        for ax, v in ((axes[0], 100.0 * k_u), (axes[1], delta))
    ]
    for ax in axes:
        _mark_events(ax, data.event_times)
    _finish(axes[0], "utilization [%]", "a", "Utilization level $K_u$ of each DG", drawn[0])
    _finish(axes[1], "angle [rad]", "b", r"Phase-angle references $\delta_i^*$", drawn[1])
    if timed:
        _iterations_panel(axes[2], data)
    axes[-1].set_xlabel("time [s]")
    axes[-1].set_xlim(0.0, data.t_end)
    fig.suptitle(data.title)
    return fig


def _iterations_panel(ax: Axes, data: SecondaryData) -> None:
    """Every agent's estimate of K_u [%] through each update's consensus iterations."""
    assert data.iteration_time is not None and data.K_u_iterations is not None
    n = len(data.dg_names)
    colors = component_colors(n, list(range(n)))
    gap = np.full((data.iteration_time.shape[0], 1), np.nan)
    t = np.hstack([data.iteration_time, gap]).ravel()
    lines = []
    for k, color in enumerate(colors):
        values = np.hstack([100.0 * data.K_u_iterations[:, :, k], gap]).ravel()
        lines += ax.plot(t, values, color=color, linewidth=1.0, label=data.dg_names[k])
    _mark_events(ax, data.event_times)
    step = np.diff(data.iteration_time[0, :2]) if data.iteration_time.shape[1] > 1 else [0.0]
    ax.set_ylabel("estimate [%]")
    ax.set_title(
        f"(c) Consensus iterations of each update (every {1e3 * float(step[0]):g} ms), "
        "each DG's estimate of $K_u$",
        loc="left",
        fontsize=10,
    )
    ax.grid(True, linewidth=0.4, alpha=0.6)
    if n <= MAX_LEGEND_DGS:
        ax.legend(handles=lines, fontsize=7, ncol=3, framealpha=0.8)


MAX_LEGEND_DGS = 12
"""Most DGs named in the legend of the iterations panel."""


def save_figure(fig: Figure, path: Path, metadata: Mapping[str, str] | None = None) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI`, atomically (complete or absent).

    ``metadata`` becomes PNG text chunks (:func:`mgsim.png_meta.png_metadata`); without it
    the PNG still says what drew it and when.
    """
    meta = dict(metadata) if metadata is not None else png_metadata(path.stem, "")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png", metadata=meta)
    return path
