"""Continuous-time peaks between control samples, from the exact solution inside a sample.

Inside sample ``[t_k, t_k + T_s)`` the inverter voltage is held and the plant is linear, so
the state at ``t_k + tau`` is an exact affine function of the sampled state: with the held
input ``u_k = D y_k + D_z z_k`` and the augmented generator
``M = [[A_cl, B_u, e], [0, 0, 0], [0, 0, 0]]`` of ``[x; u; 1]``::

    x(t_k + tau) = [I 0 0] exp(M tau) [x_k; u_k; 1]

(continuous control: ``exp(G~ tau) [X_k; 1]`` of the closed-loop generator). The interval is
cut into :data:`SUBDIVISIONS` equal parts (``exp(M T_s / S)``, once per system in effect,
and its powers give every sub-point); around each signal's largest sub-point the two
neighbouring parts are cut again into :data:`SUBDIVISIONS`, and the largest value there is
refined by the parabola through it and its two neighbours (error of third order in the
fine sub-step). Constant-power loads: the loads are linearized at the interval's start
(``i_L ~ i_L(v_k) + J (v - v_k)``), the same exact sub-grid then applies; the method string
says so.

Only the intervals that can hold a window's peak are evaluated: for every signal, window and
component, the intervals next to its :data:`CANDIDATES` largest sampled values (a peak
between samples lies next to large sampled values because the signals are smooth on the
scale of ``T_s``; tests/test_intersample.py checks this against every interval).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import control_output, load_terms, measure, ref_angle
from mgsim.engine.continuous import scaled_generator
from mgsim.model.layout import StateLayout
from mgsim.physics.per_unit import PerUnit
from mgsim.series import IntersamplePeaks, MetricSeries

Array = NDArray[np.float64]

SUBDIVISIONS = 32
"""Equal sub-steps per sample interval on which the exact solution is evaluated."""

CANDIDATES = 4
"""Per signal, window and component: intervals next to this many largest samples."""


def _windows(series: MetricSeries, starts: tuple[float, ...]) -> list[NDArray[np.bool_]]:
    t = series.time
    end = float(t[-1])
    times = sorted({s for s in starts if s < end})
    edges = [(0.0, end)] + [
        (a, times[i + 1] if i + 1 < len(times) else end) for i, a in enumerate(times)
    ]
    return [(t >= a) & (t <= b) for a, b in edges]


def candidate_intervals(series: MetricSeries, starts: tuple[float, ...]) -> NDArray[np.int64]:
    """Sample intervals (by their first sample) that may hold a window's continuous peak."""
    mag_v = np.hypot(series.bus_v_dq[..., 0], series.bus_v_dq[..., 1])
    mag_r = np.hypot(series.bus_v_ref_dq[..., 0], series.bus_v_ref_dq[..., 1])
    dev = series.bus_v_dq - series.bus_v_ref_dq
    signals = (series.line_i_mag, np.hypot(dev[..., 0], dev[..., 1]), np.abs(mag_v - mag_r))
    last = len(series.time) - 1
    picks: set[int] = set()
    for mask in _windows(series, starts):
        idx = np.flatnonzero(mask)
        for sig in signals:
            if sig.shape[1] == 0:
                continue
            count = min(CANDIDATES, len(idx))
            top = np.argpartition(sig[idx], len(idx) - count, axis=0)[len(idx) - count :]
            for k in idx[top.ravel()]:
                picks.update(j for j in (int(k) - 1, int(k)) if 0 <= j < last)
    return np.array(sorted(picks), dtype=np.int64)


