"""Figures are checked by their content: panels, labels, number of lines, insets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from mgsim.plots import (
    DPI,
    OverviewData,
    SecondaryData,
    overview_figure,
    save_figure,
    secondary_figure,
)


def _overview() -> OverviewData:
    t = np.linspace(0.0, 1.0, 501)
    n, m = 3, 3
    v = np.zeros((t.size, n, 2))
    v[..., 0] = 1.0
    p = np.tile(np.linspace(0.4, 0.6, n), (t.size, 1))
    i = np.abs(np.sin(np.outer(t, np.arange(1, m + 1))))
    return OverviewData(
        time=t,
        bus_names=("B1", "B2", "B3"),
        line_names=("L12", "L23", "L31"),
        dg_names=("DG1", "DG2", "DG3"),
        bus_v_dq=v,
        bus_v_ref_dq=v.copy(),
        line_i_mag=i,
        dg_p=p,
        dg_p_ref=p.copy(),
        dg_v_a_dq=v.copy(),
        event_times=(0.5,),
        title="test",
    )


def test_overview_has_four_labelled_panels_and_the_right_lines() -> None:
    fig = overview_figure(_overview())
    main = fig.axes
    assert len(main) == 4
    titles = [ax.get_title(loc="left") for ax in main]
    assert titles[0].startswith("(a)") and "voltage" in titles[0]
    assert titles[2].startswith("(c)") and "Line current" in titles[2]
    assert [ax.get_ylabel() for ax in main] == [
        "bus voltage [pu]",
        "generation [pu]",
        "line current [pu]",
        "inverter voltage [pu]",
    ]
    assert main[3].get_xlabel() == "time [s]"
    # 3 buses x (d, q, d*) + event line; 3 DGs x (P, P*) + event; 3 lines + event; 3 x (d, q)
    assert [len(ax.get_lines()) for ax in main] == [10, 7, 4, 7]
    for ax in main:
        legend = ax.get_legend()
        assert legend is not None and len(legend.get_texts()) >= 3
        event = [ln for ln in ax.get_lines() if ln.get_label() == "event"]
        assert len(event) == 1 and np.asarray(event[0].get_xdata(), float)[0] == 0.5
    assert [len(ax.child_axes) for ax in main] == [0, 0, 1, 0]
    insets = main[2].child_axes
    lo, hi = insets[0].get_xlim()
    assert lo < 0.5 < hi and hi - lo < 0.2
    assert len(insets[0].get_lines()) == 4


def test_secondary_figure_holds_each_update_to_the_end() -> None:
    data = SecondaryData(
        update_time=np.array([0.0, 0.2, 0.4]),
        K_u=np.array([[0.6, 0.6], [0.7, 0.7], [0.8, 0.8]]),
        delta=np.array([[0.0, 0.01], [0.0, 0.02], [0.0, 0.03]]),
        dg_names=("DG1", "DG2"),
        t_end=1.0,
        event_times=(0.3,),
        title="sec",
    )
    fig = secondary_figure(data)
    top, bottom = fig.axes
    assert top.get_ylabel() == "utilization [%]" and bottom.get_ylabel() == "angle [rad]"
    step = top.get_lines()[0]
    np.testing.assert_allclose(np.asarray(step.get_xdata(), float), [0.0, 0.2, 0.4, 1.0])
    np.testing.assert_allclose(np.asarray(step.get_ydata(), float), [60.0, 70.0, 80.0, 80.0])
    assert top.get_xlim() == (0.0, 1.0)


@pytest.mark.slow
def test_saved_png_has_paper_resolution(tmp_path: Path) -> None:
    path = save_figure(overview_figure(_overview()), tmp_path / "f.png")
    image = imread(path)
    assert image.shape[1] == int(10 * DPI) and image.shape[0] == int(8.5 * DPI)
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]


def test_written_files_get_the_usual_permissions(tmp_path: Path) -> None:
    import os

    from mgsim.atomic import atomic_path

    umask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "x.txt") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(umask)
    assert (tmp_path / "x.txt").stat().st_mode & 0o777 == 0o644
