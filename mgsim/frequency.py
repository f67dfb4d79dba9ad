"""Bus frequencies from the PLL (:mod:`mgsim.physics.pll`) at every control sample, and
their extremes: nadir, peak and the rate of change of frequency (RoCoF) over a window."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.metrics import Window, event_windows
from mgsim.physics.pll import bus_frequency
from mgsim.results import Results

if TYPE_CHECKING:
    from mgsim.results_file import ScaleWriter

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FrequencyReport:
    """The bus frequencies of a run and their extremes (at every control sample).

    Attributes
    ----------
    time
        Sample times [s], ``(K,)``.
    f
        PLL frequency of each bus [Hz], ``(K, bus)``.
    nadir, peak
        ``(f [Hz], bus index, time [s])`` of the lowest and the highest frequency.
    rocof
        ``(|df/dt| [Hz/s], bus index, time [s])``: the largest ``|f(t) - f(t - w)| / w``.
    window
        The RoCoF window ``w`` [s].
    windows
        The same per event window, with the settling time (:class:`WindowFrequency`).
    """

    time: Array
    f: Array
    nadir: tuple[float, int, float]
    peak: tuple[float, int, float]
    rocof: tuple[float, int, float]
    window: float
    windows: tuple[WindowFrequency, ...] = ()


def _at(values: Array, time: Array, k: int) -> tuple[float, int, float]:
    row, col = divmod(k, values.shape[1])
    return float(values[row, col]), int(col), float(time[row])


Extreme = tuple[float, int, float]
"""``(value, bus index, time [s])``."""


def _low_high(f: Array, time: Array) -> tuple[Extreme, Extreme]:
    """Nadir and peak of the frequencies ``f`` ``(K, bus)`` at ``time``."""
    if not f.size:
        return (np.inf, 0, 0.0), (-np.inf, 0, 0.0)
    return _at(f, time, int(np.argmin(f))), _at(f, time, int(np.argmax(f)))


@dataclass(frozen=True)
class WindowFrequency:
    """The frequency extremes of one event window (:func:`mgsim.metrics.event_windows`).

    Attributes
    ----------
    window
        The window.
    nadir, peak, rocof
        As :class:`FrequencyReport`'s, inside the window (the RoCoF's window ending there).
    last_outside
        Time [s] of the last sample at which some bus's frequency lies outside the settling
        band around its own frequency at the window's end (-inf: none).
    """

    window: Window
    nadir: Extreme
    peak: Extreme
    rocof: Extreme
    last_outside: float

    @property
    def settling(self) -> float:
        """Settling time [s] after the window's start: 0 if the frequency never left the band."""
        return max(0.0, self.last_outside - self.window.start)

    def merged(self, other: WindowFrequency) -> WindowFrequency:
        """The extremes of two groups of buses of the same window."""
        return WindowFrequency(
            self.window,
            min(self.nadir, other.nadir, key=lambda e: e[0]),
            max(self.peak, other.peak, key=lambda e: e[0]),
            max(self.rocof, other.rocof, key=lambda e: e[0]),
            max(self.last_outside, other.last_outside),
        )


def window_frequencies(
    f: Array, time: Array, windows: Iterable[Window], lag: int, T_s: float, band: float
) -> list[WindowFrequency]:
    """Nadir, peak, RoCoF and the last sample outside ``band`` [Hz] of the frequencies ``f``
    ``(K, bus)`` [Hz] at ``time`` [s] in each window (samples ``start <= t <= end``)."""
    out = []
    for w in windows:
        lo, hi = np.searchsorted(time, [w.start - 0.5 * T_s, w.end + 0.5 * T_s])
        part, when = f[lo:hi], time[lo:hi]
        low, high = _low_high(part, when)
        first = max(lo, lag)  # the RoCoF windows that end inside this window
        if hi > first and f.size:
            rate = np.abs(f[first:hi] - f[first - lag : hi - lag]) / (lag * T_s)
            fast = _at(rate, time[first:hi], int(np.argmax(rate)))
        else:
            fast = (0.0, 0, w.start)
        last = -np.inf
        if part.size:
            outside = np.flatnonzero(np.any(np.abs(part - part[-1]) > band, axis=1))
            last = float(when[outside[-1]]) if len(outside) else -np.inf
        out.append(WindowFrequency(w, low, high, fast, last))
    return out


def _lag(window: float, T_s: float) -> int:
    """Samples of the RoCoF window ``window`` [s] (at least one)."""
    return max(1, round(window / T_s))


def frequency_report(res: Results) -> FrequencyReport:
    """The PLL frequencies of every bus at every control sample of ``res`` (its metric
    signals: every sample when the engine kept them) and their extremes."""
    sc = res.model.scenario
    settings = sc.metrics.pll
    series = res.metric_series()
    time = series.time
    T_s = float(time[1] - time[0]) if len(time) > 1 else res.model.T_s
    f = bus_frequency(series.bus_v_dq, T_s, sc.base.f_nominal, settings.bandwidth, settings.damping)
    lag = _lag(settings.rocof_window, T_s)
    windows = window_frequencies(
        f, time, _windows(res.model, time), lag, T_s, settings.settling_band
    )
    whole = windows[0]  # the overall window
    return FrequencyReport(time, f, whole.nadir, whole.peak, whole.rocof, lag * T_s, tuple(windows))


