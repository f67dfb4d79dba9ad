"""What a sweep computes per point, and the records that travel between the executors and
the sweep file: the headline metrics and series kept, a batch of points to run, a point's
outcome. (Light on imports: the sweep file and report modules read these names.)"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.power import magnitude

if TYPE_CHECKING:
    from mgsim.results import Results
    from mgsim.scenario.scenario import Scenario
    from mgsim.sweep.chunks import ChunkPacking

Array = NDArray[np.float64]

METRICS: dict[str, str] = {
    "peak_line_current_pu": "pu",
    "peak_voltage_deviation_pu": "pu",
    "peak_voltage_magnitude_deviation_pu": "pu",
    "max_sharing_error_pu": "pu",
    "first_trip_s": "s",
    "diverging": "1",
    "max_consensus_error": "1",
}
"""The headline (Table III) metrics of every point, and their units. ``diverging``: 1 when the
point's last stretch still grows (:func:`mgsim.divergence.end_growth` on its series), 0 when
not, nan when the sweep keeps no series to judge from. ``max_consensus_error``: the largest
``|K_u,i - K_u|`` of any agent at any secondary update against the exact utilization level
(what delays, losses and a finite number of iterations leave of the consensus)."""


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
    packing: ChunkPacking | None = None
    """The series chunk this batch fills, to compress it in the worker
    (:mod:`mgsim.sweep.chunks`); None: the parent writes the series."""


@dataclass(frozen=True)
class PointResult:
    """One point's outcome: metrics and series, or the reason it failed."""

    index: int
    ok: bool
    error: str = ""
    metrics: dict[str, float] = field(default_factory=dict)
    series: dict[str, Array] = field(default_factory=dict)
    engine_seconds: float = 0.0
    """The point's share of its group's engine time (steady state and propagation) [s]."""


@dataclass(frozen=True)
class BatchResult:
    """A batch's points and its engine time (models built to results) [s]."""

    points: tuple[PointResult, ...]
    engine_seconds: float
    chunks: dict[str, bytes] = field(default_factory=dict)
    """Per series, the stored bytes of the batch's chunk (see :attr:`BatchJob.packing`)."""
