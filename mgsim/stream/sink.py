"""What a streamed run does with each chunk of states: outputs, metric signals, growth."""

from __future__ import annotations

import time as _time

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.run import OUTPUT_ROWS, assemble_results
from mgsim.protection import protection_scan
from mgsim.results import Discarded, discarded_energy
from mgsim.results_file import ScaleWriter
from mgsim.results_genset import genset_signals
from mgsim.series import metric_series
from mgsim.stream.growth import GrowthTracker
from mgsim.stream.scratch import SeriesScratch, series_rows
from mgsim.stream.writer import StoredSeriesWriter

Array = NDArray[np.float64]


class StreamSink:
    """The :data:`mgsim.engine.segments.Sink` of a streamed run.

    For each chunk of scaled states it computes, exactly as a run held in memory does, the
    metric signals of every sample (to the scratch file, with the states when the peaks
    between samples need them), the outputs of the stored samples (to the results file), the
    relays' integrals (:mod:`mgsim.protection`) and the growth of the last stretch; nothing
    of the chunk is kept.

    Parameters
    ----------
    model
        The model that runs.
    w
        The results file's writer.
    scratch
        The scratch file.
    stored
        The stored samples.
    keep_states
        Also write the SI states of every sample to the scratch file (``"X"``).
    """

    def __init__(
        self,
        model: Model,
        w: ScaleWriter,
        scratch: SeriesScratch,
        stored: NDArray[np.int64],
        keep_states: bool,
    ) -> None:
        self.model = model
        self.w = w
        self.scratch = scratch
        self.stored = stored
        self.keep_states = keep_states
        self.growth = GrowthTracker(model, stored)
        self.protection = protection_scan(model.scenario, model.plant.topology, model.T_s)
        self.discarded: list[Discarded] = []
        self.writer: StoredSeriesWriter | None = None
        self.seconds = 0.0
        self.position = 0  # stored rows written so far
        self.pending: list[tuple[NDArray[np.int64], Array]] = []
        self.waiting = 0  # stored rows pending
        self.gensets: list[dict[str, Array]] = []  # /genset of each flushed block
        self.final: Array | None = None  # the state at the last sample so far [SI]

    def __call__(self, k: int, rows: Array) -> None:
        t0 = _time.perf_counter()
        model = self.model
        X = rows * model.scale
        if len(X):
            self.final = X[-1].copy()
        samples = np.arange(k, k + len(X), dtype=np.int64)
        series = metric_series(model, samples, X)
        for kr, _ in model.schedule.resets:
            if k <= kr < k + len(X):
                self.discarded.append(discarded_energy(model, kr, X[kr - k]))
        self.protection.advance(series.line_i_mag, series.bus_v_dq)
        signals = series_rows(series)
        if self.keep_states:
            signals["X"] = X
        self.scratch.append(signals)
        lo, hi = np.searchsorted(self.stored, [k, k + len(X)])
        if hi > lo:
            ks = self.stored[lo:hi]
            self._store(ks, X[ks - k])
        self.seconds += _time.perf_counter() - t0

    def _store(self, ks: NDArray[np.int64], X: Array) -> None:
        """The outputs of the stored samples ``ks`` (SI states ``X``) to the results file, in
        whole blocks of :data:`mgsim.engine.run.OUTPUT_ROWS` (the rest waits for the next
        chunk): the products of a run held in memory, with the same shapes and bits."""
        self.pending.append((ks, X))
        self.waiting += len(ks)
        if self.waiting >= OUTPUT_ROWS:
            self._flush(self.waiting - self.waiting % OUTPUT_ROWS)

    def _flush(self, count: int) -> None:
        ks = np.concatenate([p[0] for p in self.pending])
        X = np.vstack([p[1] for p in self.pending])
        self.pending = [(ks[count:], X[count:])] if count < len(ks) else []
        self.waiting -= count
        out = assemble_results(self.model, ks[:count], X[:count], 0.0)
        if self.writer is None:
            self.writer = StoredSeriesWriter(self.w, self.model, out, len(self.stored))
        self.writer.append(out)
        if self.model.plant.gensets is not None:
            self.gensets.append(genset_signals(out))
        self.growth.add(self.position, out.x / self.model.plant.scale)
        self.position += count

    def genset_signals(self) -> dict[str, Array]:
        """The ``/genset`` signals of every stored sample flushed so far."""
        return {name: np.concatenate([b[name] for b in self.gensets]) for name in self.gensets[0]}

    def finish(self) -> None:
        """Write what the scratch file and the results file still buffer."""
        if self.waiting:
            self._flush(self.waiting)
        self.scratch.finish()
        if self.writer is not None:
            self.writer.finish()
