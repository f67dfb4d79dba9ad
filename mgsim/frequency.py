"""Bus frequencies from the PLL (:mod:`mgsim.physics.pll`) at every control sample, and
their extremes: nadir, peak and the rate of change of frequency (RoCoF) over a window."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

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


def frequency_report(res: Results) -> FrequencyReport:
    """The PLL frequencies of every bus at every control sample of ``res`` (its metric
    signals: every sample when the engine kept them) and their extremes."""
    sc = res.model.scenario
    settings = sc.metrics.pll
    series = res.metric_series()
    time = series.time
    T_s = float(time[1] - time[0]) if len(time) > 1 else res.model.T_s
    f = bus_frequency(series.bus_v_dq, T_s, sc.base.f_nominal, settings.bandwidth, settings.damping)
    lag = max(1, round(settings.rocof_window / T_s))
    if len(time) > lag:
        rate = np.abs(f[lag:] - f[:-lag]) / (lag * T_s)
        rocof = _at(rate, time[lag:], int(np.argmax(rate)))
    else:
        rocof = (0.0, 0, 0.0)
    return FrequencyReport(
        time,
        f,
        _at(f, time, int(np.argmin(f))),
        _at(f, time, int(np.argmax(f))),
        rocof,
        lag * T_s,
    )


def write_frequency(w: ScaleWriter, f: Any, res: Results) -> None:
    """``/bus/f`` [Hz] at the stored samples (the PLL run at every control sample) and the
    extremes as root attributes ``frequency_{nadir,peak,rocof}_{value,bus,time}``."""
    report = frequency_report(res)
    stored = report.f if len(report.time) == len(res.sample) else report.f[res.sample]
    w.data("bus", "f", stored, ("time", "bus"), "Hz")
    buses = res.model.plant.topology.bus_ids
    for name, (value, bus, when) in (
        ("nadir", report.nadir), ("peak", report.peak), ("rocof", report.rocof)
    ):  # fmt: skip
        f.attrs[f"frequency_{name}_value"] = value
        f.attrs[f"frequency_{name}_bus"] = buses[bus] if buses else ""
        f.attrs[f"frequency_{name}_time"] = when
    f.attrs["frequency_rocof_window_s"] = report.window
    f.attrs["frequency_pll_bandwidth_hz"] = res.model.scenario.metrics.pll.bandwidth
