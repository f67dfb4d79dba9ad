"""Results -> matplotlib Figures, in the layout of the paper's Figs 4, 5 and 8.

Functions here take plain arrays (grouped in small dataclasses), return ``Figure`` objects and
never show or save them; :func:`save_figure` writes a PNG. Uses the non-interactive Agg
canvas, so it works without a display.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mgsim.atomic import atomic_path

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


def _mark_events(ax: Axes, event_times: tuple[float, ...]) -> None:
    for k, t in enumerate(event_times):
        ax.axvline(t, color="0.4", linestyle=":", linewidth=0.9, label="event" if k == 0 else None)


def _finish(
    ax: Axes, ylabel: str, letter: str, title: str, loc: Literal["best", "upper left"] = "best"
) -> None:
    ax.set_ylabel(ylabel)
    ax.set_title(f"({letter}) {title}", loc="left", fontsize=10)
    ax.grid(True, linewidth=0.4, alpha=0.6)
    ax.legend(fontsize=7, ncol=3, loc=loc, framealpha=0.8)


def _colors(n: int) -> list[tuple[float, float, float, float]]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(k % 10) for k in range(n)]


def _plot_dq(
    ax: Axes, t: FloatArray, values: FloatArray, names: tuple[str, ...], symbol: str
) -> None:
    """Draw the d (solid) and q (dash-dot) components of ``values`` (time, k, 2), one colour
    per component; ``symbol`` is a LaTeX name with ``%s`` for the axis letter."""
    for k, (name, color) in enumerate(zip(names, _colors(len(names)), strict=True)):
        for axis, style in ((0, "-"), (1, "-.")):
            label = f"{name} ${symbol % 'dq'[axis]}$"
            ax.plot(t, values[:, k, axis], color=color, linewidth=1.0, linestyle=style, label=label)


def overview_figure(data: OverviewData, zoom: float | None = None) -> Figure:
    """Draw bus voltages, generation, line currents (with a zoomed inset) and control inputs.

    Parameters
    ----------
    data
        The signals to draw.
    zoom
        Width of the inset window after the first event [s]; default 5 % of the run, at
        least 20 ms.
    """
    fig = Figure(figsize=(10, 8.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(4, 1, sharex=True)
    t = data.time

    ax = axes[0]
    _plot_dq(ax, t, data.bus_v_dq, data.bus_names, "v_{o%s}")
    for k, (name, color) in enumerate(
        zip(data.bus_names, _colors(len(data.bus_names)), strict=True)
    ):
        ax.plot(
            t,
            data.bus_v_ref_dq[:, k, 0],
            color=color,
            linewidth=0.8,
            linestyle="--",
            alpha=0.7,
            label=f"{name} $v_{{od}}^*$",
        )
    _mark_events(ax, data.event_times)
    _finish(ax, "bus voltage [pu]", "a", "Load bus voltages $v_o$ (dq) and references")

    ax = axes[1]
    for k, (name, color) in enumerate(zip(data.dg_names, _colors(len(data.dg_names)), strict=True)):
        ax.plot(t, data.dg_p[:, k], color=color, linewidth=1.0, label=f"{name} $P_G$")
        ax.plot(
            t,
            data.dg_p_ref[:, k],
            color=color,
            linewidth=0.8,
            linestyle="--",
            label=f"{name} $P_G^*$",
        )
    _mark_events(ax, data.event_times)
    _finish(ax, "generation [pu]", "b", "Power generation $P_G$ and references $P_G^*$")

    ax = axes[2]
    for k, (name, color) in enumerate(
        zip(data.line_names, _colors(len(data.line_names)), strict=True)
    ):
        ax.plot(t, data.line_i_mag[:, k], color=color, linewidth=1.0, label=name)
    _mark_events(ax, data.event_times)
    # the zoomed inset takes the right-hand side of this panel
    _finish(ax, "line current [pu]", "c", "Line current magnitudes $|i_l|$", loc="upper left")
    if data.event_times and data.line_names:
        _inset(ax, data, zoom)

    ax = axes[3]
    _plot_dq(ax, t, data.dg_v_a_dq, data.dg_names, "v_{a%s}")
    _mark_events(ax, data.event_times)
    _finish(ax, "inverter voltage [pu]", "d", "Control inputs $v_a$ (dq)")
    ax.set_xlabel("time [s]")
    ax.set_xlim(float(t[0]), float(t[-1]))
    fig.suptitle(data.title)
    return fig


def _inset(ax: Axes, data: OverviewData, zoom: float | None) -> None:
    t = data.time
    t0 = data.event_times[0]
    width = zoom if zoom is not None else max(0.05 * float(t[-1] - t[0]), 0.02)
    lo, hi = t0 - 0.1 * width, t0 + width
    mask = (t >= lo) & (t <= hi)
    if mask.sum() < 2:
        return
    inset = ax.inset_axes((0.62, 0.42, 0.36, 0.52))
    for k, color in enumerate(_colors(len(data.line_names))):
        inset.plot(t[mask], data.line_i_mag[mask, k], color=color, linewidth=1.0)
    inset.axvline(t0, color="0.4", linestyle=":", linewidth=0.9)
    inset.set_xlim(lo, hi)
    inset.set_title(f"zoom at {t0:g} s", fontsize=7)
    inset.tick_params(labelsize=6)
    inset.grid(True, linewidth=0.3, alpha=0.6)
    ax.indicate_inset_zoom(inset, edgecolor="0.3")


def _hold(
    update_time: FloatArray, values: FloatArray, t_end: float
) -> tuple[FloatArray, FloatArray]:
    """Staircase of values held from each update until the next (and until ``t_end``)."""
    times = np.append(update_time, t_end)
    return times, np.vstack([values, values[-1:]])


def secondary_figure(data: SecondaryData) -> Figure:
    """Draw the utilization level [%] and the phase-angle references per DG (like Fig 8)."""
    fig = Figure(figsize=(10, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True)
    times, k_u = _hold(data.update_time, data.K_u, data.t_end)
    _, delta = _hold(data.update_time, data.delta, data.t_end)
    for k, (name, color) in enumerate(zip(data.dg_names, _colors(len(data.dg_names)), strict=True)):
        axes[0].step(times, 100.0 * k_u[:, k], where="post", color=color, label=name)
        axes[1].step(times, delta[:, k], where="post", color=color, label=name)
    for ax in axes:
        _mark_events(ax, data.event_times)
    _finish(axes[0], "utilization [%]", "a", "Utilization level $K_u$ of each DG")
    _finish(axes[1], "angle [rad]", "b", r"Phase-angle references $\delta_i^*$")
    axes[1].set_xlabel("time [s]")
    axes[1].set_xlim(0.0, data.t_end)
    fig.suptitle(data.title)
    return fig


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI`, atomically (complete or absent)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return path
