"""Sweep points reduced while they run: headline metrics at full resolution, from the chunks
of samples the sweep's engine streams (:mod:`mgsim.sweep.engine`).

:class:`HeadlineSink` keeps, per point, running maxima over the headline window (squared
line-current magnitude, squared ``|v - v*|``, and ``| |v| - |v*| |``) and the first sample at
which a line reaches the overcurrent pickup. Every metric is a maximum or a first crossing,
so reducing chunk by chunk gives exactly what the whole run gives, and no array the size of
the run is held. Each metric follows the definition of
:meth:`mgsim.metrics.MetricsReport.headline`, so a sweep point's metrics equal what
``mgsim run`` reports for that scenario to round-off (the engine associates the products
differently, and magnitudes are compared squared; tests/test_sweep_reduce.py).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.divergence import WINDOWS, end_growth
from mgsim.engine.run import assemble_results
from mgsim.metrics import event_windows, window_slice
from mgsim.physics.power import active_power
from mgsim.sweep.engine import SweepRun
from mgsim.sweep.records import SERIES, PointResult

Array = NDArray[np.float64]


def _headline_window(model: Model) -> tuple[int, int]:
    """The samples ``[lo, hi)`` of the headline window: the first event's, or the run."""
    time = np.arange(model.n_samples + 1, dtype=np.float64) * model.T_s
    windows = event_windows(list(model.schedule.event_starts), float(time[-1]))
    w = window_slice(time, windows[1] if len(windows) > 1 else windows[0])
    return w.start, w.stop


def _unit_factor(model: Model, name: str, base: float) -> float:
    """The per-unit factor of a plant block (1 for currents and voltages, whose state base
    is the current or voltage base)."""
    factor = model.scale[model.plant.layout[name]] / base
    if not np.all(factor == factor[0]):
        raise ValueError(f"block {name} has states of different bases")
    return float(factor[0]) if len(factor) else 1.0


def _squared_sum(a: Array, b: Array, da: Array | None = None, db: Array | None = None) -> Array:
    """``(a - da)^2 + (b - db)^2`` (offsets broadcast over samples, or none)."""
    if da is None or db is None:
        out: Array = a * a
        out += b * b
        return out
    out = a - da[..., None]
    out *= out
    t = b - db[..., None]
    t *= t
    out += t
    return out


class HeadlineSink:
    """A :class:`~mgsim.sweep.engine.Sink` that reduces a group's points to the sweep's
    headline metrics (see the module docstring).

    Parameters
    ----------
    models
        The group's points (one sample grid, event set and state layout).
    """

    def __init__(self, models: Sequence[Model]) -> None:
        m0, B = models[0], len(models)
        pu, lay = m0.plant.pu, m0.plant.layout
        self.models = models
        self.window = _headline_window(m0)
        self.blocks = {name: lay[name] for name in ("i_ld", "i_lq", "v_od", "v_oq")}
        self.i_unit = _unit_factor(m0, "i_ld", pu.i_base)
        self.v_unit = _unit_factor(m0, "v_od", pu.v_base)
        self.pickup_sq = np.array([m.scenario.metrics.overcurrent_pickup**2 for m in models])
        self.apply_k = [m.apply_k for m in models]
        n = m0.plant.n
        # per point, the references of each update [pu]: (updates, 2, bus)
        self.refs = [
            (m.references(m.apply_k) / pu.v_base).reshape(-1, 2, n) / self.v_unit for m in models
        ]
        self.i_sq = np.zeros(B)
        self.vec_sq = np.zeros(B)
        self.mag = np.zeros(B)
        self.trip = np.full(B, -1, dtype=np.int64)

    def consume(self, points: NDArray[np.intp], k: int, y: Array) -> None:
        """Fold the plant states ``y`` ``(len(points), nx, c)`` of samples ``k ..`` in."""
        b = self.blocks
        i_sq = _squared_sum(y[:, b["i_ld"]], y[:, b["i_lq"]])  # (points, line, c)
        self._trips(points, k, i_sq)
        lo, hi = max(self.window[0] - k, 0), min(self.window[1] - k, y.shape[2])
        if hi <= lo:
            return
        if i_sq.shape[1]:
            top = i_sq[:, :, lo:hi].max(axis=(1, 2))
            self.i_sq[points] = np.maximum(self.i_sq[points], top)
        d, q = y[:, b["v_od"], lo:hi], y[:, b["v_oq"], lo:hi]
        for j, p in enumerate(points):
            self._voltages(int(p), k + lo, d[j], q[j])

    def _trips(self, points: NDArray[np.intp], k: int, i_sq: Array) -> None:
        """The first sample at which any line reaches the pickup, for points without one."""
        open_ = self.trip[points] < 0
        if not open_.any() or not i_sq.shape[1]:
            return
        hit = (i_sq.max(axis=1) >= self.pickup_sq[points][:, None] / self.i_unit**2) & open_[
            :, None
        ]
        first = np.argmax(hit, axis=1)
        found = hit.any(axis=1)
        self.trip[points[found]] = k + first[found]

    def _voltages(self, p: int, k: int, d: Array, q: Array) -> None:
        """Fold one point's bus voltages ``(bus, c)`` of samples ``k ..`` in the window."""
        if not d.shape[0]:
            return
        idx = np.searchsorted(self.apply_k[p], k + np.arange(d.shape[1]), side="right") - 1
        idx = np.maximum(idx, 0)
        cuts = [0, *(np.flatnonzero(np.diff(idx)) + 1).tolist(), d.shape[1]]
        for a, e in itertools.pairwise(cuts):
            ref = self.refs[p][idx[a]]
            dd, qq = d[:, a:e], q[:, a:e]
            self.vec_sq[p] = max(self.vec_sq[p], float(_squared_sum(dd, qq, ref[0], ref[1]).max()))
            v_sq = _squared_sum(dd, qq)
            r = np.hypot(ref[0], ref[1])
            top, bottom = np.sqrt(v_sq.max(axis=1)), np.sqrt(v_sq.min(axis=1))
            self.mag[p] = max(self.mag[p], float(np.maximum(top - r, r - bottom).max()))

    def results(self) -> list[dict[str, float]]:
        """Per point: ``peak_line_current_pu``, ``peak_voltage_deviation_pu``,
        ``peak_voltage_magnitude_deviation_pu`` and ``first_trip_s`` (``max_sharing_error_pu``
        needs the final state: :func:`sharing_error`)."""
        T_s = self.models[0].T_s
        return [
            {
                "peak_line_current_pu": float(np.sqrt(self.i_sq[p])) * self.i_unit,
                "peak_voltage_deviation_pu": float(np.sqrt(self.vec_sq[p])) * self.v_unit,
                "peak_voltage_magnitude_deviation_pu": float(self.mag[p]) * self.v_unit,
                "first_trip_s": float(self.trip[p]) * T_s if self.trip[p] >= 0 else float("nan"),
            }
            for p in range(len(self.models))
        ]


