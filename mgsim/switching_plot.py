"""The ``switching`` figure: the waveforms inside the carrier periods of a switch-level run's
first waveform window (``/switching/window_0``), drawn from the results file."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from mgsim.results_read import StoredResults

CYCLES = 2.0
"""Fundamental cycles drawn from the window's start (its whole length if shorter)."""


def window_of(stored: StoredResults) -> dict[str, Any] | None:
    """The first window's time, phase-a signals, THD and ripple, or None if the file has no
    waveform window (an averaged run, or no ``simulation.switching.waveforms``)."""
    import h5py

    with h5py.File(stored.path, "r") as f:
        if "switching/window_0" not in f:
            return None
        w, g = f["switching/window_0"], f["switching"]
        f_nominal = float(g.attrs["f_nominal_Hz"])
        t = w["t"][()]
        keep = t <= t[0] + CYCLES / f_nominal if len(t) else slice(None)
        return {
            "t": t[keep],
            "i_a": w["i_a"][()][keep, :, 0],
            "v_o": w["v_o"][()][keep, :, 0],
            "v_inv": w["v_inv"][()][keep, 0, 0],
            "thd_i_a": w["thd_i_a"][()],
            "thd_v_o": w["thd_v_o"][()],
            "ripple_i_a": w["ripple_i_a"][()],
            "i_base": float(g.attrs["i_base_A"]),
            "v_base": float(g.attrs["v_base_V"]),
        }


def switching_figure(stored: StoredResults, window: dict[str, Any]) -> Figure:
    """(a) the filter current of every DG, (b) the bus voltages, phase a [pu], (c) DG1's
    bridge phase voltage [V], over the first cycles of the first waveform window; THD and
    ripple of the whole window in the titles."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    data = stored.overview
    i_base, v_base = window["i_base"], window["v_base"]
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    t = window["t"]
    dgs, buses = data.dg_names, data.bus_names
    for j, name in enumerate(dgs):
        axes[0].plot(t, window["i_a"][:, j] / i_base, linewidth=0.8, label=name)
    for j, name in enumerate(buses):
        axes[1].plot(t, window["v_o"][:, j] / v_base, linewidth=0.8, label=name)
    axes[2].step(t, window["v_inv"], where="post", linewidth=0.6, color="0.2")
    thd_i = ", ".join(f"{d} {100 * v:.3g} %" for d, v in zip(dgs, window["thd_i_a"], strict=True))
    rip = ", ".join(
        f"{d} {v / i_base:.3g} pu" for d, v in zip(dgs, window["ripple_i_a"], strict=True)
    )
    thd_v = ", ".join(f"{b} {100 * v:.3g} %" for b, v in zip(buses, window["thd_v_o"], strict=True))
    titles = (
        f"(a) filter current, phase a [pu]: THD {thd_i}; ripple p-p {rip}",
        f"(b) bus voltage, phase a [pu]: THD {thd_v}",
        f"(c) {dgs[0]} bridge phase voltage, phase a [V] (pole voltage less the legs' mean)",
    )
    for ax, title in zip(axes, titles, strict=True):
        ax.set_title(title, loc="left", fontsize=9)
        ax.grid(True, linewidth=0.4, alpha=0.6)
    for ax in axes[:2]:
        ax.legend(fontsize=7, ncol=min(len(dgs), 6), loc="upper right")
    axes[2].set_xlabel("time [s]")
    if len(t):
        axes[2].set_xlim(float(t[0]), float(t[-1]))
    fig.suptitle(f"{data.title}: inside the carrier periods ({np.ptp(t) * 1e3:.3g} ms)")
    return fig
