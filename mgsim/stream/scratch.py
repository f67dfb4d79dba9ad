"""The metric signals of a streamed run at every control sample, on the disk.

A scratch HDF5 file beside the results file (named like the results file's temporary, so a
killed run's scratch is removed by the next write of the same target) holds the
:class:`mgsim.series.MetricSeries` signals, and the closed-loop states when the peaks between
samples need them. Rows are buffered and written a chunk at a time; chunks span a block of
components, so reading every sample of a few components after the run touches only their
chunks.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.atomic import remove_stale
from mgsim.series import MetricSeries

Array = NDArray[np.float64]

ROWS = 512
"""Samples per chunk of the scratch file (rows are buffered until a chunk is full)."""
SIGNALS = ("line_i_mag", "bus_v_dq", "bus_v_ref_dq", "dg_p", "dg_p_ref")
"""The :class:`MetricSeries` fields kept (``time`` is rebuilt from the samples)."""


def scratch_path(target: Path) -> Path:
    """A new, empty scratch file beside ``target`` (stale ones of dead runs removed)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(target)
    fd, name = tempfile.mkstemp(
        prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent
    )
    os.close(fd)
    return Path(name)


class SeriesScratch:
    """Metric signals (and optionally states) of every sample, appended in order.

    Parameters
    ----------
    path
        The scratch file (created or truncated).
    shapes
        Per-sample shape of each signal (``SIGNALS``, and ``"X"`` for the states).
    samples
        Number of samples the run will write.
    """

    def __init__(self, path: Path, shapes: dict[str, tuple[int, ...]], samples: int) -> None:
        import h5py

        self.path = path
        self.samples = samples
        self.f: Any = h5py.File(path, "w")
        self.ds: dict[str, Any] = {}
        for name, shape in shapes.items():
            full = (samples, *shape)
            chunks = (min(ROWS, samples), *(max(1, s) for s in shape))
            self.ds[name] = self.f.create_dataset(
                name, shape=full, dtype=np.float64, chunks=chunks if samples else None
            )
        self.buffer: dict[str, list[Array]] = {name: [] for name in shapes}
        self.buffered = 0
        self.written = 0

    def append(self, rows: dict[str, Array]) -> None:
        """The next samples of every signal (the same number of rows in each)."""
        count = len(next(iter(rows.values())))
        for name, values in rows.items():
            self.buffer[name].append(values)
        self.buffered += count
        if self.buffered >= ROWS:
            self._write(self.buffered - self.buffered % ROWS)

    def _write(self, count: int) -> None:
        for name, parts in self.buffer.items():
            block = np.concatenate(parts) if len(parts) > 1 else parts[0]
            self.ds[name][self.written : self.written + count] = block[:count]
            rest = block[count:]
            self.buffer[name] = [rest] if len(rest) else []
        self.written += count
        self.buffered -= count

    def finish(self) -> None:
        """Write what is buffered; check that every sample came."""
        if self.buffered:
            self._write(self.buffered)
        if self.written != self.samples:
            raise RuntimeError(f"scratch: {self.written} of {self.samples} samples written")
        self.f.flush()

    def read(self, name: str, columns: slice = slice(None)) -> Array:
        """Every sample of ``name`` for the components ``columns``."""
        out: Array = self.ds[name][:, columns]
        return out

    def rows(self, name: str, index: NDArray[np.int64]) -> Array:
        """The samples ``index`` (any order, repeats allowed) of ``name``."""
        order = np.unique(index)
        block: Array = (
            self.ds[name][order] if len(order) else np.zeros((0, *self.ds[name].shape[1:]))
        )
        out: Array = block[np.searchsorted(order, index)]
        return out

    def close(self) -> None:
        """Close and delete the file."""
        try:
            self.f.close()
        finally:
            self.path.unlink(missing_ok=True)


def series_rows(series: MetricSeries) -> dict[str, Array]:
    """The kept signals of a chunk's :class:`MetricSeries`."""
    return {name: getattr(series, name) for name in SIGNALS}
