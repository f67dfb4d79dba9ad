"""Figures a demanding reader can read: overlaps shown and named, large networks capped,
sweep axes that do not exaggerate, one colour per bus, insets clear of the data, and PNGs
that say where they came from."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from typer.testing import CliRunner

from mgsim.analysis.figures import save as save_report_figure
from mgsim.analysis.figures import six_dg_figure
from mgsim.plot_layout import CONNECTOR, MIN_REL_SPAN, crosses, relative_range, sweep_limits
from mgsim.plot_rules import MAX_DRAWN, OVERLAP_TOL, overlap_groups, worst
from mgsim.plots import OverviewData, SecondaryData, overview_figure, secondary_figure
from mgsim.sweep.report import _span_rule

ROOT = Path(__file__).resolve().parent.parent
GREY = to_rgba("0.5")


def _overview(line_i: np.ndarray, n_nodes: int = 3) -> OverviewData:
    t = np.linspace(0.0, 1.0, line_i.shape[0])
    v = np.zeros((t.size, n_nodes, 2))
    v[..., 0] = 1.0 - 0.1 * np.outer(np.exp(-5 * t) * (t > 0.5), np.arange(n_nodes))
    p = np.tile(np.linspace(0.4, 0.6, n_nodes), (t.size, 1))
    return OverviewData(
        time=t,
        bus_names=tuple(f"B{k}" for k in range(n_nodes)),
        line_names=tuple(f"L{k}" for k in range(line_i.shape[1])),
        dg_names=tuple(f"DG{k}" for k in range(n_nodes)),
        bus_v_dq=v,
        bus_v_ref_dq=np.ones_like(v),
        line_i_mag=line_i,
        dg_p=p,
        dg_p_ref=p.copy(),
        dg_v_a_dq=v.copy(),
        event_times=(0.5,),
        title="test",
    )


def _surge(t: np.ndarray, peak: float) -> np.ndarray:
    return np.where(t >= 0.5, peak * np.exp(-8.0 * (t - 0.5)), 0.05)


def _legend_texts(ax: Axes) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None
    return [text.get_text() for text in legend.get_texts()]


def _data_lines(ax: Any) -> list[Line2D]:
    """Lines that draw a component (not event markers, not the grey band's edges)."""
    return [
        ln
        for ln in ax.get_lines()
        if np.ptp(np.asarray(ln.get_xdata(), float)) > 0 and to_rgba(ln.get_color()) != GREY
    ]


def test_overlap_groups_join_curves_within_the_tolerance_only() -> None:
    t = np.linspace(0.0, 1.0, 200)
    base = np.sin(6 * t)
    values = np.column_stack([base, base + 0.5, base + 0.5 * OVERLAP_TOL, base + 3 * OVERLAP_TOL])
    assert overlap_groups(values, OVERLAP_TOL) == [[0, 2], [1], [3]]
    assert overlap_groups(values[:, [0, 1]], OVERLAP_TOL) == [[0], [1]]


def test_coinciding_line_currents_both_show_and_the_legend_says_so() -> None:
    t = np.linspace(0.0, 1.0, 501)
    l12 = _surge(t, 1.5)
    fig = overview_figure(_overview(np.column_stack([l12, _surge(t, 0.2), l12])))
    ax = fig.axes[2]
    assert "L0 = L2 (overlap)" in _legend_texts(ax)
    pair = [ln for ln in _data_lines(ax) if np.max(np.asarray(ln.get_ydata(), float)) == 1.5]
    under, over = sorted(pair, key=lambda ln: -ln.get_linewidth())
    # the lower curve is wider, the upper one dashed and on top: both colours show
    assert under.get_linewidth() > over.get_linewidth()
    assert over.get_linestyle() == "--" and under.get_linestyle() == "-"
    assert over.get_zorder() > under.get_zorder()
    assert to_rgba(under.get_color()) != to_rgba(over.get_color())
    # near but not equal: "≈"; distinct: no note at all
    near = np.column_stack([l12, _surge(t, 0.2), l12 + 0.01])
    assert "L0 ≈ L2 (overlap)" in _legend_texts(overview_figure(_overview(near)).axes[2])
    apart = np.column_stack([l12, _surge(t, 0.2), _surge(t, 1.0)])
    texts = _legend_texts(overview_figure(_overview(apart)).axes[2])
    assert not any("overlap" in text for text in texts)
    lines = _data_lines(overview_figure(_overview(apart)).axes[2])
    assert all(ln.get_linestyle() == "-" for ln in lines)


def test_six_identical_utilization_levels_are_all_drawn_and_named() -> None:
    k_u = np.tile([[0.6], [0.7], [0.72]], (1, 6))
    data = SecondaryData(
        update_time=np.array([0.0, 0.2, 0.4]),
        K_u=k_u,
        delta=np.outer([1.0, 2.0, 3.0], np.arange(6.0)) * 1e-3,
        dg_names=tuple(f"DG{k}" for k in range(1, 7)),
        t_end=1.0,
        event_times=(0.3,),
        title="sec",
    )
    top, bottom = secondary_figure(data).axes
    assert "all 6 = (overlap)" in _legend_texts(top)
    lines = _data_lines(top)
    assert len(lines) == 6
    assert len({to_rgba(ln.get_color()) for ln in lines}) == 6
    assert len({ln.get_linestyle() for ln in lines[1:]}) == 1 and lines[1].get_linestyle() == "--"
    assert not any("overlap" in text for text in _legend_texts(bottom))


def test_a_large_network_draws_the_worst_few_and_says_how_many_of_how_many() -> None:
    t = np.linspace(0.0, 1.0, 301)
    # 200 distinct curves (no two overlap), the four largest surges out of order
    curves = 0.5 + 0.4 * np.sin(np.outer(t, np.arange(1, 201)) + np.arange(200))
    for k, peak in zip((17, 42, 99, 150), (5.0, 4.0, 3.0, 2.5), strict=True):
        curves[:, k] = _surge(t, peak)
    fig = overview_figure(_overview(curves, 200))
    ax = fig.axes[2]
    lines = _data_lines(ax)
    assert len(lines) == MAX_DRAWN
    drawn = {float(np.max(np.asarray(ln.get_ydata(), float))) for ln in lines}
    assert {5.0, 4.0, 3.0, 2.5} <= drawn
    assert f"{MAX_DRAWN} of 200 shown" in ax.get_title(loc="left")
    texts = _legend_texts(ax)
    assert "other 192: range" in texts and len(texts) <= MAX_DRAWN + 4
    assert len(ax.collections) == 1  # the grey band of the other 192
    assert len(_data_lines(ax.child_axes[0])) == MAX_DRAWN
    # every panel of the 200-node figure is capped
    for panel in fig.axes[:4]:
        assert len({to_rgba(ln.get_color()) for ln in _data_lines(panel)}) <= MAX_DRAWN
    assert worst(np.array([1.0, 3.0, 2.0]), 2) == [1, 2]


def test_a_large_network_of_equal_curves_is_one_named_group_not_a_cut() -> None:
    t = np.linspace(0.0, 1.0, 101)
    same = np.column_stack([_surge(t, 1.0)] * 200)
    ax = overview_figure(_overview(same, 200)).axes[2]
    assert "of 200 shown" not in ax.get_title(loc="left")
    assert "all 200 = (overlap)" in _legend_texts(ax)
    assert len(ax.collections) == 0


def test_a_small_sweep_change_is_not_stretched_over_the_axis() -> None:
    values = np.linspace(0.15064, 0.14930, 11)  # the 0.9 % of three_dg's voltage deviation
    lo, hi = sweep_limits(values) or (np.nan, np.nan)
    assert hi - lo == pytest.approx(MIN_REL_SPAN * values.max())
    assert lo < values.min() and values.max() < hi
    assert (values.max() - values.min()) / (hi - lo) < 0.2
    assert sweep_limits(np.linspace(1.626, 1.461, 11)) is None  # 10 %: its own span
    assert sweep_limits(np.zeros(3)) is None
    assert relative_range(values) == "range 0.1493 to 0.1506 (0.89 % of the largest)"
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot(np.arange(11), values)
    _span_rule(ax, values, "three_dg", "peak_voltage_deviation_pu")
    assert ax.get_ylim() == pytest.approx((lo, hi))
    assert "0.89 %" in ax.get_title()
    ax2 = fig.add_subplot(2, 1, 2)
    trips = np.linspace(0.5027, 0.5031, 11)
    ax2.plot(np.arange(11), trips)
    _span_rule(ax2, trips, "three_dg", "first_trip_s")
    assert ax2.get_ylim()[1] - ax2.get_ylim()[0] < 0.01 * 0.5031  # an instant: its own span
    assert "%" not in ax2.get_title()


def _fake_run(buses: tuple[str, ...], level: float) -> Any:
    t = np.linspace(0.0, 1.0, 101)
    v = np.zeros((t.size, len(buses), 2))
    v[..., 0] = level + 0.01 * np.arange(len(buses))
    i = np.zeros((t.size, 2, 2))
    i[..., 0] = level
    topology = SimpleNamespace(bus_ids=buses, line_ids=("L12", "L23"))
    model = SimpleNamespace(
        plant=SimpleNamespace(topology=topology, gensets=None),
        scenario=None,
        T_s=0.01,
        schedule=SimpleNamespace(event_starts=()),
    )
    series = SimpleNamespace(time=t, bus_v_dq=v)  # what the PLL panel reads
    return SimpleNamespace(
        time=t, bus_v_dq=v, line_i_dq=i, model=model, metric_series=lambda: series
    )


def test_fig9_has_one_colour_per_bus_across_runs_and_the_overview_colours() -> None:
    buses = tuple(f"B{k}" for k in range(6))
    runs = [(f"run {k}", _fake_run(buses, 1.0 - 0.02 * k)) for k in range(3)]
    pll = SimpleNamespace(bandwidth=20.0, damping=0.707, rocof_window=0.1, settling_band=0.02)
    for _, res in runs:
        res.model.scenario = SimpleNamespace(
            base=SimpleNamespace(f_nominal=60.0), metrics=SimpleNamespace(pll=pll)
        )
    panel_b = six_dg_figure(runs).axes[1]
    lines = panel_b.get_lines()
    assert len(lines) == 3 * 6
    colors = [to_rgba(ln.get_color()) for ln in lines]
    for b in range(6):  # bus b: one colour in every run, a line style per run
        assert len({colors[r * 6 + b] for r in range(3)}) == 1
        assert len({lines[r * 6 + b].get_linestyle() for r in range(3)}) == 3
    assert len(set(colors[:6])) == 6
    t = np.linspace(0.0, 1.0, 51)
    overview = overview_figure(_overview(np.column_stack([_surge(t, 1.0)] * 3), 6))
    legend = overview.axes[0].get_legend()
    assert legend is not None
    by_name = {
        text.get_text(): to_rgba(handle.get_color())
        for text, handle in zip(legend.get_texts(), legend.legend_handles, strict=True)
        if isinstance(handle, Line2D) and text.get_text() in buses
    }
    fig9 = panel_b.get_legend()
    assert fig9 is not None
    in_fig9 = {
        text.get_text(): to_rgba(handle.get_color())
        for text, handle in zip(fig9.get_texts(), fig9.legend_handles, strict=True)
        if isinstance(handle, Line2D) and text.get_text() in buses
    }
    assert set(by_name) == set(in_fig9) == set(buses)
    assert in_fig9 == by_name
    assert in_fig9 == {b: colors[k] for k, b in enumerate(buses)}


T = np.linspace(0.0, 1.0, 501)
SURGES = np.column_stack([_surge(T, 1.5), _surge(T, 0.2), _surge(T, 0.9)])
DENSE = 0.5 + 0.5 * np.sin(np.outer(T, [7.0, 11.0, 13.0]) * 2 * np.pi)  # no free spot


@pytest.mark.parametrize(
    ("line_i", "n_connectors"), [(SURGES, 2), (DENSE, 1)], ids=["surges", "dense"]
)
def test_the_inset_sits_off_the_data_and_its_connectors_cross_no_curve(
    line_i: np.ndarray, n_connectors: int
) -> None:
    fig = overview_figure(_overview(line_i))
    ax = fig.axes[2]
    (inset,) = ax.child_axes
    fig.draw_without_rendering()
    connectors = [p for p in ax.patches if isinstance(p, Polygon) and p.get_gid() == CONNECTOR]
    # sparse data: both corner connectors are free of curves; dense: only one of them is
    assert len(connectors) == n_connectors
    to_axes = ax.transData + ax.transAxes.inverted()
    curves = []
    for ln in _data_lines(ax):
        xy = to_axes.transform(np.column_stack([ln.get_xdata(), ln.get_ydata()]))
        curves.append((xy[:, 0], xy[:, 1]))
    for c in connectors:
        a, b = c.get_xy()[:2]
        assert not crosses(curves, a, b)
    # a connector through the data is detected
    assert crosses(curves, (0.5, 0.0), (0.5, 1.0))
    # the inset covers no sample of the curves
    outer, box = ax.get_position(), inset.get_position()
    x0, x1 = ((b - outer.x0) / outer.width for b in (box.x0, box.x1))
    y0, y1 = ((b - outer.y0) / outer.height for b in (box.y0, box.y1))
    for x, y in curves:
        assert not ((x > x0) & (x < x1) & (y > y0) & (y < y1)).any()
    if line_i is DENSE:  # made room: the curves fill the lower part of a raised axis
        assert ax.get_ylim()[1] > 1.5


@pytest.mark.slow
def test_every_png_carries_its_provenance(tmp_path: Path) -> None:
    from PIL import Image

    from mgsim.cli import app

    runner = CliRunner()
    scenario = ROOT / "scenarios" / "three_dg.yaml"
    result = runner.invoke(app, ["run", str(scenario), "-o", str(tmp_path), "--t-end", "0.6"])
    assert result.exit_code == 0, result.output
    h5 = tmp_path / "three_dg.h5"
    replot = tmp_path / "replot"
    result = runner.invoke(app, ["plot", str(h5), "-o", str(replot), "--figures", "overview"])
    assert result.exit_code == 0, result.output
    signals = ["plot", str(h5), "-o", str(replot), "--signals", "line/i_mag"]
    assert runner.invoke(app, signals).exit_code == 0
    signals_png = Image.open(replot / "three_dg_signals.png")
    assert signals_png.text["Source"] == str(h5.resolve())  # type: ignore[attr-defined]
    for png in [tmp_path / "three_dg_overview.png", replot / "three_dg_overview.png"]:
        text = Image.open(png).text  # type: ignore[attr-defined]
        assert text["Source"] == str(h5.resolve())
        assert text["scenario"] == "three_dg" and len(text["scenario_sha256"]) == 64
        assert text["mgsim_version"] and text["Creation Time"].startswith("20")
        assert text["results_command_line"].startswith("mgsim run")
        assert "command_line" in text and text["Title"] == "three_dg_overview"
    sweep = tmp_path / "sweep"
    args = ["sweep", str(scenario), "--aij", "0:1:1", "--set", "simulation.horizon=0.6"]
    args += ["-o", str(sweep)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    text = Image.open(sweep / "peak_line_current_pu.png").text  # type: ignore[attr-defined]
    assert text["Source"] == str((sweep / "sweep.h5").resolve())
    assert text["scenario"] == "three_dg" and len(text["scenario_sha256"]) == 64
    assert text["mgsim_version"] and text["Creation Time"]
    fig = Figure()
    FigureCanvasAgg(fig)
    fig.subplots().plot([0, 1], [0, 1])
    text = Image.open(save_report_figure(fig, tmp_path / "fig4.png")).text  # type: ignore[attr-defined]
    assert text["Title"] == "fig4" and "no results file" in text["Source"]


def test_the_signals_figure_of_a_large_network_is_capped_too(tmp_path: Path) -> None:
    import h5py

    from mgsim.figure_set import signals_figure

    t = np.linspace(0.0, 1.0, 101)
    curves = 0.5 + 0.4 * np.sin(np.outer(t, np.arange(1, 201)) + np.arange(200))
    path = tmp_path / "big.h5"
    with h5py.File(path, "w") as f:
        f["line/time"] = t
        f["line/line"] = np.array([f"L{k}".encode() for k in range(200)])
        f["line/i_mag"] = curves
        f["line/time"].make_scale("time")
        f["line/line"].make_scale("line")
        f["line/i_mag"].dims[0].attach_scale(f["line/time"])
        f["line/i_mag"].dims[1].attach_scale(f["line/line"])
    (ax,) = signals_figure(path, ["line/i_mag"], "big").axes
    assert len(_data_lines(ax)) == MAX_DRAWN
    assert ax.get_title(loc="left") == f"{MAX_DRAWN} of 200 shown, largest peak deviation"
    assert len(_legend_texts(ax)) <= MAX_DRAWN + 1


def test_sweep_lines_that_coincide_are_drawn_so_each_shows_and_named() -> None:
    from mgsim.plot_rules import mark_overlaps
    from mgsim.sweep.report import _legend

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    x = np.linspace(0.0, 1.0, 11)
    lines = [
        ax.plot(x, 1.6 - 0.16 * x, label="P_max=1")[0],
        ax.plot(x, 1.6 - 0.16 * x + 1e-4, label="P_max=1.01")[0],
        ax.plot(x, 1.7 - 0.16 * x, label="P_max=2")[0],
    ]
    _legend(ax, lines, labelled=True)
    assert "P_max=1 ≈ P_max=1.01 (overlap)" in _legend_texts(ax)
    assert lines[1].get_linestyle() == "--" and lines[2].get_linestyle() == "-"
    assert lines[0].get_linewidth() > lines[2].get_linewidth()
    # on different x grids nothing is compared; on a log axis, the logarithm is
    other = ax.plot(x[:5], x[:5], label="a")[0]
    assert mark_overlaps([lines[2], other], ["b", "a"]) == []
    small = [ax.plot(x, 1e-3 * (1 + x))[0], ax.plot(x, 1.2e-3 * (1 + x))[0], ax.plot(x, 1 + x)[0]]
    assert mark_overlaps(small, ["s1", "s2", "big"]) != []  # linear: 1e-4 is nothing
    assert mark_overlaps(small, ["s1", "s2", "big"], log=True) == []  # log: 2.4 % of the span
