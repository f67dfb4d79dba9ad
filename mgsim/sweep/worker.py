"""What runs inside a worker: one batch of sweep points, from scenarios to metrics and series.

:func:`run_batch` is the only function the executors ship; it pins BLAS to one thread (small
matrix products are faster on one thread, and workers run in parallel instead), builds the
models, runs them with :func:`mgsim.engine.batched.simulate_batch` and reduces each point to
its Table III metrics (:func:`mgsim.results.results_metrics`, as ``mgsim run``) and its time
series at the sweep's stride.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model, build_model
from mgsim.engine.batched import simulate_batch
from mgsim.physics.power import magnitude
from mgsim.results import Results, results_metrics
from mgsim.scenario.scenario import Scenario
from mgsim.threads import blas_threads

Array = NDArray[np.float64]

METRICS: dict[str, str] = {
    "peak_line_current_pu": "pu",
    "peak_voltage_deviation_pu": "pu",
    "peak_voltage_magnitude_deviation_pu": "pu",
    "max_sharing_error_pu": "pu",
    "first_trip_s": "s",
}
"""The headline (Table III) metrics of every point, and their units."""


def _mag(a: Array) -> Array:
    out: Array = magnitude(a[..., 0], a[..., 1])
    return out


SERIES: dict[str, tuple[Callable[[Results], Array], str]] = {
    "bus/v_dq": (lambda r: r.bus_v_dq, "bus,axis"),
    "bus/v_mag": (lambda r: _mag(r.bus_v_dq), "bus"),
    "bus/v_ref_dq": (lambda r: r.bus_v_ref_dq, "bus,axis"),
    "line/i_dq": (lambda r: r.line_i_dq, "line,axis"),
    "line/i_mag": (lambda r: _mag(r.line_i_dq), "line"),
    "dg/i_a_dq": (lambda r: r.dg_i_a_dq, "dg,axis"),
    "dg/v_a_dq": (lambda r: r.dg_v_a_dq, "dg,axis"),
    "dg/p": (lambda r: r.dg_p, "dg"),
    "dg/q": (lambda r: r.dg_q, "dg"),
    "dg/p_ref": (lambda r: r.dg_p_ref, "dg"),
}
"""Per-point time series kept in the sweep file (all in pu): name -> (getter, dims after time)."""


@dataclass(frozen=True)
class BatchJob:
    """Sweep points to run together: their indices in the grid and their scenarios."""

    indices: tuple[int, ...]
    scenarios: tuple[Scenario, ...]
    series_stride: int | None
    """Keep the stored samples that are multiples of this [control samples]; None: none."""


@dataclass(frozen=True)
class PointResult:
    """One point's outcome: metrics and series, or the reason it failed."""

    index: int
    ok: bool
    error: str = ""
    metrics: dict[str, float] = field(default_factory=dict)
    series: dict[str, Array] = field(default_factory=dict)


@dataclass(frozen=True)
class BatchResult:
    """A batch's points and its engine time (models built to results) [s]."""

    points: tuple[PointResult, ...]
    engine_seconds: float


def _reduce(index: int, res: Results, stride: int | None) -> PointResult:
    metrics = results_metrics(res).headline()
    series: dict[str, Array] = {}
    if stride is not None:
        rows = res.sample % stride == 0
        series = {name: np.ascontiguousarray(get(res)[rows]) for name, (get, _) in SERIES.items()}
    return PointResult(index, True, metrics={k: float(metrics[k]) for k in METRICS}, series=series)


def run_batch(job: BatchJob) -> BatchResult:
    """Run one batch of points (any executor calls this, so results do not depend on it)."""
    with blas_threads(1):
        built: list[tuple[int, Model]] = []
        done: dict[int, PointResult] = {}
        for index, sc in zip(job.indices, job.scenarios, strict=True):
            try:
                built.append((index, build_model(sc)))
            except Exception as exc:  # a point that cannot be built fails alone
                done[index] = PointResult(index, False, f"model: {exc}")
        outcomes = simulate_batch([m for _, m in built])
        # as simulate() counts it: steady state and propagation (the group's share per point)
        engine = sum(o.engine_seconds for o in outcomes if isinstance(o, Results))
        for (index, _), out in zip(built, outcomes, strict=True):
            if not isinstance(out, Results):
                done[index] = PointResult(index, False, str(out))
                continue
            try:
                done[index] = _reduce(index, out, job.series_stride)
            except Exception as exc:  # e.g. metrics of a degenerate run
                done[index] = PointResult(index, False, f"metrics: {exc}")
    return BatchResult(tuple(done[i] for i in job.indices), engine)
