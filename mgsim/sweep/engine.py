"""The sweep's engine: points that share a structure advance together, streaming the plant
states of every control sample to a reducer and keeping whole states at the series' samples.

Per group of points (same state size, sample count and segments), as
:func:`mgsim.engine.batched.simulate_batch` groups them: the maps come from the shared plant
discretizations (:func:`mgsim.engine.batched.shared_scaled_map`), the fixed points from one
stacked solve, and each constant segment advances by
:func:`mgsim.engine.projected.advance_projected`, whose chunks of samples go straight to a
:class:`Sink` (the sweep's reduces them to metrics, :mod:`mgsim.sweep.reduce`). Ramps, maps
without a fixed point, constant-power loads and continuous control take the per-sample paths
(whole states), whose plant states are streamed the same way.

Every plant state of every sample passes the bound check, as on the per-sample path; a point
that fails it (or whose states at block starts are not finite) reruns on the per-sample path,
which names the sample and state exactly as ``mgsim run`` does.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.batched import (
    advance_constant_batch,
    fixed_points,
    shared_scaled_map,
    simulate_batch,
)
from mgsim.engine.closed_loop import PlantTerms
from mgsim.engine.linear import scaled_increment
from mgsim.engine.projected import BLOCK, CHUNK_BLOCKS, Projection, advance_projected
from mgsim.engine.run import BOUND_PU, SimulationError, propagate_states
from mgsim.engine.segments import ramp_segment, segments
from mgsim.engine.steady import SteadyStateError
from mgsim.threads import blas_limited

Array = NDArray[np.float64]


class Sink(Protocol):
    """Receives the plant states of every sample of a group's points, in sample order."""

    def consume(self, points: NDArray[np.intp], k: int, y: Array) -> None:
        """Plant states ``y`` ``(len(points), nx, c)`` (scaled, per unit) of samples
        ``k .. k + c - 1`` of the group's points ``points`` (a reused buffer)."""

    def results(self) -> list[Any]:
        """What the sink made of each point of the group, in order."""


SinkFactory = Callable[[Sequence[Model]], Sink]
"""Makes the sink of a group of points."""


@dataclass(frozen=True)
class SweepRun:
    """One point's run, scaled states (per unit of each state's base).

    Attributes
    ----------
    reduced
        What the sink made of the point's samples.
    rows
        Whole states at the projection's rows ``(R, size)``.
    final
        Whole state at the last sample ``(size,)``.
    engine_seconds
        The point's share of its group's engine time (steady state, propagation and the
        sink's work) [s].
    """

    reduced: Any
    rows: Array
    final: Array
    engine_seconds: float


Outcome = SweepRun | SimulationError | SteadyStateError


def projection(model: Model, stride: int | None) -> Projection:
    """Stream the plant states at every sample (the metrics read some, the bound check all
    of them) and keep whole states every ``stride`` samples (none if None)."""
    columns = np.arange(model.plant.nx, dtype=np.intp)
    rows = np.arange(0, model.n_samples + 1, stride or model.n_samples + 1, dtype=np.int64)
    return Projection(columns, rows if stride else rows[:0])


def stream_states(sink: Sink, points: NDArray[np.intp], k0: int, states: Array, nx: int) -> Array:
    """Stream the first ``nx`` columns of whole ``states`` ``(b, c, M)`` of samples
    ``k0 ..`` to ``sink`` in chunks; return each point's largest ``|plant state|`` (inf where
    not finite)."""
    reach = np.zeros(len(points))
    step = BLOCK * CHUNK_BLOCKS
    for a in range(0, states.shape[1], step):
        y = np.ascontiguousarray(states[:, a : a + step, :nx].transpose(0, 2, 1))
        reach = np.maximum(reach, _peak(y))
        sink.consume(points, k0 + a, y)
    return reach


def _peak(y: Array) -> Array:
    """Per point, ``max |y|`` over states and samples; inf where any is not finite."""
    with np.errstate(invalid="ignore"):
        top = np.maximum(y.max(axis=(1, 2)), -y.min(axis=(1, 2)))
    out: Array = np.where(np.isfinite(top), top, np.inf)
    return out


