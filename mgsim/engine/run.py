"""``simulate``: initial steady state, then the linear or the general path, then outputs."""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.control import MeasurementIndex
from mgsim.engine.closed_loop import outputs
from mgsim.engine.continuous import continuous_scaled_increment
from mgsim.engine.intersample import intersample_peaks
from mgsim.engine.limited import LimitedStartError
from mgsim.engine.linear import scaled_increment
from mgsim.engine.nonlinear import ConvergenceError
from mgsim.engine.periodic import PeriodicStartError, periodic_start
from mgsim.engine.segments import CHUNK_SAMPLES, Check, Sink, run_segments
from mgsim.engine.steady import steady_state
from mgsim.engine.switching import averaged_start
from mgsim.engine.switching_outputs import switching_report
from mgsim.results import Results, discarded_energy
from mgsim.series import MetricSeries, metric_series
from mgsim.threads import blas_limited

Array = NDArray[np.float64]

BOUND_PU = 1e3
"""A plant state beyond this many per unit is a numerical failure, not physics."""


class SimulationError(ArithmeticError):
    """The run failed numerically; ``time`` [s] and ``component`` say where."""

    def __init__(self, message: str, time: float, component: str) -> None:
        super().__init__(message)
        self.time = time
        self.component = component


def stored_samples(model: Model) -> NDArray[np.int64]:
    """Samples kept in the results: ``0, stride, 2 stride, ...`` and the last one."""
    k: NDArray[np.int64] = np.arange(0, model.n_samples + 1, model.stride, dtype=np.int64)
    if k[-1] != model.n_samples:
        k = np.append(k, np.int64(model.n_samples))
    return k


def bound_failure(
    model: Model, samples: NDArray[np.int64], Xs: Array, bound: float
) -> SimulationError | None:
    """The bound check of states ``Xs`` stored at ``samples``: the error for the first bad
    sample (then its first bad state), non-finite or a plant state beyond ``bound`` pu; None
    if all are fine."""
    nx = model.plant.nx
    largest = float(np.max(np.abs(Xs[:, :nx]), initial=0.0))  # NaN if any is
    if largest <= bound and np.isfinite(Xs[:, nx:]).all():  # the common case: two passes
        return None
    bad_finite = ~np.isfinite(Xs)
    bad = bad_finite.copy()
    bad[:, :nx] |= np.abs(np.where(bad_finite[:, :nx], 0.0, Xs[:, :nx])) > bound
    if not bad.any():
        return None
    row = int(np.argmax(bad.any(axis=1)))
    col = int(np.argmax(bad[row]))
    t = float(samples[row] * model.T_s)
    name = model.layout.describe(col)
    value = Xs[row, col]
    what = "is not finite" if not np.isfinite(value) else f"= {value:.3g} pu exceeds {bound:g} pu"
    return SimulationError(f"numerical failure at t = {t:.6g} s: {name} {what}", t, name)


def _checker(
    model: Model,
    stored: NDArray[np.int64],
    bound: float,
    progress: Callable[[float], None] | None = None,
) -> Check:
    def check(a: int, b: int, Xs: Array) -> None:
        if b <= a:
            return
        if progress is not None:
            progress(float(stored[b - 1]) / max(model.n_samples, 1))
        failure = bound_failure(model, stored[a:b], Xs, bound)
        if failure is not None:
            raise failure

    return check


OUTPUT_ROWS = 256
"""Stored samples whose outputs are computed by one matrix product: a fixed block, so a
streamed run (which sees its samples a chunk at a time) computes every product with the
same shapes as a run held in memory, and BLAS gives the same bits (its round-off depends
on the shape)."""


def assemble_results(
    model: Model,
    stored: NDArray[np.int64],
    X: Array,
    engine_seconds: float,
    scenario_text: str | None = None,
    series: MetricSeries | None = None,
) -> Results:
    """The run's outputs (measurements, control, loads, references) from its SI states ``X``
    ``[x; z]`` at the samples ``stored``, and the full-resolution metric signals."""
    nx, n = model.plant.nx, model.plant.n
    p, q = model.loads.powers(stored)
    ref = model.references(stored)
    blocks = [
        outputs(model, stored[a : a + OUTPUT_ROWS], X[a : a + OUTPUT_ROWS],
                p[a : a + OUTPUT_ROWS], q[a : a + OUTPUT_ROWS], ref[a : a + OUTPUT_ROWS])
        for a in range(0, max(len(X), 1), OUTPUT_ROWS)
    ]  # fmt: skip
    y = np.concatenate([b[0] for b in blocks])
    u = np.concatenate([b[1] for b in blocks])
    return Results(
        model=model,
        sample=stored,
        x=X[:, :nx],
        z=X[:, nx:],
        u=u,
        i_load=y[:, MeasurementIndex(nx, n).i_load],
        v_ref=ref,
        p_set=p,
        q_set=q,
        ref_index=model.reference_index(stored),
        scenario_text=scenario_text,
        engine_seconds=engine_seconds,
        series=series,
    )


