"""Continuous-time peaks between control samples, from the exact solution inside a sample.

Inside sample ``[t_k, t_k + T_s)`` the inverter voltage is held and the plant is linear, so
the state at ``t_k + tau`` is an exact affine function of the sampled state: with the held
input ``u_k = D y_k + D_z z_k`` and the augmented generator
``M = [[A_cl, B_u, e], [0, W, 0], [0, 0, 0]]`` of ``[x; u; 1]``::

    x(t_k + tau) = [I 0 0] exp(M tau) [x_k; R u_k; 1]

(``W = 0``, ``R = I`` for the rotating-frame hold; with ``simulation.hold: stationary_frame``
``W`` turns ``u`` backwards at ``omega_n`` and ``R`` is the angle advance of
``hold_compensation``: :func:`mgsim.engine.closed_loop.input_hold`, the same hold the
one-sample maps use; continuous control: ``exp(G~ tau) [X_k; 1]`` of the closed-loop
generator). The interval is
cut into :data:`SUBDIVISIONS` equal parts (``exp(M T_s / S)``, once per system in effect,
and its powers give every sub-point); around each signal's largest sub-point the two
neighbouring parts are cut again into :data:`SUBDIVISIONS`, and the largest value there is
refined by the parabola through it and its two neighbours (error of third order in the
fine sub-step). Constant-power loads: the loads are linearized at the interval's start
(``i_L ~ i_L(v_k) + J (v - v_k)``), the same exact sub-grid then applies; the method string
says so.

Only the intervals that can hold a window's peak are evaluated: for every signal, component
and span between event starts (every window is a union of spans), the intervals next to its
:data:`CANDIDATES` largest sampled values (a peak
between samples lies next to large sampled values because the signals are smooth on the
scale of ``T_s``; tests/test_intersample.py checks this against every interval).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import input_hold, load_terms, outputs, ref_angle
from mgsim.engine.continuous import scaled_generator
from mgsim.physics.expm import expm
from mgsim.series import IntersamplePeaks, MetricSeries

Array = NDArray[np.float64]

SUBDIVISIONS = 32
"""Equal sub-steps per sample interval on which the exact solution is evaluated."""

CANDIDATES = 4
"""Per signal, component and span between events: intervals next to this many largest
samples."""


def _spans(series: MetricSeries, starts: tuple[float, ...]) -> list[slice]:
    """Disjoint sample ranges between event starts (before the first event, then each
    event's window): every metrics window (the whole run, each event's) is a union of them,
    so the largest samples of a window are among the spans' largest."""
    t = series.time
    times = sorted({s for s in starts if 0.0 < s < float(t[-1])})
    edges = [0, *np.searchsorted(t, times).tolist(), len(t)]
    return [slice(a, b) for a, b in itertools.pairwise(edges) if b > a]


def candidate_intervals(series: MetricSeries, starts: tuple[float, ...]) -> NDArray[np.int64]:
    """Sample intervals (by their first sample) that may hold a window's continuous peak:
    for every signal and component, the intervals on either side of its largest samples in
    each span between events, and those on either side of each event start."""
    mag_v = np.hypot(series.bus_v_dq[..., 0], series.bus_v_dq[..., 1])
    mag_r = np.hypot(series.bus_v_ref_dq[..., 0], series.bus_v_ref_dq[..., 1])
    dev = series.bus_v_dq - series.bus_v_ref_dq
    signals = (series.line_i_mag, np.hypot(dev[..., 0], dev[..., 1]), np.abs(mag_v - mag_r))
    last = len(series.time) - 1
    spans = _spans(series, starts)
    edges = np.array([sp.start for sp in spans], dtype=np.intp)  # windows share these samples
    picks: list[NDArray[np.intp]] = [edges - 1, edges]
    for span in spans:
        length = span.stop - span.start
        count = min(CANDIDATES, length)
        for sig in signals:
            if sig.shape[1] == 0:
                continue
            top = np.argpartition(sig[span], length - count, axis=0)[length - count :]
            k = top.ravel() + span.start
            picks += [k - 1, k]
    ks = np.unique(np.concatenate(picks)) if picks else np.zeros(0, dtype=np.intp)
    return ks[(ks >= 0) & (ks < last)].astype(np.int64)


