"""Figures of the reproduction report (small PNGs) and the eigenvalue loci of ``mgsim eig``.

The overview and secondary figures reuse :mod:`mgsim.plots`; figures are saved at
:data:`DPI` (smaller than :data:`mgsim.plots.DPI`, the report embeds them).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mgsim.analysis.eigen import Spectrum
from mgsim.atomic import atomic_path
from mgsim.frequency import frequency_report
from mgsim.physics.power import magnitude
from mgsim.plot_rules import (
    Entry,
    Family,
    component_colors,
    draw_components,
    legend,
    mark_overlaps,
    span,
)
from mgsim.plots import OverviewData, SecondaryData, overview_figure, secondary_figure
from mgsim.png_meta import png_metadata
from mgsim.results import Results

DPI = 100
"""Resolution of the report's figures [dots per inch]."""

IN_MEMORY = "computed in memory (no results file): the command line says from what"
"""What a report figure is drawn from, in its PNG provenance."""


def save(fig: Figure, path: Path, dpi: int = DPI, source: str = IN_MEMORY) -> Path:
    """Write ``fig`` as a PNG, atomically, with its provenance in PNG text chunks
    (:func:`mgsim.png_meta.png_metadata`; ``source`` says what it was drawn from)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", metadata=png_metadata(path.stem, source))
        os.chmod(tmp, 0o644)
    return path


def overview(res: Results, title: str) -> Figure:
    """The 4-panel figure of :func:`mgsim.plots.overview_figure` (like Figs 4 and 5)."""
    topo = res.model.plant.topology
    i = res.line_i_dq
    data = OverviewData(
        time=res.time,
        bus_names=topo.bus_ids,
        line_names=topo.line_ids,
        dg_names=topo.dg_ids,
        bus_v_dq=res.bus_v_dq,
        bus_v_ref_dq=res.bus_v_ref_dq,
        line_i_mag=magnitude(i[..., 0], i[..., 1]),
        dg_p=res.dg_p,
        dg_p_ref=res.dg_p_ref,
        dg_v_a_dq=res.dg_v_a_dq,
        event_times=res.model.schedule.event_starts,
        title=title,
    )
    return overview_figure(data, zoom=0.05)


def secondary(res: Results, title: str) -> Figure:
    """Utilization level and angle references (like Fig 8)."""
    ups = res.model.updates
    data = SecondaryData(
        update_time=np.array([u.apply_time for u in ups]),
        K_u=np.stack([u.K_u for u in ups]),
        delta=np.stack([u.delta for u in ups]),
        dg_names=res.model.plant.topology.dg_ids,
        t_end=float(res.time[-1]),
        event_times=res.model.schedule.event_starts,
        title=title,
    )
    return secondary_figure(data)


def line_zoom(
    runs: Sequence[tuple[str, Results]], line: str, window: tuple[float, float]
) -> Figure:
    """One line's current magnitude around an event for several runs (like Fig 5(c)'s zoom);
    runs that coincide on the log axis are drawn so each shows, and named."""
    fig = Figure(figsize=(8, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for label, res in runs:
        k = res.model.plant.topology.line_ids.index(line)
        i = res.line_i_dq[:, k]
        mask = (res.time >= window[0]) & (res.time <= window[1])
        ax.plot(res.time[mask], magnitude(i[mask, 0], i[mask, 1]), linewidth=1.0, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"|i| of {line} [pu]")
    ax.grid(True, which="both", linewidth=0.3, alpha=0.6)
    lines = ax.get_lines()
    overlaps = mark_overlaps(lines, [label for label, _ in runs], log=True)
    legend(ax, overlaps, fontsize=7, ncol=2)
    return fig


def six_dg_figure(runs: Sequence[tuple[str, Results]]) -> Figure:
    """Like Fig 9: (a) frequency, (b) bus-voltage magnitudes, (c) current of line L12.

    Panel (a) is the mean of the bus PLL frequencies of each run (:mod:`mgsim.frequency`),
    what the PLLs read of the phase transients, and, for a run with a genset, its rotor speed
    as a frequency (red, :mod:`mgsim.results_genset`).
    """
    from mgsim.results_genset import genset_signals

    fig = Figure(figsize=(9, 7), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True, height_ratios=(0.8, 1.2, 1.2))
    for (label, res), style in zip(runs, RUN_STYLES, strict=False):
        report = frequency_report(res)
        axes[0].plot(report.time, report.f.mean(axis=1), "k", linestyle=style, linewidth=1.0,
                     label=f"{label}: bus PLLs")  # fmt: skip
        if res.model.plant.gensets is not None:
            rotor = genset_signals(res)["f_rotor"]
            for g, name in enumerate(res.model.plant.gensets.ids):
                axes[0].plot(res.time, rotor[:, g], color="tab:red", linestyle=style,
                             linewidth=1.0, label=f"{label}: {name} rotor")  # fmt: skip
    bw = runs[0][1].model.scenario.metrics.pll.bandwidth
    axes[0].set_ylabel("f [Hz]")
    axes[0].set_title(f"(a) frequency: mean of the bus PLLs ({bw:g} Hz SRF-PLL), rotors",
                      loc="left")  # fmt: skip
    axes[0].legend(fontsize=7)
    _six_dg_panels(axes[1], axes[2], runs)
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, linewidth=0.3, alpha=0.6)
    return fig


RUN_STYLES = ("-", "--", ":", "-.")
"""Line style of each run in Fig 9 (colour is the bus's, as in the overview figures)."""


def _six_dg_panels(ax_v: Axes, ax_i: Axes, runs: Sequence[tuple[str, Results]]) -> None:
    """Fig 9 (b) and (c): one colour per bus (the colours of the overview figure), one line
    style per run, both named in the legend; buses that coincide in a run are drawn so that
    each shows, and named (:func:`mgsim.plot_rules.draw_components`)."""
    from matplotlib.lines import Line2D

    buses = runs[0][1].model.plant.topology.bus_ids
    colors = component_colors(len(buses), range(len(buses)))
    styles: list[Any] = [RUN_STYLES[k % len(RUN_STYLES)] for k in range(len(runs))]
    overlaps: list[Entry] = []
    all_mags = [magnitude(r.bus_v_dq[..., 0], r.bus_v_dq[..., 1]) for _, r in runs]
    scale = span(*all_mags)
    for (label, res), style, mags in zip(runs, styles, all_mags, strict=True):
        family = Family(mags, label, style, 0.9)
        drawn = draw_components(
            ax_v, res.time, buses, [family], scale=scale, picked=range(len(buses))
        )
        overlaps += [(h, f"{lb}, {label}") for h, lb in drawn.entries if isinstance(h, tuple)]
        k = res.model.plant.topology.line_ids.index("L12")
        i = res.line_i_dq[:, k]
        ax_i.plot(res.time, magnitude(i[:, 0], i[:, 1]), color="k", linewidth=1.0, linestyle=style)
    run_keys = [
        (Line2D([], [], color="k", linestyle=style, linewidth=1.0), label)
        for (label, _), style in zip(runs, styles, strict=True)
    ]
    bus_keys = [
        (Line2D([], [], color=c, linewidth=1.5), b) for b, c in zip(buses, colors, strict=True)
    ]
    legend(ax_v, bus_keys + run_keys + overlaps, fontsize=7, ncol=3)
    legend(ax_i, run_keys, fontsize=7)
    ax_v.set_ylabel("|v_o| [pu]")
    ax_v.set_title("(b) bus-voltage magnitudes (colour: bus, line style: run)", loc="left")
    ax_i.set_ylabel("|i| L12 [pu]")
    ax_i.set_title("(c) line current L12 (line style: run)", loc="left")


def loci(spectra: Sequence[tuple[float, Spectrum]], label: str, title: str) -> Figure:
    """Eigenvalue loci over a parameter: (a) every mode's continuous equivalent on a
    symmetric-log real axis (fast and slow modes in one view), (b) the slow modes, linear.

    Parameters
    ----------
    spectra
        ``(parameter value, spectrum)`` pairs.
    label
        Parameter name for the colour bar.
    title
        Figure title.
    """
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    fig = Figure(figsize=(10, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax_z, ax_s = fig.subplots(1, 2)
    values = [v for v, _ in spectra]
    norm = Normalize(min(values), max(values) if max(values) > min(values) else min(values) + 1)
    cmap = colormaps["viridis"]
    for v, sp in spectra:
        s = sp.s_values()
        c = [cmap(norm(v))]
        ax_z.scatter(s.real, s.imag / (2 * np.pi), s=10, c=c * len(s))
        slow = s[s.real > -60.0]
        ax_s.scatter(slow.real, slow.imag / (2 * np.pi), s=12, c=c * len(slow))
    ax_z.set_xscale("symlog", linthresh=1.0)
    ax_z.set_xlabel("Re s [1/s] (symmetric log)")
    ax_z.set_ylabel("Im s / 2 pi [Hz]")
    ax_z.set_title(
        "(a) all modes, s = ln(lambda)/T_s; right of 0: unstable", loc="left", fontsize=9
    )
    for ax in (ax_z, ax_s):
        ax.axvline(0.0, color="0.3", linewidth=0.8)
    ax_s.set_xlabel("Re s [1/s]")
    ax_s.set_ylabel("Im s / 2 pi [Hz]")
    ax_s.set_title("(b) slow modes, s = ln(lambda)/T_s (Re s > -60/s)", loc="left", fontsize=9)
    for ax in (ax_z, ax_s):
        ax.grid(True, linewidth=0.3, alpha=0.6)
    from matplotlib.cm import ScalarMappable

    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax_s, label=label)
    fig.suptitle(title)
    return fig
