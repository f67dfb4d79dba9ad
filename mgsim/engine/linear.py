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
from mgsim.engine.closed_loop import closed_loop_increment, to_scaled, with_identity

Array = NDArray[np.float64]

__all__ = ["scaled_increment", "scaled_map"]


def scaled_increment(model: Model, k: float, ref: Array) -> Array:
    """``Phi~ - I`` on the scaled state for the loads at (possibly fractional) sample ``k``:
    what the engine advances with (:mod:`mgsim.engine.propagate`)."""
    p, q = model.loads.powers(np.array([k]))
    return to_scaled(model, closed_loop_increment(model, p[0], q[0], ref))


def scaled_map(model: Model, k: float, ref: Array) -> Array:
    """``Phi~`` on the scaled state for the loads at (possibly fractional) sample ``k``."""
    return with_identity(scaled_increment(model, k, ref))