def _single(model: Model, proj: Projection, bound: float, sinks: SinkFactory) -> Outcome:
    """The per-sample path of :func:`mgsim.engine.run.simulate` (every state checked)."""
    try:
        X, seconds = propagate_states(model, bound_pu=bound)
    except (SimulationError, SteadyStateError) as exc:
        return exc
    t0 = _time.perf_counter()
    Xs = X / model.scale
    sink = sinks([model])
    stream_states(sink, np.arange(1), 0, Xs[None], model.plant.nx)
    seconds += _time.perf_counter() - t0
    return SweepRun(sink.results()[0], Xs[proj.rows], Xs[-1].copy(), seconds)


class _Group:
    """One group's run: its sink, kept rows, current states and bound check."""

    def __init__(self, models: Sequence[Model], proj: Projection, sink: Sink) -> None:
        m0, B = models[0], len(models)
        self.models, self.proj, self.sink = models, proj, sink
        self.nx = m0.plant.nx
        self.rows = np.empty((B, len(proj.rows), m0.size))
        self.X = np.empty((B, m0.size + 1))
        self.reach = np.zeros(B)  # largest |plant state| so far [pu]; inf if not finite
        self.failed: dict[int, Outcome] = {}

    def keep(self, idx: NDArray[np.intp], k0: int, states: Array) -> None:
        """Stream whole ``states`` ``(b, c, M)`` of samples ``k0 + 1 ..``; keep their rows."""
        k1 = k0 + states.shape[1]
        sel = (self.proj.rows > k0) & (self.proj.rows <= k1)
        if sel.any():
            self.rows[idx[:, None], np.flatnonzero(sel)] = states[:, self.proj.rows[sel] - k0 - 1]
        reach = stream_states(self.sink, idx, k0 + 1, states, self.nx)
        self.reach[idx] = np.maximum(self.reach[idx], reach)

    def ramp(self, k0: int, k1: int) -> None:
        stored = np.arange(k0 + 1, k1 + 1, dtype=np.int64)
        for b, m in enumerate(self.models):
            try:
                rec, self.X[b] = ramp_segment(m, scaled_increment, self.X[b], k0, k1, stored)
            except ValueError as exc:  # the Chebyshev fit did not converge
                t = k0 * m.T_s
                msg = f"numerical failure at t = {t:.6g} s: {exc}"
                self.failed.setdefault(b, SimulationError(msg, t, "loads"))
                continue
            self.keep(np.array([b]), k0, rec[None, :, :-1])

    def constant(self, k0: int, k1: int, cache: dict[bytes, PlantTerms]) -> None:
        phis = np.stack([shared_scaled_map(m, k0, cache) for m in self.models])
        fx, has = fixed_points(phis, self.models, k0)
        idx = np.flatnonzero(has)
        reach = np.zeros(len(idx))

        def emit(k: int, y: Array) -> None:
            nonlocal reach
            reach = np.maximum(reach, _peak(y))
            self.sink.consume(idx, k, y)

        offset = fx[idx][:, self.proj.columns]
        e0 = self.X[idx, :-1] - fx[idx]
        proj = self.proj
        rows, e1, finite = advance_projected(phis[idx, :-1, :-1], e0, k0, k1, proj, offset, emit)
        self.X[idx, :-1] = e1 + fx[idx]
        sel = np.flatnonzero((proj.rows > k0) & (proj.rows <= k1))
        if len(sel):
            self.rows[idx[:, None], sel] = rows + fx[idx, None, :]
        self.reach[idx] = np.maximum(self.reach[idx], np.where(finite, reach, np.inf))
        rest = np.flatnonzero(~has)
        if len(rest):
            every = np.arange(k0 + 1, k1 + 1, dtype=np.int64)
            rec, self.X[rest] = advance_constant_batch(phis[rest], self.X[rest], k0, k1, every)
            self.keep(rest, k0, rec[..., :-1])


