"""Operate times of relay elements: IEC 60255-151 inverse-time curves and definite time."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

IEC_CURVES: dict[str, tuple[float, float]] = {
    "standard_inverse": (0.14, 0.02),
    "very_inverse": (13.5, 1.0),
    "extremely_inverse": (80.0, 2.0),
    "long_time_inverse": (120.0, 1.0),
}
"""``(k [s], alpha [-])`` of ``t = TMS k / (M^alpha - 1)`` (IEC 60255-151, Table 1)."""


def inverse_time(curve: str, multiple: Array, tms: float) -> Array:
    """Operate time [s] of an inverse-time element at a constant current ``multiple``
    ``M = I / I_s`` [-]; ``inf`` at or below pickup (``M <= 1``).

    ``t(M) = TMS k / (M^alpha - 1)`` with ``(k, alpha)`` of :data:`IEC_CURVES`.
    """
    k, alpha = IEC_CURVES[curve]
    m = np.asarray(multiple, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out: Array = np.where(m > 1.0, tms * k / (np.power(m, alpha) - 1.0), np.inf)
    return out
