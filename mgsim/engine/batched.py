"""The linear path for many models at once: sweep points that share the network structure.

Points whose models have the same state size, sample count, output stride and breakpoints
run as one group. Per group:

* the plant discretization ``(A_d, B_d)`` of each distinct plant + load + reference setting is
  computed once (one augmented matrix exponential) and shared by every point that has it;
  only the control law differs, so each point's closed-loop map is a few small products;
* the fixed points of all maps are one stacked solve;
* each constant segment is advanced for all points together: the first ``block`` stored
  samples by cached powers ``Phi^stride``, then whole blocks of stored samples at once by
  ``Phi^(stride block)`` (one stacked matrix-matrix product per block instead of one
  matrix-vector product per stored sample).

Ramp segments use the single-point Chebyshev path per point; constant-power loads and
continuous control fall back to :func:`mgsim.engine.run.simulate`. The maps are built with the
same operations as :mod:`mgsim.engine.closed_loop`, so they equal the single-point engine's
bit for bit; the blocked propagation agrees with it to round-off (tests/test_sweep_engine.py).
Each point's result depends only on its own model, never on the batch it runs in.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import PlantTerms, plant_terms, ref_angle, sampled_map, to_scaled
from mgsim.engine.linear import scaled_increment
from mgsim.engine.rest_point import refined_fixed_point
from mgsim.engine.run import (
    BOUND_PU,
    SimulationError,
    bound_failure,
    engine_path,
    full_resolution,
    propagate_states,
)
from mgsim.engine.segments import ramp_segment, segments
from mgsim.engine.steady import SteadyStateError
from mgsim.results import Results
from mgsim.threads import blas_limited

Array = NDArray[np.float64]
Outcome = Results | SimulationError | SteadyStateError
T = TypeVar("T")

BLOCK = 32
"""Stored samples advanced per stacked matrix-matrix product."""


def _plant_terms(
    model: Model, p: Array, q: Array, ref: Array, cache: dict[bytes, PlantTerms]
) -> PlantTerms:
    """:func:`mgsim.engine.closed_loop.plant_terms` of the loads ``p, q`` and references
    ``ref``, computed once per distinct plant + load + reference setting."""
    pl = model.plant
    Y, i0 = model.loads.linear_terms(p, q, ref_angle(model, ref))
    sim = model.scenario.simulation  # the hold changes the discretization
    key = (
        b"".join(
            a.tobytes() for a in (pl.net.A, pl.net.B_u, pl.net.B_L, Y, i0, ref, np.array(model.T_s))
        )
        + f"{sim.hold} {sim.hold_compensation}".encode()
    )
    hit = cache.get(key)
    if hit is None:
        hit = cache[key] = plant_terms(model, Y, i0, ref)
    return hit


def shared_scaled_map(model: Model, k: int, cache: dict[bytes, PlantTerms]) -> Array:
    """:func:`mgsim.engine.linear.scaled_map` at sample ``k`` with the references in effect,
    the plant discretization taken from (and stored in) ``cache``."""
    ref = model.references(np.array([k]))[0]
    p, q = model.loads.powers(np.array([k]))
    return to_scaled(model, sampled_map(model, _plant_terms(model, p[0], q[0], ref, cache)))


def fixed_points(
    phis: Array, models: Sequence[Model] | None = None, k: int = 0
) -> tuple[Array, NDArray[np.bool_]]:
    """Scaled fixed points ``X* = Phi X* + c`` of stacked maps ``(B, N+1, N+1)``; ``(X*,
    ok)`` with ``ok`` False (and ``X*`` zero) where ``I - Phi`` is singular. With the points'
    ``models``, each the operating point of its setting at sample ``k`` where it is the map's
    (:func:`mgsim.engine.rest_point.refined_fixed_point`, as a single run has it)."""
    B, N = phis.shape[0], phis.shape[1] - 1
    out = np.zeros((B, N))
    ok = np.ones(B, dtype=bool)
    for b in range(B):  # LAPACK per point: no dependence on the other points
        try:
            out[b] = np.linalg.solve(np.eye(N) - phis[b, :N, :N], phis[b, :N, N])
        except np.linalg.LinAlgError:
            ok[b] = False
            continue
        if models is not None:
            scale = models[b].scale
            out[b] = refined_fixed_point(models[b], k, out[b] * scale) / scale
    return out, ok


def _apply(P: Array, X: Array) -> Array:
    out: Array = np.matmul(P, X[..., None])[..., 0]
    return out


def advance_constant_batch(
    phi: Array, X0: Array, k0: int, k1: int, stored: NDArray[np.int64], block: int | None = None
) -> tuple[Array, Array]:
    """Advance stacked states ``X0`` ``(B, M)`` from ``k0`` to ``k1`` under maps ``(B, M, M)``.

    Returns the states at the stored samples in ``(k0, k1]``, ``(B, r, M)``, and at ``k1``.
    """
    lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
    targets = stored[lo:hi]
    steps = np.diff(np.concatenate([[k0], targets]))
    block = BLOCK if block is None else block
    B, M = X0.shape
    out = np.empty((B, len(targets), M))
    powers: dict[int, Array] = {}

    def power(n: int) -> Array:
        if n not in powers:
            powers[n] = np.ascontiguousarray(np.linalg.matrix_power(phi, n))
        return powers[n]

    X, j = np.ascontiguousarray(X0), 0
    while j < len(targets):
        d = int(steps[j])
        run = int(np.argmax(steps[j:] != d)) if np.any(steps[j:] != d) else len(steps) - j
        m = min(run, block)
        cols = np.empty((B, M, m))
        for c in range(m):
            X = _apply(power(d), X)
            cols[..., c] = X
        out[:, j : j + m] = cols.transpose(0, 2, 1)
        done = m
        while done < run:
            cols = np.matmul(power(d * m), cols)
            take = min(m, run - done)
            out[:, j + done : j + done + take] = cols[..., :take].transpose(0, 2, 1)
            done += take
        X = np.ascontiguousarray(out[:, j + run - 1])
        j += run
    last = int(targets[-1]) if len(targets) else k0
    if last != k1:
        X = _apply(power(k1 - last), X)
    return out, X


Finish = Callable[[Sequence[Model], Array, float], Sequence[T]]
"""Turns the states of points that ran ``(B, K, M)`` (scaled, every sample) and the engine
time per point [s] into one result per point."""


def to_results(models: Sequence[Model], states: Array, seconds: float) -> list[Results]:
    """The default :data:`Finish`: each point's :class:`~mgsim.results.Results`, with its
    metric signals at every sample (:func:`mgsim.engine.run.full_resolution`) and the path
    that ran it, as :func:`mgsim.engine.run.simulate` returns it."""
    return [
        replace(full_resolution(m, states[b] * m.scale, seconds), engine_path=engine_path(m))
        for b, m in enumerate(models)
    ]


def _run_group(
    models: Sequence[Model], bound: float, finish: Finish[T]
) -> list[T | SimulationError | SteadyStateError]:
    t0 = _time.perf_counter()
    m0, B = models[0], len(models)
    stored = np.arange(m0.n_samples + 1, dtype=np.int64)  # metrics at full resolution
    cache: dict[bytes, PlantTerms] = {}
    out = np.empty((B, len(stored), m0.size + 1))
    xs, ok = fixed_points(np.stack([shared_scaled_map(m, 0, cache) for m in models]), models)
    outcome: list[Outcome | None] = [None] * B
    for bad in np.flatnonzero(~ok):
        outcome[bad] = SteadyStateError(
            "the sampled closed loop has no unique fixed point (an eigenvalue at 1)"
        )
    out[:, 0, :-1] = xs  # steady_state's operating point, scaled (as the driver has it)
    out[:, 0, -1] = 1.0
    X, pos = out[:, 0].copy(), 1
    with np.errstate(over="ignore", invalid="ignore"):
        for k0, k1, ramp in segments(m0):
            lo, hi = (int(v) for v in np.searchsorted(stored, [k0 + 1, k1 + 1]))
            if ramp:
                for b, m in enumerate(models):
                    try:
                        rec, X[b] = ramp_segment(m, scaled_increment, X[b], k0, k1, stored)
                    except ValueError as exc:  # the Chebyshev fit did not converge
                        t = k0 * m.T_s
                        msg = f"numerical failure at t = {t:.6g} s: {exc}"
                        outcome[b] = outcome[b] or SimulationError(msg, t, "loads")
                        continue
                    out[b, pos : pos + len(rec)] = rec
            else:
                phis = np.stack([shared_scaled_map(m, k0, cache) for m in models])
                fx, has = fixed_points(phis, models, k0)
                idx = np.flatnonzero(has)
                rec, dX = advance_constant_batch(
                    phis[idx, :-1, :-1], X[idx, :-1] - fx[idx], k0, k1, stored
                )
                X[idx, :-1], X[idx, -1] = dX + fx[idx], 1.0  # before rec (dX may view it)
                rec += fx[idx, None, :]
                if len(idx) == B:  # every point has a fixed point: slices, no gather
                    out[:, pos : pos + hi - lo, :-1] = rec
                    out[:, pos : pos + hi - lo, -1] = 1.0
                else:
                    out[idx, pos : pos + hi - lo, :-1] = rec
                    out[idx, pos : pos + hi - lo, -1] = 1.0
                rest = np.flatnonzero(~has)
                if len(rest):
                    rec, X[rest] = advance_constant_batch(phis[rest], X[rest], k0, k1, stored)
                    out[rest, pos : pos + hi - lo] = rec
            pos += hi - lo
    nx = m0.plant.nx
    for b in range(B):  # point by point: no temporaries the size of the whole batch
        states = out[b, :, :-1]
        with np.errstate(invalid="ignore"):
            fine = np.isfinite(states).all() and float(np.abs(states[:, :nx]).max()) <= bound
        if not fine and outcome[b] is None:
            outcome[b] = bound_failure(models[b], stored, states, bound)
    # engine time as simulate() counts it: steady state and propagation, not the outputs
    seconds = (_time.perf_counter() - t0) / B
    ran = [b for b in range(B) if outcome[b] is None]
    states = out[:, :, :-1] if len(ran) == B else out[ran, :, :-1]  # a view when all ran
    done: list[T | SimulationError | SteadyStateError | None] = list(outcome)  # type: ignore[arg-type]
    for b, res in zip(ran, finish([models[b] for b in ran], states, seconds), strict=True):
        done[b] = res
    return [o for o in done if o is not None]


SUB_BATCH_BYTES = 256 * 2**20
"""States of at most this many bytes are held at once: a group runs in sub-batches."""


def _run_in_sub_batches(
    models: Sequence[Model], bound: float, finish: Finish[T]
) -> list[T | SimulationError | SteadyStateError]:
    """:func:`_run_group` on sub-batches small enough that every sample of every point
    fits in :data:`SUB_BATCH_BYTES` (each point's result does not depend on its batch)."""
    m0 = models[0]
    per_point = (m0.n_samples + 1) * (m0.size + 1) * 8
    size = max(1, SUB_BATCH_BYTES // per_point)
    out: list[T | SimulationError | SteadyStateError] = []
    for a in range(0, len(models), size):
        out.extend(_run_group(models[a : a + size], bound, finish))
    return out


def _single(
    model: Model, bound: float, finish: Finish[T]
) -> T | SimulationError | SteadyStateError:
    try:
        X, seconds = propagate_states(model, bound_pu=bound)
    except (SimulationError, SteadyStateError) as exc:
        return exc
    return finish([model], (X / model.scale)[None], seconds)[0]


@blas_limited  # BLAS threads by problem size (mgsim/threads.py)
def simulate_batch(
    models: Sequence[Model], bound_pu: float = BOUND_PU, finish: Finish[Any] | None = None
) -> list[Any]:
    """Run many models; points with the same structure run together.

    Parameters
    ----------
    models
        From :func:`mgsim.assembly.build_model`, in any mix of structures.
    bound_pu
        Physical bound on every plant state [pu] (as :func:`mgsim.engine.run.simulate`).
    finish
        What each group of points that ran becomes (:data:`Finish`): by default each
        point's :class:`~mgsim.results.Results` (:func:`to_results`). A sweep passes its
        own, which reduces a whole group to metrics at once.

    Returns
    -------
    list
        Per model, in order: what ``finish`` made of it (by default its
        :class:`~mgsim.results.Results`, ``engine_seconds`` being the group's engine time
        divided by its size), or the :class:`SimulationError` / :class:`SteadyStateError`
        that the single-point engine would raise.
    """
    finish = to_results if finish is None else finish
    out: list[Any] = [None] * len(models)
    groups: dict[tuple[object, ...], list[int]] = {}
    for i, m in enumerate(models):
        if m.loads.nonlinear or m.control != "sampled" or m.schedule.changes_network():
            out[i] = _single(m, bound_pu, finish)
            continue
        key = (m.size, m.n_samples, m.stride, tuple(segments(m)))
        groups.setdefault(key, []).append(i)
    for idx in groups.values():
        group = [models[i] for i in idx]
        for i, res in zip(idx, _run_in_sub_batches(group, bound_pu, finish), strict=True):
            out[i] = res
    return [r for r in out if r is not None]
