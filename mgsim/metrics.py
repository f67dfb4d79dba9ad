"""Table III metrics and beyond: pure functions on result arrays.

Every function takes plain arrays (time first) and returns plain numbers or arrays, so the
metrics can be checked against closed-form signals and computed from a results file alone.

Definitions
-----------
transient window
    From an event (load step or ramp start) to the next event, or to the end of the run.
    The "overall" window is the whole run.
peak line current
    ``max_t |i_l(t)|`` over the window, per line and over all lines [pu].
voltage deviation
    In magnitude, ``max_t | |v_o(t)| - |v_o*(t)| |``; as a dq vector,
    ``max_t |v_o(t) - v_o*(t)|`` [pu].
overshoot
    How far a signal goes past its final value, relative to the change across the window:
    ``max(0, extreme beyond final) / |final - initial|`` [-]; zero when the change is below
    ``1e-9`` of the signal's scale.
settling time
    Time from the window's start until the signal stays within a band of ``band`` times the
    change ``|final - initial|`` around its final value (2 % by default) [s]. When the change
    is negligible, the band is ``band`` times ``max(|final|, 1e-6)``. The final value is the
    last sample of the window, so a signal still moving at the end "settles" just before it:
    a settling time in the last 5 % of the window is reported as ``nan`` (not settled).
sharing error
    ``|P_G - P_G*|`` per DG at the end of the window [pu].
overcurrent
    The first time each line's current magnitude reaches the instantaneous pickup [s], or
    ``nan`` if it never does.
continuous peaks
    Every metric above reads every control sample (whatever the output stride). Peaks are
    also given between samples (``*_continuous``): the largest value of the exact solution
    inside the sample intervals of the window (``[t_k, t_k+1]`` with both ends in it),
    from :mod:`mgsim.engine.intersample`; ``nan`` where not computed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mgsim.series import IntersamplePeaks

if TYPE_CHECKING:
    from mgsim.protection import Margin, Trip

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Window:
    """A time window of a run [s], labelled for tables (``"overall"``, ``"event 0 @ 0.5 s"``)."""

    label: str
    start: float
    end: float


def event_windows(event_times: list[float], t_end: float) -> list[Window]:
    """Windows from each event to the next one (or to ``t_end``), after the overall window.

    Parameters
    ----------
    event_times
        Times at which events start [s], in any order; duplicates are merged.
    t_end
        End of the run [s].
    """
    windows = [Window("overall", 0.0, t_end)]
    times = sorted({t for t in event_times if t < t_end})
    for k, start in enumerate(times):
        end = times[k + 1] if k + 1 < len(times) else t_end
        windows.append(Window(f"event {k} @ {start:g} s", start, end))
    return windows


def window_slice(time: FloatArray, window: Window) -> slice:
    """The samples inside ``[start, end]`` of the window as a slice of the sorted ``time``
    (the same samples as :func:`window_mask`, without copying the signals)."""
    lo = int(np.searchsorted(time, window.start, side="left"))
    hi = int(np.searchsorted(time, window.end, side="right"))
    return slice(lo, hi)


def window_mask(time: FloatArray, window: Window) -> NDArray[np.bool_]:
    """Samples inside ``[start, end]`` of the window."""
    return (time >= window.start) & (time <= window.end)


def peak(time: FloatArray, values: FloatArray, window: Window) -> tuple[FloatArray, FloatArray]:
    """Per-column maximum of ``values`` (time, k) in the window and the time it occurs [s]."""
    mask = window_slice(time, window)
    t = time[mask]
    v = values[mask]
    idx = np.argmax(v, axis=0)
    return v[idx, np.arange(v.shape[1])], t[idx]


def voltage_deviation(v_dq: FloatArray, v_ref_dq: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Deviation of bus voltages (time, bus, 2) from their references [pu].

    Returns
    -------
    magnitude, vector
        ``| |v| - |v*| |`` and ``|v - v*|``, each (time, bus).
    """
    v_mag = np.hypot(v_dq[..., 0], v_dq[..., 1])
    mag = np.abs(v_mag - np.hypot(v_ref_dq[..., 0], v_ref_dq[..., 1]))
    vec = np.hypot(v_dq[..., 0] - v_ref_dq[..., 0], v_dq[..., 1] - v_ref_dq[..., 1])
    return mag, vec


