"""The metrics and the summary of a streamed run, from its scratch file.

:func:`stream_metrics` gives the numbers a run held in memory gives
(:func:`mgsim.results.results_metrics`, :meth:`mgsim.results.Results.summary`): in two
passes over chunks of time (:mod:`mgsim.stream.reduce`), or, when the peaks between samples
are computed (loops of at most 300 states), from every signal read at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.metrics import MetricsReport
from mgsim.physics.power import magnitude
from mgsim.results import series_metrics
from mgsim.series import IntersamplePeaks, MetricSeries
from mgsim.stream.scratch import SeriesScratch

Array = NDArray[np.float64]


def series_block(scratch: SeriesScratch, time: Array, sel: dict[str, slice]) -> MetricSeries:
    """Every sample of the components ``sel`` from the scratch file."""
    return MetricSeries(
        time=time,
        line_i_mag=scratch.read("line_i_mag", sel["line"]),
        bus_v_dq=scratch.read("bus_v_dq", sel["bus"]),
        bus_v_ref_dq=scratch.read("bus_v_ref_dq", sel["bus"]),
        dg_p=scratch.read("dg_p", sel["dg"]),
        dg_p_ref=scratch.read("dg_p_ref", sel["dg"]),
    )


def stream_metrics(
    model: Model, scratch: SeriesScratch, time: Array, peaks: IntersamplePeaks | None = None
) -> tuple[MetricsReport, dict[str, Any]]:
    """The metrics report and the summary of the run in ``scratch`` (samples at ``time``):
    in two passes over chunks of time (:mod:`mgsim.stream.reduce`), or, with the peaks
    between samples (small loops only), from every signal read at once."""
    if peaks is None:
        from mgsim.stream.reduce import streamed_metrics

        return streamed_metrics(model, scratch, time)
    sel = {k: slice(None) for k in ("line", "bus", "dg")}
    s = series_block(scratch, time, sel)
    return series_metrics(model, s, peaks), _combine(model, [_block_summary(model, s, sel)])


def _block_summary(model: Model, s: MetricSeries, sel: dict[str, slice]) -> dict[str, Any]:
    """The parts of :meth:`mgsim.results.Results.summary` of one block."""
    i_mag = s.line_i_mag
    dev = s.bus_v_dq - s.bus_v_ref_dq
    v_mag = magnitude(s.bus_v_dq[..., 0], s.bus_v_dq[..., 1])
    v_set = np.array([dg.V_set for dg in model.scenario.dgs])[sel["bus"]]
    peak: tuple[float, int, int] | None = None
    if i_mag.size:
        t, line = np.unravel_index(np.argmax(i_mag), i_mag.shape)
        peak = (float(i_mag[t, line]), int(t), int(line) + (sel["line"].start or 0))
    return {
        "peak": peak,
        "initial": float(i_mag[0].max()) if i_mag.size else None,
        "dev": float(magnitude(dev[..., 0], dev[..., 1]).max()) if dev.size else None,
        "mag": float(np.abs(v_mag - v_set).max()) if v_mag.size else None,
        "p": s.dg_p[-1],
        "p_ref": s.dg_p_ref[-1],
    }


def _largest(parts: list[dict[str, Any]], key: str) -> float:
    values = [p[key] for p in parts if p[key] is not None]
    return max(values) if values else 0.0


def _combine(model: Model, parts: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary of all blocks (the first largest sample wins, as ``argmax`` picks it)."""
    peaks = [p["peak"] for p in parts if p["peak"] is not None]
    value, t, line = max(peaks, key=lambda v: (v[0], -v[1], -v[2])) if peaks else (0.0, 0, 0)
    topo = model.plant.topology
    p = np.concatenate([b["p"] for b in parts])
    p_ref = np.concatenate([b["p_ref"] for b in parts])
    dt = model.T_s
    return {
        "peak_line_current_pu": value,
        "peak_line": topo.line_ids[line] if topo.line_ids else "",
        "peak_line_time_s": float(np.float64(t) * dt),
        "initial_line_current_pu": _largest(parts, "initial"),
        "peak_voltage_deviation_pu": _largest(parts, "dev"),
        "peak_voltage_magnitude_deviation_pu": _largest(parts, "mag"),
        "final_p_pu": p.tolist(),
        "final_p_ref_pu": p_ref.tolist(),
        "final_sharing_error_pu": float(np.abs(p - p_ref).max()),
    }
