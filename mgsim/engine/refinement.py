"""Iterative refinement with the residual in extended precision, shared by the operating-point
solves (:mod:`mgsim.engine.rest_point`, :mod:`mgsim.engine.equilibrium`).

The closed loop's near-integrating sharing mode makes the equilibrium equations
ill-conditioned (1e7 on three_dg); refinement with the residual summed in ``np.longdouble``
brings the error to the conditioning of the residual's rounding, not of the factorization.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

REFINEMENTS = 3
"""Steps of iterative refinement of the operating point (residuals in extended precision)."""


def refined(
    solve: Callable[[Array], Array],
    residual: Callable[[Array], NDArray[np.longdouble]],
    rhs: Array,
) -> Array:
    """``A^-1 rhs`` from a double-precision ``solve`` and the extended-precision
    ``residual(x) = rhs - A x``, refined :data:`REFINEMENTS` times."""
    x = solve(rhs)
    for _ in range(REFINEMENTS):
        x = x + solve(residual(x).astype(np.float64))
    return x
