"""The metrics of a streamed run in two passes over its samples, a chunk of time at a time.

Every metric of :mod:`mgsim.metrics` is a reduction over the samples of a window: a maximum
(and where it occurs), a minimum, the first and the last value, the first sample above the
pickup, and, once those are known, the last sample outside the settling band. Two passes
over the scratch file compute them with memory for one chunk of samples of every component;
the expressions are those of :mod:`mgsim.metrics`, so the numbers are the same bits.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.metrics import MetricsReport, Window, event_windows, voltage_deviation, window_slice
from mgsim.stream.scratch import SeriesScratch

Array = NDArray[np.float64]

TIME_ROWS = 2048
"""Samples read at once in each pass (every component)."""

SETTLING = ("line", "v_mag", "p")
"""Signals with overshoot and settling time (line current, bus-voltage magnitude, P_G)."""


def _signals(scratch: SeriesScratch, a: int, b: int, v_set: Array) -> dict[str, Array]:
    """The metric signals of samples ``a .. b - 1``, as :func:`mgsim.metrics.compute_metrics`
    derives them, and ``| |v| - V_set |`` (the summary's)."""
    v = scratch.ds["bus_v_dq"][a:b]
    v_ref = scratch.ds["bus_v_ref_dq"][a:b]
    dev_mag, dev_vec = voltage_deviation(v, v_ref)
    v_mag = np.hypot(v[..., 0], v[..., 1])
    return {
        "line": scratch.ds["line_i_mag"][a:b],
        "dev_mag": dev_mag,
        "dev_vec": dev_vec,
        "v_mag": v_mag,
        "p": scratch.ds["dg_p"][a:b],
        "p_ref": scratch.ds["dg_p_ref"][a:b],
        "v_set_dev": np.abs(v_mag - v_set),
    }


def _chunks(samples: int) -> Iterator[tuple[int, int]]:
    for a in range(0, samples, TIME_ROWS):
        yield a, min(a + TIME_ROWS, samples)


@dataclass
class _Extremes:
    """Running maximum (its first sample), minimum, first and last value of one window."""

    top: Array | None = None
    at: NDArray[np.int64] | None = None
    bottom: Array | None = None
    first: Array | None = None
    last: Array | None = None

    def add(self, v: Array, offset: int) -> None:
        """Rows ``v`` of the window, the first being its sample ``offset``."""
        idx = np.argmax(v, axis=0)
        top = v[idx, np.arange(v.shape[1])]
        bottom = np.min(v, axis=0)
        if self.top is None or self.at is None or self.bottom is None:
            self.top, self.at, self.bottom, self.first = top, idx + offset, bottom, v[0]
        else:
            higher = top > self.top  # on a tie the earlier sample stays, as argmax keeps it
            self.at = np.where(higher, idx + offset, self.at)
            self.top = np.where(higher, top, self.top)
            self.bottom = np.minimum(self.bottom, bottom)
        self.last = v[-1]


@dataclass
class _Window:
    """The reductions of one window: extremes of every signal, then the settling pass."""

    window: Window
    span: slice
    extremes: dict[str, _Extremes] = field(default_factory=dict)
    tolerance: dict[str, Array] = field(default_factory=dict)
    outside: dict[str, NDArray[np.int64]] = field(default_factory=dict)


def _overlap(span: slice, a: int, b: int) -> tuple[int, int]:
    return max(span.start, a), min(span.stop, b)


def _extremes_pass(
    scratch: SeriesScratch, wins: list[_Window], pickup: float, v_set: Array
) -> NDArray[np.int64]:
    """Pass 1: the extremes of every window; returns each line's first sample at or above
    ``pickup`` (-1 where none)."""
    first_trip = np.full(scratch.ds["line_i_mag"].shape[1], -1, dtype=np.int64)
    for a, b in _chunks(scratch.samples):
        sig = _signals(scratch, a, b, v_set)
        hit = sig["line"] >= pickup
        new = (first_trip < 0) & hit.any(axis=0)
        first_trip[new] = a + np.argmax(hit, axis=0)[new]
        for w in wins:
            lo, hi = _overlap(w.span, a, b)
            if hi <= lo:
                continue
            for name, values in sig.items():
                w.extremes.setdefault(name, _Extremes()).add(
                    values[lo - a : hi - a], lo - w.span.start
                )
    return first_trip


def _tolerances(w: _Window, band: float) -> None:
    """The settling band of each signal, as :func:`mgsim.metrics.settling_time` sets it."""
    for name in SETTLING:
        e = w.extremes[name]
        assert e.top is not None and e.bottom is not None and e.first is not None
        assert e.last is not None
        final, change = e.last, e.last - e.first
        scale = np.maximum(np.maximum(e.top, -e.bottom), 1e-300)
        w.tolerance[name] = np.where(
            np.abs(change) > 1e-9 * scale,
            band * np.abs(change),
            band * np.maximum(np.abs(final), 1e-6),
        )
        w.outside[name] = np.full(len(final), -1, dtype=np.int64)


def _settling_pass(scratch: SeriesScratch, wins: list[_Window], v_set: Array) -> None:
    """Pass 2: the last sample of each window outside its settling band."""
    for a, b in _chunks(scratch.samples):
        sig = _signals(scratch, a, b, v_set)
        for w in wins:
            lo, hi = _overlap(w.span, a, b)
            if hi <= lo:
                continue
            for name in SETTLING:
                final = w.extremes[name].last
                assert final is not None
                out = np.abs(sig[name][lo - a : hi - a] - final) > w.tolerance[name]
                any_ = out.any(axis=0)
                last = (hi - lo) - 1 - np.argmax(out[::-1], axis=0) + (lo - w.span.start)
                w.outside[name] = np.where(any_, last, w.outside[name])


def _overshoot(e: _Extremes) -> Array:
    """:func:`mgsim.metrics.overshoot` from the window's extremes."""
    assert e.top is not None and e.bottom is not None and e.first is not None
    assert e.last is not None
    final, change = e.last, e.last - e.first
    top, bottom = e.top, e.bottom
    scale = np.maximum(np.maximum(top, -bottom), 1e-300)
    beyond = np.where(change >= 0, top - final, final - bottom)
    significant = np.abs(change) > 1e-9 * scale
    safe_change = np.where(significant, np.abs(change), 1.0)
    out: Array = np.where(significant, np.maximum(beyond, 0.0) / safe_change, 0.0)
    return out


def _settling(w: _Window, name: str, time: Array) -> Array:
    """:func:`mgsim.metrics.settling_time` from the last sample outside the band."""
    t = time[w.span]
    last = w.outside[name]
    after = np.minimum(last + 1, len(t) - 1)
    out = np.where(last >= 0, t[after] - w.window.start, 0.0)
    length = w.window.end - w.window.start
    result: Array = np.where(out > 0.95 * length, np.nan, out)
    return result


def streamed_metrics(
    model: Model, scratch: SeriesScratch, time: Array
) -> tuple[MetricsReport, dict[str, Any]]:
    """Every metric of the run in ``scratch`` (samples at ``time`` [s]), as
    :func:`mgsim.results.results_metrics` computes it from the samples in memory (without
    the peaks between samples), and the summary of :meth:`mgsim.results.Results.summary`."""
    settings = model.scenario.metrics
    v_set = np.array([dg.V_set for dg in model.scenario.dgs])
    windows = event_windows(list(model.schedule.event_starts), float(time[-1]))
    wins = [_Window(w, window_slice(time, w)) for w in windows]
    first_trip = _extremes_pass(scratch, wins, settings.overcurrent_pickup, v_set)
    for w in wins:
        _tolerances(w, settings.settling_band)
    _settling_pass(scratch, wins, v_set)

    def rows(fn: Any) -> Array:
        return np.array([fn(w) for w in wins])

    report = MetricsReport(
        windows=tuple(windows),
        line_peak=rows(lambda w: w.extremes["line"].top),
        line_peak_time=rows(lambda w: time[w.span][w.extremes["line"].at]),
        v_dev_mag=rows(lambda w: w.extremes["dev_mag"].top),
        v_dev_vec=rows(lambda w: w.extremes["dev_vec"].top),
        line_overshoot=rows(lambda w: _overshoot(w.extremes["line"])),
        v_overshoot=rows(lambda w: _overshoot(w.extremes["v_mag"])),
        p_overshoot=rows(lambda w: _overshoot(w.extremes["p"])),
        line_settling=rows(lambda w: _settling(w, "line", time)),
        v_settling=rows(lambda w: _settling(w, "v_mag", time)),
        p_settling=rows(lambda w: _settling(w, "p", time)),
        sharing_error=rows(lambda w: _sharing(w.extremes)),
        overcurrent_time=np.where(first_trip >= 0, time[np.maximum(first_trip, 0)], np.nan),
        pickup=settings.overcurrent_pickup,
        band=settings.settling_band,
        continuous_method="not computed (metrics.between_samples)",
    )
    return report, _summary(model, wins[0].extremes, time)


def _sharing(e: dict[str, _Extremes]) -> Array:
    """``|P_G - P_G*|`` at the window's last sample."""
    p, p_ref = e["p"].last, e["p_ref"].last
    assert p is not None and p_ref is not None
    return np.asarray(np.abs(p - p_ref), dtype=np.float64)


def _summary(model: Model, e: dict[str, _Extremes], time: Array) -> dict[str, Any]:
    """:meth:`mgsim.results.Results.summary` from the whole run's extremes (the largest
    line current at its first sample, the first such line on a tie, as ``argmax`` does)."""
    line = e["line"]
    topo = model.plant.topology
    p, p_ref = e["p"].last, e["p_ref"].last
    assert p is not None and p_ref is not None
    value, t, which = 0.0, 0, 0
    if line.top is not None and line.at is not None and len(line.top):
        value = float(line.top.max())
        ties = np.flatnonzero(line.top == value)
        which = int(ties[np.argmin(line.at[ties])])
        t = int(line.at[which])
    return {
        "peak_line_current_pu": value,
        "peak_line": topo.line_ids[which] if topo.line_ids else "",
        "peak_line_time_s": float(time[t]),
        "initial_line_current_pu": float(line.first.max())
        if line.first is not None and len(line.first)
        else 0.0,
        "peak_voltage_deviation_pu": float(_top(e["dev_vec"]).max()),
        "peak_voltage_magnitude_deviation_pu": float(_top(e["v_set_dev"]).max()),
        "final_p_pu": p.tolist(),
        "final_p_ref_pu": p_ref.tolist(),
        "final_sharing_error_pu": float(np.abs(p - p_ref).max()),
    }


def _top(e: _Extremes) -> Array:
    assert e.top is not None
    return e.top