def full_resolution(
    model: Model, X: Array, engine_seconds: float, scenario_text: str | None = None
) -> Results:
    """Results from the SI states ``X`` at every sample: the metric signals (and the
    continuous peaks between samples) from all of them, the stored outputs from every
    ``stride``-th."""
    samples = np.arange(model.n_samples + 1, dtype=np.int64)
    series = metric_series(model, samples, X)
    if model.between_samples:
        series = replace(series, peaks=intersample_peaks(model, X, series))
    stored = stored_samples(model)
    out = assemble_results(model, stored, X[stored], engine_seconds, scenario_text, series)
    lost = tuple(discarded_energy(model, k, X[k]) for k, _ in model.schedule.resets)
    report = switching_report(model, X) if model.switching else None
    return replace(out, discarded=lost, switching=report)


def engine_path(model: Model) -> str:
    """Which path advances the model: ``"switching"`` (PWM bridges, the switch-level
    model), ``"genset"`` (synchronous generators, :mod:`mgsim.engine.genset_path`),
    ``"continuous"`` (continuous-time control, linear loads), ``"constant_power"``
    (the per-sample path), ``"sparse"`` (the action of the exact map, large networks) or
    ``"linear"`` (exact maps)."""
    if model.switching:
        return "switching"
    if model.plant.gensets is not None:
        return "genset"
    if model.control == "continuous":
        if model.loads.nonlinear:
            raise SimulationError(
                "continuous control is not available with constant-power loads", 0.0, "loads"
            )
        return "continuous"
    if model.loads.nonlinear:
        return "constant_power"
    return "sparse" if model.plant.sparse else "linear"


@blas_limited  # BLAS threads by problem size (mgsim/threads.py)
def simulate(
    model: Model,
    bound_pu: float = BOUND_PU,
    scenario_text: str | None = None,
    progress: Callable[[float], None] | None = None,
) -> Results:
    """Run a model from its steady state to its horizon.

    Parameters
    ----------
    model
        From :func:`mgsim.assembly.build_model`.
    bound_pu
        Physical bound on every plant state [pu]; exceeding it stops the run.
    scenario_text
        The scenario file's text, stored with the results.
    progress
        Called with the fraction of the horizon done [-] as the run advances (after each
        checked chunk of samples).

    Raises
    ------
    SimulationError
        If the state becomes non-finite or exceeds ``bound_pu`` (checked at every stored
        sample), or the constant-power iteration fails.
    """
    X, engine_s = propagate_states(model, bound_pu, progress)
    results = full_resolution(model, X, engine_s, scenario_text)
    return replace(results, engine_path=engine_path(model))


def propagate_states(
    model: Model,
    bound_pu: float = BOUND_PU,
    progress: Callable[[float], None] | None = None,
) -> tuple[Array, float]:
    """The SI closed-loop states at every sample ``(N + 1, size)`` and the engine time [s]
    (steady state and propagation), as :func:`simulate` computes them."""
    t0 = _time.perf_counter()
    X = _propagate(model, bound_pu, progress, None)
    assert X is not None
    return X * model.scale, _time.perf_counter() - t0


def propagate_into(
    model: Model,
    sink: Sink,
    bound_pu: float = BOUND_PU,
    progress: Callable[[float], None] | None = None,
) -> float:
    """Advance the model like :func:`propagate_states`, handing each chunk of scaled states
    to ``sink`` (nothing kept; see :func:`mgsim.engine.segments.run_segments`); returns the
    wall time [s], the sink's included."""
    t0 = _time.perf_counter()
    _propagate(model, bound_pu, progress, sink)
    return _time.perf_counter() - t0


def _propagate(
    model: Model,
    bound_pu: float,
    progress: Callable[[float], None] | None,
    sink: Sink | None,
) -> Array | None:
    """The scaled states at every sample (None with a ``sink``)."""
    stored = np.arange(model.n_samples + 1, dtype=np.int64)  # metrics at full resolution
    check = _checker(model, stored, bound_pu, progress)
    try:
        X0 = averaged_start(model) if model.switching else steady_state(model)
    except LimitedStartError as exc:
        raise SimulationError(str(exc), 0.0, "limits") from None
    if model.switching and model.scenario.simulation.switching.start == "periodic":
        try:
            X0 = periodic_start(model, X0).X
        except PeriodicStartError as exc:
            raise SimulationError(str(exc), 0.0, "switching") from None
    path = engine_path(model)
    segment_map = continuous_scaled_increment if path == "continuous" else scaled_increment
    # continuous control: constant segments whole (the numbers of single-segment stepping)
    chunk = None if path == "continuous" else CHUNK_SAMPLES
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            return run_segments(model, X0 / model.scale, stored, check, segment_map, chunk, sink)
        except ConvergenceError as exc:
            t = exc.k * model.T_s
            raise SimulationError(
                f"numerical failure at t = {t:.6g} s: {exc}", t, "loads"
            ) from None
        except LimitedStartError as exc:
            raise SimulationError(str(exc), 0.0, "limits") from None