def _change(values: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    initial = values[0]
    final = values[-1]
    return initial, final, final - initial


def overshoot(time: FloatArray, values: FloatArray, window: Window) -> FloatArray:
    """Overshoot of each column of ``values`` (time, k) past its final value in the window [-].

    Relative to the change across the window; see the module docstring.
    """
    v = values[window_slice(time, window)]
    _, final, change = _change(v)
    top, bottom = np.max(v, axis=0), np.min(v, axis=0)
    scale = np.maximum(np.maximum(top, -bottom), 1e-300)  # max |v|, without a copy of v
    beyond = np.where(change >= 0, top - final, final - bottom)
    significant = np.abs(change) > 1e-9 * scale
    safe_change = np.where(significant, np.abs(change), 1.0)
    return np.where(significant, np.maximum(beyond, 0.0) / safe_change, 0.0)


def settling_time(
    time: FloatArray, values: FloatArray, window: Window, band: float = 0.02
) -> FloatArray:
    """Settling time of each column of ``values`` (time, k) in the window [s].

    See the module docstring for the band. ``nan`` where the signal has not settled.
    """
    mask = window_slice(time, window)
    t = time[mask]
    v = values[mask]
    _, final, change = _change(v)
    scale = np.maximum(np.maximum(np.max(v, axis=0), -np.min(v, axis=0)), 1e-300)
    tolerance = np.where(
        np.abs(change) > 1e-9 * scale, band * np.abs(change), band * np.maximum(np.abs(final), 1e-6)
    )
    outside = np.abs(v - final) > tolerance
    ever = outside.any(axis=0)
    last = len(v) - 1 - np.argmax(outside[::-1], axis=0)  # last sample outside the band
    after = np.minimum(last + 1, len(t) - 1)
    out = np.where(ever, t[after] - window.start, 0.0)
    length = window.end - window.start
    return np.where(out > 0.95 * length, np.nan, out)


def sharing_error(time: FloatArray, p: FloatArray, p_ref: FloatArray, window: Window) -> FloatArray:
    """``|P_G - P_G*|`` per DG at the last sample of the window [pu]."""
    idx = window_slice(time, window).stop - 1
    return np.asarray(np.abs(p[idx] - p_ref[idx]), dtype=np.float64)


def overcurrent_times(time: FloatArray, i_mag: FloatArray, pickup: float) -> FloatArray:
    """First time each line's current magnitude (time, line) reaches ``pickup`` [s], else nan."""
    hit = i_mag >= pickup
    first = np.argmax(hit, axis=0)
    return np.where(hit.any(axis=0), time[first], np.nan)


@dataclass(frozen=True)
class MetricsReport:
    """All metrics of one run, per window (row 0 is the whole run).

    Array attributes are ``(window, component)``: components are lines for ``line_*``, buses
    for ``v_*`` and DGs for ``p_*`` and ``sharing_error``. ``trips``: when each relay of
    ``protection.relays`` would operate (:mod:`mgsim.protection`), ``margins``: how close
    each of their elements came.
    """

    windows: tuple[Window, ...]
    line_peak: FloatArray
    line_peak_time: FloatArray
    v_dev_mag: FloatArray
    v_dev_vec: FloatArray
    line_overshoot: FloatArray
    v_overshoot: FloatArray
    p_overshoot: FloatArray
    line_settling: FloatArray
    v_settling: FloatArray
    p_settling: FloatArray
    sharing_error: FloatArray
    overcurrent_time: FloatArray
    pickup: float
    band: float
    line_peak_continuous: FloatArray | None = None
    v_dev_vec_continuous: FloatArray | None = None
    v_dev_mag_continuous: FloatArray | None = None
    continuous_method: str = ""
    trips: tuple[Trip, ...] = ()
    margins: tuple[Margin, ...] = ()

    def headline(self) -> dict[str, float]:
        """Table III numbers: the first event's window (or the whole run without events).

        Keys: ``peak_line_current_pu`` (over all lines), ``peak_voltage_deviation_pu``
        (``|v - v*|`` over all buses), ``peak_voltage_magnitude_deviation_pu``,
        ``max_sharing_error_pu`` (end of the run), ``first_trip_s`` (nan if none), and
        the peaks between samples ``peak_line_current_continuous_pu``,
        ``peak_voltage_deviation_continuous_pu`` (nan if not computed).
        """
        row = 1 if len(self.windows) > 1 else 0
        trips = self.overcurrent_time[np.isfinite(self.overcurrent_time)]
        return {
            "peak_line_current_pu": _max(self.line_peak[row]),
            "peak_voltage_deviation_pu": _max(self.v_dev_vec[row]),
            "peak_voltage_magnitude_deviation_pu": _max(self.v_dev_mag[row]),
            "max_sharing_error_pu": _max(self.sharing_error[0]),
            "first_trip_s": float(trips.min()) if trips.size else float("nan"),
            "peak_line_current_continuous_pu": _row_max(self.line_peak_continuous, row),
            "peak_voltage_deviation_continuous_pu": _row_max(self.v_dev_vec_continuous, row),
        }


def _max(values: FloatArray) -> float:
    return float(values.max()) if values.size else 0.0


def _row_max(values: FloatArray | None, row: int) -> float:
    return float("nan") if values is None else _max(values[row])


def continuous_peaks(
    time: FloatArray,
    at_sample: FloatArray,
    intervals: NDArray[np.int64],
    inside: FloatArray,
    windows: tuple[Window, ...],
) -> FloatArray:
    """Per window, the largest value between samples: the at-sample peaks ``(window, k)``
    raised by the interval maxima ``inside`` ``(C, k)`` of the intervals (by first sample)
    that lie in the window."""
    out = at_sample.copy()
    if len(intervals) == 0 or len(time) < 2:
        return out
    t0, t1 = time[intervals], time[np.minimum(intervals + 1, len(time) - 1)]
    for r, w in enumerate(windows):
        sel = (t0 >= w.start) & (t1 <= w.end)
        if sel.any():
            out[r] = np.maximum(out[r], inside[sel].max(axis=0))
    return out


def compute_metrics(
    time: FloatArray,
    line_i_mag: FloatArray,
    bus_v_dq: FloatArray,
    bus_v_ref_dq: FloatArray,
    dg_p: FloatArray,
    dg_p_ref: FloatArray,
    event_times: list[float],
    pickup: float,
    band: float = 0.02,
    peaks: IntersamplePeaks | None = None,
) -> MetricsReport:
    """Compute every metric of a run from its per-unit time series.

    Parameters
    ----------
    time
        Sample times [s], (T,).
    line_i_mag
        Line-current magnitudes [pu], (T, line).
    bus_v_dq, bus_v_ref_dq
        Bus voltages and references [pu], (T, bus, 2).
    dg_p, dg_p_ref
        Generation and its reference [pu], (T, dg).
    event_times
        Start times of the load events [s].
    pickup
        Instantaneous overcurrent pickup [pu].
    band
        Settling band, a fraction of each signal's change [-].
    peaks
        Maxima between samples (:mod:`mgsim.engine.intersample`), or None.
    """
    windows = tuple(event_windows(event_times, float(time[-1])))
    dev_mag, dev_vec = voltage_deviation(bus_v_dq, bus_v_ref_dq)
    v_mag = np.hypot(bus_v_dq[..., 0], bus_v_dq[..., 1])

    line_peaks = [peak(time, line_i_mag, w) for w in windows]
    v_vec = np.array([peak(time, dev_vec, w)[0] for w in windows])
    v_mag_peak = np.array([peak(time, dev_mag, w)[0] for w in windows])
    line_peak = np.array([p[0] for p in line_peaks])
    cont: dict[str, FloatArray | None] = dict.fromkeys(("line", "vec", "mag"))
    if peaks is not None:
        ks = peaks.interval
        cont["line"] = continuous_peaks(time, line_peak, ks, peaks.line_i_mag, windows)
        cont["vec"] = continuous_peaks(time, v_vec, ks, peaks.v_dev_vec, windows)
        cont["mag"] = continuous_peaks(time, v_mag_peak, ks, peaks.v_dev_mag, windows)
    return MetricsReport(
        windows=windows,
        line_peak=line_peak,
        line_peak_time=np.array([p[1] for p in line_peaks]),
        v_dev_mag=v_mag_peak,
        v_dev_vec=v_vec,
        line_overshoot=np.array([overshoot(time, line_i_mag, w) for w in windows]),
        v_overshoot=np.array([overshoot(time, v_mag, w) for w in windows]),
        p_overshoot=np.array([overshoot(time, dg_p, w) for w in windows]),
        line_settling=np.array([settling_time(time, line_i_mag, w, band) for w in windows]),
        v_settling=np.array([settling_time(time, v_mag, w, band) for w in windows]),
        p_settling=np.array([settling_time(time, dg_p, w, band) for w in windows]),
        sharing_error=np.array([sharing_error(time, dg_p, dg_p_ref, w) for w in windows]),
        overcurrent_time=overcurrent_times(time, line_i_mag, pickup),
        pickup=pickup,
        band=band,
        line_peak_continuous=cont["line"],
        v_dev_vec_continuous=cont["vec"],
        v_dev_mag_continuous=cont["mag"],
        continuous_method="not computed (metrics.between_samples)"
        if peaks is None
        else peaks.method,
    )
