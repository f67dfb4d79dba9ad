"""Bus frequencies from the PLL (:mod:`mgsim.physics.pll`) at every control sample, and
their extremes: nadir, peak and the rate of change of frequency (RoCoF) over a window."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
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
    """

    time: Array
    f: Array
    nadir: tuple[float, int, float]
    peak: tuple[float, int, float]
    rocof: tuple[float, int, float]
    window: float


def _at(values: Array, time: Array, k: int) -> tuple[float, int, float]:
    row, col = divmod(k, values.shape[1])
    return float(values[row, col]), int(col), float(time[row])


Extreme = tuple[float, int, float]
"""``(value, bus index, time [s])``."""


def _extremes(f: Array, time: Array, lag: int, T_s: float) -> tuple[Extreme, Extreme, Extreme]:
    """Nadir, peak and RoCoF over ``lag`` samples of the frequencies ``f`` ``(K, bus)``."""
    if len(time) > lag and f.size:
        rate = np.abs(f[lag:] - f[:-lag]) / (lag * T_s)
        rocof = _at(rate, time[lag:], int(np.argmax(rate)))
    else:
        rocof = (0.0, 0, 0.0)
    if not f.size:
        return (np.inf, 0, 0.0), (-np.inf, 0, 0.0), rocof
    return _at(f, time, int(np.argmin(f))), _at(f, time, int(np.argmax(f))), rocof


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
    return FrequencyReport(time, f, *_extremes(f, time, lag, T_s), lag * T_s)


def blocked_frequency(
    model: Model,
    blocks: Iterable[tuple[int, Array]],
    time: Array,
    stored: NDArray[np.int64],
) -> tuple[Array, tuple[Extreme, Extreme, Extreme], float]:
    """The frequencies at the ``stored`` samples and the extremes over every sample, from
    the bus voltages at every sample of ``time`` given by groups of buses: ``(first bus,
    (K, buses, 2))`` (each bus's PLL is its own, so a group at a time is exact and bounded
    in memory)."""
    sc = model.scenario
    settings = sc.metrics.pll
    T_s = float(time[1] - time[0]) if len(time) > 1 else model.T_s
    lag = _lag(settings.rocof_window, T_s)
    out = np.empty((len(stored), model.plant.n))
    nadir, peak, rocof = (np.inf, 0, 0.0), (-np.inf, 0, 0.0), (-np.inf, 0, 0.0)
    for first, v in blocks:
        f = bus_frequency(v, T_s, sc.base.f_nominal, settings.bandwidth, settings.damping)
        out[:, first : first + f.shape[1]] = f[stored]
        low, high, fast = _extremes(f, time, lag, T_s)
        if low[0] < nadir[0]:
            nadir = (low[0], low[1] + first, low[2])
        if high[0] > peak[0]:
            peak = (high[0], high[1] + first, high[2])
        if fast[0] > rocof[0]:
            rocof = (fast[0], fast[1] + first, fast[2])
    return out, (nadir, peak, rocof), lag * T_s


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
    values, extremes, window = blocked_frequency(model, blocks, time, stored)
    w.data("bus", "f", values, ("time", "bus"), "Hz")
    buses = model.plant.topology.bus_ids
    for name, (value, bus, when) in zip(("nadir", "peak", "rocof"), extremes, strict=True):
        f.attrs[f"frequency_{name}_value"] = value
        f.attrs[f"frequency_{name}_bus"] = buses[bus] if buses else ""
        f.attrs[f"frequency_{name}_time"] = when
    f.attrs["frequency_rocof_window_s"] = window
    f.attrs["frequency_pll_bandwidth_hz"] = model.scenario.metrics.pll.bandwidth


def frequency_of_results(w: ScaleWriter, f: Any, res: Results) -> None:
    """:func:`write_frequency` of a run held in memory (its metric signals)."""
    series = res.metric_series()
    full = len(series.time) != len(res.sample)
    stored = res.sample if full else np.arange(len(res.sample), dtype=np.int64)
    write_frequency(w, f, res.model, [(0, series.bus_v_dq)], series.time, stored)