def _windows(model: Model, time: Array) -> list[Window]:
    """The overall window and one per event (:func:`mgsim.metrics.event_windows`)."""
    end = float(time[-1]) if len(time) else 0.0
    return event_windows(list(model.schedule.event_starts), end)


def blocked_frequency(
    model: Model,
    blocks: Iterable[tuple[int, Array]],
    time: Array,
    stored: NDArray[np.int64],
) -> tuple[Array, list[WindowFrequency], float]:
    """The frequencies at the ``stored`` samples and the extremes over every sample of each
    window (the overall one first), from the bus voltages at every sample of ``time`` given
    by groups of buses: ``(first bus, (K, buses, 2))`` (each bus's PLL is its own, so a group
    at a time is exact and bounded in memory)."""
    sc = model.scenario
    settings = sc.metrics.pll
    T_s = float(time[1] - time[0]) if len(time) > 1 else model.T_s
    lag = _lag(settings.rocof_window, T_s)
    out = np.empty((len(stored), model.plant.n))
    windows = _windows(model, time)
    merged: list[WindowFrequency] | None = None
    for first, v in blocks:
        f = bus_frequency(v, T_s, sc.base.f_nominal, settings.bandwidth, settings.damping)
        out[:, first : first + f.shape[1]] = f[stored]
        found = [
            WindowFrequency(
                w.window,
                _shifted(w.nadir, first),
                _shifted(w.peak, first),
                _shifted(w.rocof, first),
                w.last_outside,
            )
            for w in window_frequencies(f, time, windows, lag, T_s, settings.settling_band)
        ]
        merged = (
            found if merged is None else [a.merged(b) for a, b in zip(merged, found, strict=True)]
        )
    if merged is None:  # no buses
        merged = [
            WindowFrequency(w, (np.inf, 0, 0.0), (-np.inf, 0, 0.0), (0.0, 0, 0.0), -np.inf)
            for w in windows
        ]
    return out, merged, lag * T_s


def _shifted(e: Extreme, first: int) -> Extreme:
    """An extreme of a group of buses starting at bus ``first``, its bus index made global."""
    return (e[0], e[1] + first, e[2])


def write_frequency(
    w: ScaleWriter,
    f: Any,
    model: Model,
    blocks: Iterable[tuple[int, Array]],
    time: Array,
    stored: NDArray[np.int64],
) -> None:
    """``/bus/f`` [Hz] at the stored samples (the PLL run at every control sample) and the
    extremes as root attributes ``frequency_{nadir,peak,rocof}_{value,bus,time}``; the bus
    voltages come in groups of buses (:func:`blocked_frequency`)."""
    values, windows, window = blocked_frequency(model, blocks, time, stored)
    w.data("bus", "f", values, ("time", "bus"), "Hz")
    buses = model.plant.topology.bus_ids
    overall = windows[0]
    for name, (value, bus, when) in zip(
        ("nadir", "peak", "rocof"), (overall.nadir, overall.peak, overall.rocof), strict=True
    ):
        f.attrs[f"frequency_{name}_value"] = value
        f.attrs[f"frequency_{name}_bus"] = buses[bus] if buses else ""
        f.attrs[f"frequency_{name}_time"] = when
    f.attrs["frequency_rocof_window_s"] = window
    f.attrs["frequency_pll_bandwidth_hz"] = model.scenario.metrics.pll.bandwidth
    f.attrs["frequency_settling_band_hz"] = model.scenario.metrics.pll.settling_band
    f.attrs["frequency_settling_s"] = overall.settling
    _write_windows(f, windows, buses)


def _write_windows(f: Any, windows: list[WindowFrequency], buses: tuple[str, ...]) -> None:
    """The per-window extremes as root attributes ``frequency_window_*`` (one entry each)."""
    f.attrs["frequency_window_label"] = [w.window.label for w in windows]
    f.attrs["frequency_window_start_s"] = [w.window.start for w in windows]
    f.attrs["frequency_window_settling_s"] = [w.settling for w in windows]
    for name in ("nadir", "peak", "rocof"):
        ext = [getattr(w, name) for w in windows]
        f.attrs[f"frequency_window_{name}_value"] = [e[0] for e in ext]
        f.attrs[f"frequency_window_{name}_bus"] = [buses[e[1]] if buses else "" for e in ext]
        f.attrs[f"frequency_window_{name}_time"] = [e[2] for e in ext]


def frequency_of_results(w: ScaleWriter, f: Any, res: Results) -> None:
    """:func:`write_frequency` of a run held in memory (its metric signals)."""
    series = res.metric_series()
    full = len(series.time) != len(res.sample)
    stored = res.sample if full else np.arange(len(res.sample), dtype=np.int64)
    write_frequency(w, f, res.model, [(0, series.bus_v_dq)], series.time, stored)
