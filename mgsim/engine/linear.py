"""The linear path: loads are constant impedance or constant current, so the sampled closed
loop is an affine map between breakpoints, advanced exactly.

Between two breakpoints (load steps, ramp starts and ends, reference updates) the map is
either constant (advanced by cached powers, one product per stored sample) or, during a ramp,
an analytic function of the ramp parameter: its Chebyshev interpolant (to round-off) gives
every sample's map without a matrix exponential per sample (:mod:`mgsim.engine.segments`).
All maps act on the scaled state ``X / scale`` (per unit), which keeps them well conditioned.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import closed_loop_map, to_scaled
from mgsim.engine.segments import CHUNK_SAMPLES, Check, run_segments, segments

Array = NDArray[np.float64]

__all__ = ["CHUNK_SAMPLES", "run_linear", "scaled_map", "segments"]


def scaled_map(model: Model, k: float, ref: Array) -> Array:
    """``Phi~`` on the scaled state for the loads at (possibly fractional) sample ``k``."""
    p, q = model.loads.powers(np.array([k]))
    return to_scaled(model, closed_loop_map(model, p[0], q[0], ref))


def run_linear(model: Model, X0: Array, stored: NDArray[np.int64], check: Check) -> Array:
    """Advance the scaled sampled closed-loop state from sample 0 and return it at ``stored``
    (see :func:`mgsim.engine.segments.run_segments`; constant segments in chunks of
    :data:`CHUNK_SAMPLES`)."""
    return run_segments(model, X0, stored, check, scaled_map, CHUNK_SAMPLES)