def _generator(model: Model, k: int, X_si: Array) -> tuple[Array, str]:
    """Homogeneous generator of ``[x; u; 1]`` (sampled) or ``[X; 1]`` (continuous) on the
    scaled state over interval ``k``, and the method label."""
    model = model.at(k)  # the network of the interval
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
    hold = input_hold(model)
    if hold is not None:  # held in the stationary frame: u turns backwards in dq
        M[nx : nx + nu, nx : nx + nu] = hold[0]
    sc = np.concatenate([pl.scale, np.full(nu, pl.pu.v_base), [1.0]])
    return M * (sc[None, :] / sc[:, None]), method


def augmented_states(model: Model, ks: NDArray[np.int64], X: Array) -> Array:
    """``[x_k; u_k; 1]`` (sampled) or ``[X_k; 1]`` (continuous), scaled, for the SI states
    ``X`` at samples ``ks`` (one row each)."""
    if model.control == "continuous":
        return np.hstack([X / model.scale, np.ones((len(ks), 1))])
    nx = model.plant.nx
    p, q = model.loads.powers(ks)
    _, u = outputs(model, ks, X, p, q, model.references(ks))
    hold = input_hold(model)
    if hold is not None:  # the held voltage at the sample: the command advanced by R
        u = u @ hold[1].T
    ones = np.ones((len(ks), 1))
    return np.hstack([X[:, :nx] / model.plant.scale, u / model.plant.pu.v_base, ones])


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


def _sub_grid(step: Array, W: Array) -> Array:
    """States ``step^j w`` for ``j = 0 .. SUBDIVISIONS`` of each row ``w`` of ``W``,
    ``(rows, S + 1, N)`` (one stacked product per sub-step)."""
    out = np.empty((len(W), SUBDIVISIONS + 1, W.shape[1]))
    out[:, 0] = W
    for j in range(SUBDIVISIONS):
        out[:, j + 1] = out[:, j] @ step.T
    return out


Signal = Callable[[Array, NDArray[np.intp]], Array]
"""``signal(x, rows)``: per-unit signal values ``(P, points, components)`` of plant states
``x`` [SI] ``(P, points, nx)`` inside the intervals ``rows`` (indices into the group)."""


def _group_maxima(model: Model, G: Array, W: Array, signals: Sequence[Signal]) -> list[Array]:
    """Largest value inside each interval of one system in effect, for every signal.

    ``G`` is the scaled generator, ``W`` the intervals' starting augmented states ``(C, N)``.
    The coarse sub-grid (``exp(G h)^j w``, ``h = T_s / S``) finds each component's largest
    sub-point; a fine sub-grid over the two coarse parts around it (``exp(G 2h / S)^i``) and
    the parabola through the fine maximum and its neighbours refine it.
    """
    S, h, nx = SUBDIVISIONS, model.T_s / SUBDIVISIONS, model.plant.nx
    scale = model.plant.scale
    coarse_w = _sub_grid(expm(G * h), W)
    coarse_x = coarse_w[..., :nx] * scale
    fine_step = expm(G * (2.0 * h / S))
    rows = np.arange(len(W), dtype=np.intp)
    out = []
    for signal in signals:
        coarse = signal(coarse_x, rows)  # (C, S + 1, k)
        peak: Array = coarse.max(axis=1)
        start = np.clip(np.argmax(coarse, axis=1) - 1, 0, S - 2)  # (C, k)
        pairs, which = np.unique(
            np.stack([np.broadcast_to(rows[:, None], start.shape), start], -1).reshape(-1, 2),
            axis=0,
            return_inverse=True,
        )
        fine_w = _sub_grid(fine_step, coarse_w[pairs[:, 0], pairs[:, 1]])
        fine = signal(fine_w[..., :nx] * scale, pairs[:, 0].astype(np.intp))  # (P, S + 1, k)
        comp = np.broadcast_to(np.arange(start.shape[1]), start.shape).ravel()
        picked = fine[which.ravel(), :, comp]  # (C * k, S + 1)
        refined = _refined_max(picked.T).reshape(start.shape)
        out.append(np.maximum(peak, refined))
    return out