def _run_group(
    models: Sequence[Model], proj: Projection, bound: float, sinks: SinkFactory
) -> list[Outcome]:
    t0 = _time.perf_counter()
    g = _Group(models, proj, sinks(models))
    cache: dict[bytes, PlantTerms] = {}
    xs, ok = fixed_points(np.stack([shared_scaled_map(m, 0, cache) for m in models]), models)
    for bad in np.flatnonzero(~ok):
        g.failed[int(bad)] = SteadyStateError(
            "the sampled closed loop has no unique fixed point (an eigenvalue at 1)"
        )
    g.X[:, :-1], g.X[:, -1] = xs, 1.0  # steady_state's operating point, scaled
    g.keep(np.arange(len(models)), -1, g.X[:, None, :-1])
    with np.errstate(over="ignore", invalid="ignore"):
        for k0, k1, ramp in segments(models[0]):
            if ramp:
                g.ramp(k0, k1)
            else:
                g.constant(k0, k1, cache)
    reduced = g.sink.results()
    seconds = (_time.perf_counter() - t0) / len(models)
    out: list[Outcome] = []
    for b, m in enumerate(models):
        if b in g.failed:
            out.append(g.failed[b])
        elif not g.reach[b] <= bound:  # the per-sample path finds and names the failure
            out.append(_single(m, proj, bound, sinks))
        else:
            out.append(SweepRun(reduced[b], g.rows[b], g.X[b, :-1].copy(), seconds))
    return out


PROJECTED_MAX_STATES = 200
"""Larger closed loops run on the batched dense path (:func:`mgsim.engine.batched.
simulate_batch`): the powers ``Phi^1 .. Phi^m`` of the projected path would cost more than
the products they save."""
SUB_BATCH_BYTES = 128 * 2**20
"""Powers and kept rows of at most this many bytes are held at once per group."""


def _sub_batch(model: Model, proj: Projection) -> int:
    """Points per sub-batch of a group, by the bytes each one holds."""
    per_point = 8 * (
        (BLOCK * CHUNK_BLOCKS) * len(proj.columns) * 3
        + (len(proj.rows) + 2) * model.size
        + (BLOCK + 2) * model.size**2
    )
    return max(1, SUB_BATCH_BYTES // per_point)


def _dense(
    models: Sequence[Model], proj: Projection, bound: float, sinks: SinkFactory
) -> list[Outcome]:
    def finish(ms: Sequence[Model], states: Array, seconds: float) -> list[SweepRun]:
        t0 = _time.perf_counter()
        sink = sinks(ms)
        stream_states(sink, np.arange(len(ms)), 0, states, ms[0].plant.nx)
        seconds += (_time.perf_counter() - t0) / len(ms)
        rows, final = states[:, proj.rows], states[:, -1]
        return [
            SweepRun(r, rows[b], final[b].copy(), seconds) for b, r in enumerate(sink.results())
        ]

    out: list[Outcome] = simulate_batch(models, bound, finish)
    return out


@blas_limited  # BLAS threads by problem size (mgsim/threads.py)
def run_points(
    models: Sequence[Model],
    stride: int | None,
    sinks: SinkFactory,
    bound_pu: float = BOUND_PU,
) -> list[Outcome]:
    """Run sweep points: per model, in order, its :class:`SweepRun` (what the sink of its
    group made of it; whole states every ``stride`` samples, none if None) or the error the
    single-point engine would raise."""
    out: list[Outcome | None] = [None] * len(models)
    groups: dict[tuple[object, ...], list[int]] = {}
    for i, m in enumerate(models):
        if (
            m.loads.nonlinear
            or m.plant.gensets is not None
            or m.switching
            or m.limits is not None
            or m.control != "sampled"
            or m.plant.sparse
            or m.schedule.changes_network()
        ):
            out[i] = _single(m, projection(m, stride), bound_pu, sinks)
            continue
        key = (m.size, m.n_samples, tuple(segments(m)))
        groups.setdefault(key, []).append(i)
    for idx in groups.values():
        proj = projection(models[idx[0]], stride)
        size = _sub_batch(models[idx[0]], proj)
        for a in range(0, len(idx), size):
            part = [models[i] for i in idx[a : a + size]]
            run = _dense if part[0].size > PROJECTED_MAX_STATES else _run_group
            for i, res in zip(idx[a : a + size], run(part, proj, bound_pu, sinks), strict=True):
                out[i] = res
    return [r for r in out if r is not None]
