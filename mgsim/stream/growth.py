"""The divergence check's growth of the last stretch, accumulated chunk by chunk."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.divergence import WINDOWS, Growth, growth_of_envelopes, last_stretch_mask

Array = NDArray[np.float64]


class GrowthTracker:
    """Largest ``|x_k+1 - x_k|`` of each plant state [pu] in each window of the last stretch.

    Fed the stored samples in order (any chunks), it gives what
    :func:`mgsim.divergence.growth` gives on the stretch held in memory: the windows are
    those of ``numpy.array_split`` on the steps, and NaN propagates as in ``max``.

    Parameters
    ----------
    model
        The model that runs.
    stored
        Every stored sample of the run.
    """

    def __init__(self, model: Model, stored: NDArray[np.int64]) -> None:
        rows = np.flatnonzero(last_stretch_mask(model, stored))
        self.first = int(rows[0]) if len(rows) else 0
        self.count = len(rows)
        steps = max(self.count - 1, 0)
        sizes = [len(a) for a in np.array_split(np.arange(steps), WINDOWS)]
        self.window_start = np.cumsum([0, *sizes])  # step index where each window starts
        self.per_state = np.full((WINDOWS, model.plant.nx), -np.inf)
        times = stored[rows].astype(np.float64) * model.T_s if len(rows) else np.zeros(1)
        self.span = float(times[-1] - times[0])
        self.previous: Array | None = None

    def add(self, position: int, x: Array) -> None:
        """Stored rows ``position, position + 1, ...`` of the plant states [pu], ``(rows, nx)``."""
        lo = max(position, self.first)
        hi = min(position + len(x), self.first + self.count)
        if hi <= lo:
            return
        rows = x[lo - position : hi - position]
        if lo > self.first and self.previous is not None:
            rows = np.vstack([self.previous, rows])
            step0 = lo - self.first - 1
        else:
            step0 = 0
        self.previous = rows[-1].copy()
        with np.errstate(invalid="ignore", over="ignore"):
            steps = np.abs(np.diff(rows, axis=0))
        for w in range(WINDOWS):
            a = max(int(self.window_start[w]) - step0, 0)
            b = min(int(self.window_start[w + 1]) - step0, len(steps))
            if b > a:
                self.per_state[w] = np.maximum(self.per_state[w], steps[a:b].max(axis=0))

    def result(self) -> tuple[Growth | None, int]:
        """The growth (None when it does not grow) and the number of rows of the stretch."""
        if self.count < 2 * WINDOWS + 1:
            return None, self.count
        return growth_of_envelopes(self.per_state, self.span), self.count
