"""The exponential Rosenbrock-Euler step for ``dx/dt = f(x)``: exact on linear systems,
second order on nonlinear ones (M. Hochbruck, A. Ostermann and J. Schweitzer, "Exponential
Rosenbrock-type methods", SIAM J. Numer. Anal. 47(1), 2009, the method of order 2)::

    x+ = x + h phi_1(h J) f(x),   J = df/dx at x,

``h phi_1(h J) f(x)`` being the last column of ``exp([[h J, h f(x)], [0, 0]])`` (one matrix
exponential of order ``n + 1``, :func:`mgsim.physics.expm.expm`). For ``f(x) = A x + b`` it is
the exact flow over ``h`` whatever ``h``; for a nonlinear ``f`` its local error is ``O(h^3)``,
from the change of the Jacobian along the step only, so a stiff linear part (a network's
kHz modes) costs no accuracy.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.expm import expm

Array = NDArray[np.float64]
Rates = Callable[[Array], Array]


def fd_jacobian(
    f: Rates, x: Array, scale: Array, rel: float = 1e-7, columns: Iterable[int] | None = None
) -> Array:
    """``df/dx`` at ``x`` by central differences, the step of state ``j`` ``rel scale_j``
    (``scale``: each state's size, e.g. its per-unit base); only the ``columns`` given (the
    others zero: states ``f`` does not read), all by default."""
    steps = rel * np.asarray(scale, dtype=np.float64)
    J = np.zeros((len(f(x)), len(x)))
    for j in range(len(x)) if columns is None else columns:
        e = np.zeros(len(x))
        e[j] = steps[j]
        J[:, j] = (f(x + e) - f(x - e)) / (2.0 * steps[j])
    return J


def step(f: Rates, jacobian: Callable[[Array], Array], x: Array, h: float) -> Array:
    """One exponential Rosenbrock-Euler step of ``h`` [s] from ``x`` (module docstring)."""
    n = len(x)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = h * jacobian(x)
    M[:n, n] = h * f(x)
    out: Array = x + expm(M)[:n, n]
    return out


def advance(f: Rates, jacobian: Callable[[Array], Array], x: Array, h: float, steps: int) -> Array:
    """``steps`` steps of :func:`step` of ``h / steps`` each from ``x``."""
    for _ in range(steps):
        x = step(f, jacobian, x, h / steps)
    return x