def _signals(model: Model, ref: Array) -> tuple[Signal, Signal, Signal]:
    """``|i_l|`` per line, ``|v - v*|`` and ``| |v| - |v*| |`` per bus [pu]; ``ref`` holds
    each interval's references ``(C, bus, 2)`` [pu]."""
    lay, pu = model.plant.layout, model.plant.pu
    sd, sq = lay["v_od"], lay["v_oq"]

    def line(x: Array, rows: NDArray[np.intp]) -> Array:
        del rows
        out: Array = np.hypot(x[..., lay["i_ld"]], x[..., lay["i_lq"]]) / pu.i_base
        return out

    def vec(x: Array, rows: NDArray[np.intp]) -> Array:
        rd, rq = ref[rows, None, :, 0], ref[rows, None, :, 1]
        out: Array = np.hypot(x[..., sd] / pu.v_base - rd, x[..., sq] / pu.v_base - rq)
        return out

    def mag(x: Array, rows: NDArray[np.intp]) -> Array:
        r = np.hypot(ref[rows, None, :, 0], ref[rows, None, :, 1])
        out: Array = np.abs(np.hypot(x[..., sd], x[..., sq]) / pu.v_base - r)
        return out

    return line, vec, mag


def _systems(model: Model, ks: NDArray[np.int64], X: Array) -> dict[bytes, list[int]]:
    """Candidate intervals (positions in ``ks``) grouped by the system in effect."""
    p, q = model.loads.powers(ks)
    ref = model.references(ks)
    groups: dict[bytes, list[int]] = {}
    for r in range(len(ks)):
        key = p[r].tobytes() + q[r].tobytes() + ref[r].tobytes()
        key += repr(model.schedule.network(int(ks[r]))).encode()
        if model.loads.nonlinear:  # linearized at this interval's voltages
            key += X[r].tobytes()
        groups.setdefault(key, []).append(r)
    return groups


def _after_resets(model: Model, ks: NDArray[np.int64], X: Array) -> Array:
    """The states ``X`` at the start of intervals ``ks`` with the resets of those samples
    applied (a trip's line current is zero inside the interval that starts at its sample)."""
    for k, reset in model.schedule.resets:
        rows = np.flatnonzero(ks == k)
        if rows.size:
            X[np.ix_(rows, reset.indices)] = reset.values
    return X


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
    pl = model.plant
    line = np.zeros((len(ks), pl.m))
    vec = np.zeros((len(ks), pl.n))
    mag = np.zeros((len(ks), pl.n))
    method = "exact"
    start = _after_resets(model, ks, np.array(X[ks]))
    W = augmented_states(model, ks, start)
    for members in _systems(model, ks, start).values():
        idx = np.array(members, dtype=np.intp)
        k = int(ks[idx[0]])
        G, method = _generator(model, k, start[idx[0]])
        signals = _signals(model, series.bus_v_ref_dq[ks[idx]])
        line[idx], vec[idx], mag[idx] = _group_maxima(model, G, W[idx], signals)
    label = (
        f"{method}; {SUBDIVISIONS} sub-steps per sample, {SUBDIVISIONS} more around each "
        "maximum, parabolic refinement"
    )
    if input_hold(model) is not None:
        sim = model.scenario.simulation
        label += f"; inverter voltage held in the stationary frame ({sim.hold_compensation})"
    return IntersamplePeaks(ks, line, vec, mag, label)
