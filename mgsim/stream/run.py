"""``stream_run``: a run written to its results file while it advances (bounded memory)."""

from __future__ import annotations

import contextlib
import dataclasses
import errno
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.atomic import DiskError, atomic_path, disk_error, hdf5_write_errors_quiet, leave_open
from mgsim.divergence import Verdict, verdict_of
from mgsim.engine.run import BOUND_PU, engine_path, propagate_into, stored_samples
from mgsim.frequency import write_frequency
from mgsim.metrics import MetricsReport
from mgsim.results_file import (
    Provenance,
    write_header,
    write_metrics,
    write_resets,
    write_series_scales,
)
from mgsim.results_genset import write_genset_signals
from mgsim.results_secondary import write_secondary
from mgsim.series import IntersamplePeaks, MetricSeries
from mgsim.stream.metrics import series_block, stream_metrics
from mgsim.stream.scratch import SIGNALS, SeriesScratch, scratch_path
from mgsim.stream.sink import StreamSink
from mgsim.threads import blas_limited

Array = NDArray[np.float64]

FREQUENCY_BUSES = 64
"""Buses whose voltages at every sample are read at once for their PLLs."""


@dataclass(frozen=True)
class StreamedRun:
    """What a streamed run leaves besides its file.

    Attributes
    ----------
    path
        The results file.
    model
        The model that ran.
    summary
        The numbers of :meth:`mgsim.results.Results.summary`.
    report
        Every metric (also in the file's ``/metrics``).
    verdict
        The divergence check (also in the file's attributes).
    engine_seconds
        Steady state and propagation [s] (the writing of the chunks excluded).
    stored
        Stored samples in the file.
    engine_path
        Which path advanced the model (:func:`mgsim.engine.run.engine_path`).
    """

    path: Path
    model: Model
    summary: dict[str, Any]
    report: MetricsReport
    verdict: Verdict
    engine_seconds: float
    stored: int
    engine_path: str


def _shapes(model: Model, keep_states: bool) -> dict[str, tuple[int, ...]]:
    pl = model.plant
    d = len(pl.topology.dg_ids)
    shapes = dict(zip(SIGNALS, ((pl.m,), (pl.n, 2), (pl.n, 2), (d,), (d,)), strict=True))
    if keep_states:
        shapes["X"] = (model.size,)
    return shapes


def _abandon(files: list[Any], exc: BaseException, where: Path) -> DiskError:
    """A disk failure: the HDF5 files are left open (HDF5 cannot close them after a failed
    write, :func:`mgsim.atomic.leave_open`); the error to raise."""
    for f in files:
        leave_open(f, exc)
    return DiskError(errno.ENOSPC, f"{where}: the disk failed ({exc})")


def _close(f: Any, scratch: SeriesScratch) -> None:
    """Close both files after a failure that is not the disk's (errors of the close are
    secondary: the first failure is the one reported)."""
    with contextlib.suppress(Exception):
        if f.id.valid:
            f.close()
    with contextlib.suppress(Exception):
        scratch.close()
    scratch.path.unlink(missing_ok=True)


def _peaks(model: Model, scratch: SeriesScratch, time: Array) -> IntersamplePeaks:
    """The peaks between samples, from the signals and the states in the scratch file."""
    from mgsim.engine.intersample import intersample_peaks

    class Rows:  # X[k] and X[ks] read from the disk
        def __getitem__(self, index: Any) -> Array:
            rows = scratch.rows("X", np.atleast_1d(np.asarray(index, dtype=np.int64)))
            out: Array = rows[0] if np.ndim(index) == 0 else rows
            return out

    every = {k: slice(None) for k in ("line", "bus", "dg")}
    series: MetricSeries = series_block(scratch, time, every)
    return intersample_peaks(model, Rows(), series)  # type: ignore[arg-type]


@blas_limited  # BLAS threads by problem size (mgsim/threads.py)
def stream_run(
    model: Model,
    folder: Path,
    provenance: Provenance,
    scenario_text: str | None = None,
    progress: Callable[[float], None] | None = None,
    bound_pu: float = BOUND_PU,
    attrs: dict[str, str] | None = None,
) -> StreamedRun:
    """Run ``model`` and write ``folder/<name>.h5`` as it goes, atomically (complete or
    absent), with the metrics, the divergence verdict and the extra root ``attrs``; the same
    file as :func:`mgsim.results_file.write_results` writes for a run held in memory.

    Raises
    ------
    mgsim.engine.run.SimulationError
        As :func:`mgsim.engine.run.simulate` (no file is left).
    mgsim.atomic.DiskError
        When the disk fails (no file is left).
    """
    import h5py

    target = Path(folder) / f"{model.scenario.name}.h5"
    stored = stored_samples(model)
    path_name = engine_path(model)
    every = np.arange(model.n_samples + 1, dtype=np.float64) * model.T_s
    with atomic_path(target) as tmp:
        f = h5py.File(tmp, "w")
        scratch = SeriesScratch(
            scratch_path(target), _shapes(model, model.between_samples), model.n_samples + 1
        )
        try:
            with hdf5_write_errors_quiet():
                stored_time = stored.astype(np.float64) * model.T_s
                w = write_header(f, model, scenario_text, provenance, path_name, stored_time)
                write_series_scales(w, model, stored_time)
                sink = StreamSink(model, w, scratch, stored, model.between_samples)
                seconds = propagate_into(model, sink, bound_pu, progress)
                sink.finish()
                peaks = _peaks(model, scratch, every) if model.between_samples else None
                report, summary = stream_metrics(model, scratch, every, peaks)
                scan = sink.protection
                report = dataclasses.replace(report, trips=scan.trips(), margins=scan.margins())
                verdict = verdict_of(model, *sink.growth.result(), sink.final)
                n_bus, group = model.plant.n, FREQUENCY_BUSES
                blocks = ((b, scratch.read("bus_v_dq", slice(b, b + group)))
                          for b in range(0, n_bus, group))  # fmt: skip
                write_frequency(w, f, model, blocks, every, stored)
                write_secondary(w, model)
                if model.plant.gensets is not None:
                    write_genset_signals(w, f, model, stored_time, sink.genset_signals())
                write_metrics(w, model, report)
                write_resets(w, tuple(sink.discarded))
                for key, value in {**verdict.attrs(), **(attrs or {})}.items():
                    f.attrs[key] = value
                f.close()
                scratch.close()
        except BaseException as exc:
            if disk_error(exc):
                scratch.path.unlink(missing_ok=True)
                raise _abandon([f, scratch.f], exc, target) from exc
            _close(f, scratch)
            raise
    return StreamedRun(
        target,
        model,
        summary,
        report,
        verdict,
        seconds - sink.seconds,
        len(stored),
        path_name,
    )
