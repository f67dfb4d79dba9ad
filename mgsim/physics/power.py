"""Instantaneous dq powers (DESIGN.md section 3, amplitude-invariant Park transform)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def active_power(v_d: Array, v_q: Array, i_d: Array, i_q: Array) -> Array:
    """``P = 3/2 (v_d i_d + v_q i_q)`` [W from V and A; pu from pu]."""
    out: Array = 1.5 * (v_d * i_d + v_q * i_q)
    return out


def reactive_power(v_d: Array, v_q: Array, i_d: Array, i_q: Array) -> Array:
    """``Q = 3/2 (v_q i_d - v_d i_q)`` [var from V and A; positive: current lags]."""
    out: Array = 1.5 * (v_q * i_d - v_d * i_q)
    return out


def magnitude(d: Array, q: Array) -> Array:
    """``sqrt(d^2 + q^2)``: the phase peak value of a dq quantity."""
    out: Array = np.hypot(d, q)
    return out
