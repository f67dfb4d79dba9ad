"""The stored time series of a streamed run, written to the results file chunk by chunk."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.results import Results
from mgsim.results_file import ScaleWriter, series_datasets, time_chunk

Array = NDArray[np.float64]


class StoredSeriesWriter:
    """Creates the series datasets at their final size and fills them in whole chunks.

    The stored samples are known before the run, so every dataset (and its ``time`` scale)
    has its final shape from the start; rows are buffered until a dataset's chunk is full,
    then written at once (a compressed chunk is never read back to be completed).

    Parameters
    ----------
    w
        The results file's writer (its compression).
    model
        The model that runs.
    first
        The outputs of the first stored sample (their shapes, dimensions and units).
    stored
        Number of stored samples.
    """

    def __init__(self, w: ScaleWriter, model: Model, first: Results, stored: int) -> None:
        self.datasets: dict[tuple[str, str], Any] = {}
        self.chunk: dict[tuple[str, str], int] = {}
        self.buffer: dict[tuple[str, str], list[Array]] = {}
        for group, name, values, dims, units in series_datasets(first):
            shape = (stored, *values.shape[1:])
            rows = time_chunk(shape)
            ds = w.f.create_dataset(
                f"{group}/{name}",
                shape=shape,
                dtype=np.float64,
                chunks=(rows, *(max(s, 1) for s in shape[1:])),
                **w.compression,
            )
            ds.attrs["units"] = units
            for axis, dim in enumerate(dims):
                ds.dims[axis].attach_scale(w.f[f"{group}/{dim}"])
            self.datasets[group, name] = ds
            self.chunk[group, name] = rows
            self.buffer[group, name] = []
        self.start = dict.fromkeys(self.datasets, 0)
        self.count = dict.fromkeys(self.datasets, 0)
        self.stored = stored

    def append(self, rows: Results) -> None:
        """The outputs of the next stored samples."""
        for group, name, values, _, _ in series_datasets(rows):
            self._add((group, name), values)

    def _add(self, key: tuple[str, str], values: Array) -> None:
        self.buffer[key].append(np.asarray(values, dtype=np.float64))
        self.count[key] += len(values)
        size = self.chunk[key]
        if self.count[key] >= size:
            self._write(key, self.count[key] - self.count[key] % size)

    def _write(self, key: tuple[str, str], count: int) -> None:
        parts = self.buffer[key]
        block = np.concatenate(parts) if len(parts) > 1 else parts[0]
        a = self.start[key]
        self.datasets[key][a : a + count] = block[:count]
        rest = block[count:]
        self.buffer[key] = [rest] if len(rest) else []
        self.start[key] += count
        self.count[key] -= count

    def finish(self) -> None:
        """Write what is buffered; check that every stored sample came."""
        for key in self.datasets:
            if self.count[key]:
                self._write(key, self.count[key])
            if self.start[key] != self.stored:
                raise RuntimeError(f"{key}: {self.start[key]} of {self.stored} samples written")