def _generator(model: Model, k: int, X_si: Array) -> tuple[Array, str]:
    """Homogeneous generator of ``[x; u; 1]`` (sampled) or ``[X; 1]`` (continuous) on the
    scaled state over interval ``k``, and the method label."""
    ref = model.references(np.array([k]))[0]
    p, q = model.loads.powers(np.array([k]))
    if model.control == "continuous":
        return scaled_generator(model, float(k), ref), "exact"
    pl, n = model.plant, model.plant.n
    if model.loads.nonlinear:
        v = X_si[pl.layout.span("v_od", "v_oq")]
        Y = model.loads.jacobian(v, p[0], q[0])
        i0 = model.loads.current(v, p[0], q[0], ref_angle(model, ref)) - Y @ v
        method = "exact with the constant-power loads linearized over each interval"
    else:
        Y, i0 = model.loads.linear_terms(p[0], q[0], ref_angle(model, ref))
        method = "exact"
    A_cl, e, _, _ = load_terms(model, Y, i0, ref)
    nx, nu = pl.nx, 2 * n
    M = np.zeros((nx + nu + 1, nx + nu + 1))
    M[:nx, :nx], M[:nx, nx : nx + nu], M[:nx, -1] = A_cl, pl.net.B_u, e
    sc = np.concatenate([pl.scale, np.full(nu, pl.pu.v_base), [1.0]])
    return M * (sc[None, :] / sc[:, None]), method


def augmented_states(model: Model, ks: NDArray[np.int64], X: Array) -> Array:
    """``[x_k; u_k; 1]`` (sampled) or ``[X_k; 1]`` (continuous), scaled, for the SI states
    ``X`` at samples ``ks`` (one row each)."""
    if model.control == "continuous":
        return np.hstack([X / model.scale, np.ones((len(ks), 1))])
    nx = model.plant.nx
    p, q = model.loads.powers(ks)
    y = measure(model, X[:, :nx], p, q, model.references(ks))
    u = control_output(model, y, X[:, nx:])
    ones = np.ones((len(ks), 1))
    return np.hstack([X[:, :nx] / model.plant.scale, u / model.plant.pu.v_base, ones])


class _Interval:
    """The exact solution inside one sample interval, evaluated on sub-grids.

    ``cache`` holds, per system in effect, the generator and its sub-step exponentials
    (shared by all intervals of a constant segment).
    """

    def __init__(
        self, model: Model, k: int, X_si: Array, w0: Array, cache: dict[bytes, Any]
    ) -> None:
        self.model = model
        self.cache = cache
        ks = np.array([k])
        p, q = model.loads.powers(ks)
        ref = model.references(ks)[0]
        key = p.tobytes() + q.tobytes() + ref.tobytes()
        if model.loads.nonlinear:  # linearized at this interval's voltages
            key += X_si.tobytes()
        if key not in cache:
            cache[key] = _generator(model, k, X_si)
        self.key = key
        self.G, self.method = cache[key]
        self.w0 = w0

    def _step(self, h: float) -> Array:
        """``exp(G h)``, cached per system in effect and ``h``."""
        key = self.key + np.float64(h).tobytes()
        step = self.cache.get(key)
        if step is None:
            step = self.cache[key] = scipy.linalg.expm(self.G * h)
        out: Array = step
        return out

    def augmented(self, w: Array, h: float) -> Array:
        """Augmented scaled states at ``SUBDIVISIONS + 1`` points ``h`` apart from ``w``."""
        step = self._step(h)
        out = np.empty((SUBDIVISIONS + 1, len(w)))
        out[0] = w
        for j in range(SUBDIVISIONS):
            out[j + 1] = step @ out[j]
        return out

    def plant(self, w: Array) -> Array:
        """Plant states [SI] of augmented scaled states ``w`` (points, N)."""
        nx = self.model.plant.nx
        out: Array = w[:, :nx] * self.model.plant.scale
        return out

    def maxima(self, signals: Sequence[Callable[[Array], Array]]) -> list[Array]:
        """Largest value of each column of each ``signal(states)`` inside the interval: the
        coarse sub-grid, then a fine sub-grid around each column's coarse maximum, then
        the parabola through the fine maximum and its neighbours."""
        h = self.model.T_s / SUBDIVISIONS
        coarse_w = self.augmented(self.w0, h)
        coarse_x = self.plant(coarse_w)
        fine: dict[int, Array] = {}
        out = []
        for signal in signals:
            coarse = signal(coarse_x)
            best = np.argmax(coarse, axis=0)
            peak: Array = coarse.max(axis=0)
            for j in np.unique(best):
                cols = np.flatnonzero(best == j)
                if int(j) not in fine:
                    start = max(int(j) - 1, 0)
                    span = min(int(j) + 1, SUBDIVISIONS) - start
                    w = self.augmented(coarse_w[start], span * h / SUBDIVISIONS)
                    fine[int(j)] = self.plant(w)
                refined = _refined_max(signal(fine[int(j)])[:, cols])
                peak[cols] = np.maximum(peak[cols], refined)
            out.append(peak)
        return out


