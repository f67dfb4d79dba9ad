"""The text and the figure of ``mgsim compare`` (:mod:`mgsim.analysis.compare`)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from mgsim.analysis.compare import Comparison, ModelRun

METRIC_LABELS = {
    "peak_line_current_pu": "peak line current [pu]",
    "peak_voltage_deviation_pu": "peak abs(v - v*) [pu]",
    "peak_voltage_magnitude_deviation_pu": "peak abs(abs(v) - abs(v*)) [pu]",
    "max_sharing_error_pu": "sharing error at the end [pu]",
    "first_trip_s": "first overcurrent pickup [s]",
}
"""The headline metrics shown, in order."""


def _number(value: float, digits: int = 4) -> str:
    if not math.isfinite(value):
        return "-"
    return f"{value:.{digits}g}"


def _run_line(run: ModelRun) -> str:
    if run.failure:
        return f"{run.model}: stopped: {run.failure} ({run.seconds:.2f} s)"
    verdict = "diverging" if run.diverging else "not diverging"
    return f"{run.model}: {run.seconds:.2f} s, {verdict}"


SATURATED_SHARE = 0.01
"""A DG over-modulating in more than this share of its carrier periods saturates [-]."""


def verdict(c: Comparison) -> str:
    """One sentence: does the switch-level run follow the averaged one."""
    if c.switching.failure:
        return f"The switch-level run does not complete: {c.switching.failure}."
    if c.averaged.failure:
        return f"The averaged run does not complete: {c.averaged.failure}."
    worst = max((r.max_difference for r in c.rows), default=0.0)
    sw = c.switching.results
    share = sw.switching.overmodulated_share() if sw is not None and sw.switching else None
    if c.switching.diverging and not c.averaged.diverging:
        return (
            f"The switch-level run diverges where the averaged one does not ({worst:.3g} pu apart)."
        )
    if share is not None and share.max() > SATURATED_SHARE:
        ids = sw.model.plant.topology.dg_ids if sw is not None else ()
        j = int(np.argmax(share))
        return (
            f"The switch-level run saturates its bridges ({ids[j]} over-modulates in "
            f"{100 * share[j]:.3g} % of its carrier periods) and departs from the averaged "
            f"run by up to {worst:.3g} pu: the controller does not hold this plant at switch "
            "level."
        )
    return (
        f"Both runs complete; at the samples the switch-level states stay within "
        f"{worst:.3g} pu of the averaged ones."
    )


def markdown(c: Comparison) -> str:
    """The comparison as a Markdown report."""
    sw = c.scenario.simulation.switching
    carriers = sw.carriers(c.scenario.simulation.T_s)
    window = sw.waveforms[0] if sw.waveforms else None
    lines = [
        f"# {c.scenario.name}: averaged against switch-level",
        "",
        f"Two-level PWM bridges, {sw.modulation} modulation, {carriers} carrier period(s) per "
        f"control sample ({carriers / c.scenario.simulation.T_s / 1e3:g} kHz), V_dc "
        f"{sw.V_dc:g} V, angle {sw.angle}."
        + (f" Waveform window {window.start:g}-{window.end:g} s." if window else ""),
        "",
        f"- {_run_line(c.averaged)}",
        f"- {_run_line(c.switching)}",
        "",
        verdict(c),
        "",
    ]
    if c.rows:
        lines += [
            "| signal | max abs(difference) at the samples [pu] | where | fundamental, "
            "averaged [pu] | fundamental, switching [pu] | THD, switching | ripple p-p, "
            "switching [pu] |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r.signal} | {_number(r.max_difference)} | {r.element} at {r.time:.4f} s | "
            f"{_number(r.fundamental_averaged)} | {_number(r.fundamental_switching)} | "
            f"{_number(100 * r.thd, 3)} % | {_number(r.ripple, 3)} |"
            for r in c.rows
        ]
        lines += ["", "| metric | averaged | switching |", "|---|---|---|"]
        lines += [
            f"| {label} | {_number(c.metrics[key][0])} | {_number(c.metrics[key][1])} |"
            for key, label in METRIC_LABELS.items()
            if key in c.metrics
        ]
    return "\n".join(lines) + "\n"


def figure(c: Comparison) -> Figure:
    """Overlay of both models (bus-voltage and line-current magnitudes) and a zoom on the
    ripple (phase a of DG1's filter current and of bus 1's voltage in the window)."""
    fig = Figure(figsize=(11, 7), layout="constrained")
    axes = fig.subplots(2, 2)
    avg, sw = c.averaged.results, c.switching.results
    runs = [(r, label, style) for r, label, style in
            ((avg, "averaged", "-"), (sw, "switching", "--")) if r is not None]  # fmt: skip
    for res, label, style in runs:
        v, i = res.bus_v_dq, res.line_i_dq  # [pu]
        axes[0, 0].plot(res.time, np.hypot(v[:, 0, 0], v[:, 0, 1]), style, label=label)
        axes[0, 1].plot(res.time, np.hypot(i[:, :, 0], i[:, :, 1]).max(axis=1), style, label=label)
    axes[0, 0].set(title="(a) bus 1 voltage magnitude", xlabel="t [s]", ylabel="|v_o| [pu]")
    axes[0, 1].set(title="(b) largest line current", xlabel="t [s]", ylabel="max |i_l| [pu]")
    _zoom(axes[1, 0], axes[1, 1], c)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"{c.scenario.name}: averaged against switch-level")
    return fig


def _zoom(ax_i: Axes, ax_v: Axes, c: Comparison) -> None:
    """Panels (c) and (d): the first tenth of three cycles of the window."""
    sw, avg = c.switching.results, c.averaged.results
    if sw is None or sw.switching is None or not sw.switching.waveforms:
        for ax in (ax_i, ax_v):
            ax.text(0.5, 0.5, "no switch-level waveform", ha="center", transform=ax.transAxes)
        return
    wave = sw.switching.waveforms[0]
    pu = sw.model.plant.pu
    stop = wave.time[0] + 3 / c.scenario.base.f_nominal / 10  # a tenth of 3 cycles
    keep = wave.time <= stop
    ax_i.plot(wave.time[keep], wave.signals["i_a"][keep, 0, 0] / pu.i_base, label="switching")
    ax_v.plot(wave.time[keep], wave.signals["v_o"][keep, 0, 0] / pu.v_base, label="switching")
    if avg is not None:
        inside = (avg.time >= wave.time[0]) & (avg.time <= stop)
        t = avg.time[inside]
        turn = np.exp(1j * pu.omega * t)
        lay = avg.model.plant.layout
        pairs = ((ax_i, "i_ad", "i_aq", pu.i_base), (ax_v, "v_od", "v_oq", pu.v_base))
        for ax, d, q, base in pairs:
            vector = avg.x[inside, lay[d]][:, 0] + 1j * avg.x[inside, lay[q]][:, 0]
            ax.plot(t, np.real(turn * vector) / base, "o", ms=3, label="averaged (samples)")
    ax_i.set(title="(c) DG1 filter current, phase a", xlabel="t [s]", ylabel="i_a [pu]")
    ax_v.set(title="(d) bus 1 voltage, phase a", xlabel="t [s]", ylabel="v_o [pu]")