def sharing_error(model: Model, final: Array) -> float:
    """The largest ``|P_G - P_G*|`` at the last sample [pu], from its scaled state, the
    powers formed as :func:`mgsim.series.metric_series` forms them (SI, then pu)."""
    pu, lay = model.plant.pu, model.plant.layout

    def si(name: str, base: float) -> Array:
        out: Array = ((final[lay[name]] * model.scale[lay[name]]) / base) * base
        return out

    vd, vq = si("v_od", pu.v_base), si("v_oq", pu.v_base)
    p = active_power(vd, vq, si("i_ad", pu.i_base), si("i_aq", pu.i_base)) / pu.s_base
    ref_index = model.reference_index(np.array([model.n_samples]))[0]
    err = np.abs(p - model.updates[ref_index].P_ref)
    return float(err.max()) if err.size else 0.0


def diverging(model: Model, samples: NDArray[np.int64], rows: Array) -> float:
    """1.0 when the last stretch of the whole states ``rows`` (scaled) at ``samples`` still
    grows (:func:`mgsim.divergence.end_growth`, as ``mgsim run`` judges its stored samples),
    0.0 when not, nan with too few samples to judge."""
    if len(samples) < 2 * WINDOWS + 1:
        return float("nan")
    nx = model.plant.nx
    x = rows[:, :nx] * model.scale[:nx] / model.plant.scale  # SI, then per unit
    return 0.0 if end_growth(model, samples, x) is None else 1.0


def point_result(model: Model, run: SweepRun, stride: int | None) -> PointResult:
    """A sweep point from its run: the sink's metrics, the sharing error, whether it still
    grows at the end, and the series at ``stride`` [control samples] (none if None)."""
    metrics = {**run.reduced, "max_sharing_error_pu": sharing_error(model, run.final)}
    metrics["diverging"] = float("nan")
    errors = [float(getattr(u, "consensus_error", 0.0)) for u in model.updates]
    metrics["max_consensus_error"] = max(errors, default=0.0)
    series: dict[str, Array] = {}
    if stride is not None:
        rows = np.arange(0, model.n_samples + 1, stride, dtype=np.int64)
        metrics["diverging"] = diverging(model, rows, run.rows)
        res = assemble_results(model, rows, run.rows * model.scale, run.engine_seconds)
        series = {name: np.ascontiguousarray(get(res)) for name, (get, _) in SERIES.items()}
    return PointResult(0, True, metrics=metrics, series=series, engine_seconds=run.engine_seconds)