def _refined_max(f: Array) -> Array:
    """Largest value of each column of ``f`` (sub-grid points, k), refined by the parabola
    through the largest sample and its neighbours."""
    j = np.argmax(f, axis=0)
    cols = np.arange(f.shape[1])
    best = f[j, cols]
    inner = (j > 0) & (j < len(f) - 1)
    jm, jp = np.clip(j - 1, 0, len(f) - 1), np.clip(j + 1, 0, len(f) - 1)
    a, b, c = f[jm, cols], best, f[jp, cols]
    curv = a - 2.0 * b + c
    ok = inner & (curv < 0)
    safe = np.where(ok, curv, -1.0)
    out: Array = np.where(ok, b - (c - a) ** 2 / (8.0 * safe), best)
    return out


def _interval_maxima(
    inside: _Interval, ref: Array, lay: StateLayout, pu: PerUnit
) -> tuple[Array, Array, Array]:
    """Largest ``|i_l|`` per line and ``|v - v*|``, ``| |v| - |v*| |`` per bus inside one
    interval [pu]; ``ref`` is the references in effect ``(bus, 2)`` [pu]."""
    rd, rq = ref[:, 0], ref[:, 1]

    def volts(x: Array) -> tuple[Array, Array]:
        return x[:, lay["v_od"]] / pu.v_base, x[:, lay["v_oq"]] / pu.v_base

    def line(x: Array) -> Array:
        out: Array = np.hypot(x[:, lay["i_ld"]], x[:, lay["i_lq"]]) / pu.i_base
        return out

    def vec(x: Array) -> Array:
        vd, vq = volts(x)
        out: Array = np.hypot(vd - rd, vq - rq)
        return out

    def mag(x: Array) -> Array:
        out: Array = np.abs(np.hypot(*volts(x)) - np.hypot(rd, rq))
        return out

    a, b, c = inside.maxima((line, vec, mag))
    return a, b, c


def intersample_peaks(model: Model, X: Array, series: MetricSeries) -> IntersamplePeaks:
    """Continuous-time maxima inside the candidate intervals of a run.

    Parameters
    ----------
    model
        The model that ran.
    X
        SI closed-loop states at every sample, ``(N + 1, size)``.
    series
        The run's metric signals at every sample.
    """
    ks = candidate_intervals(series, model.schedule.event_starts)
    pl, lay, pu = model.plant, model.plant.layout, model.plant.pu
    cache: dict[bytes, Any] = {}
    m, n = pl.m, pl.n
    line = np.zeros((len(ks), m))
    vec = np.zeros((len(ks), n))
    mag = np.zeros((len(ks), n))
    method = "exact"
    W = augmented_states(model, ks, X[ks])
    for r, k in enumerate(ks):
        inside = _Interval(model, int(k), X[k], W[r], cache)
        method = inside.method
        line[r], vec[r], mag[r] = _interval_maxima(inside, series.bus_v_ref_dq[k], lay, pu)
    label = (
        f"{method}; {SUBDIVISIONS} sub-steps per sample, {SUBDIVISIONS} more around each "
        "maximum, parabolic refinement"
    )
    return IntersamplePeaks(ks, line, vec, mag, label)
