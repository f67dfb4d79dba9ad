"""The phi-functions of exponential integrators, and the response of scalar modes to
polynomial inputs.

``phi_0(z) = exp(z)``, ``phi_k(z) = sum_i z^i / (i + k)!``, so that
``integral_0^tau exp(lam (tau - s)) s^p ds = p! tau^(p+1) phi_(p+1)(lam tau)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

SERIES_BELOW = 2.0
"""Below this ``|z|`` the phi-functions come from their series, above from the recurrence
``phi_k = (phi_(k-1) - 1/(k-1)!) / z``."""

SERIES_TERMS = 30
"""Terms of the series (2^30 / 30! is far below round-off)."""


def phi_functions(z: CArray, k_max: int) -> CArray:
    """``phi_0(z) .. phi_(k_max)(z)``, shape ``(k_max + 1,) + z.shape``."""
    z = np.asarray(z, dtype=np.complex128)
    out = np.empty((k_max + 1, *z.shape), dtype=np.complex128)
    small = np.abs(z) < SERIES_BELOW
    zs = np.where(small, z, 0.0)
    for k in range(k_max + 1):
        term = np.full(z.shape, 1.0 / math.factorial(k), dtype=np.complex128)
        total = term.copy()
        for i in range(1, SERIES_TERMS):
            term = term * zs / (i + k)
            total = total + term
        out[k] = total
    big = ~small
    if big.any():
        zb = z[big]
        value = np.exp(zb)
        out[0][big] = value
        for k in range(1, k_max + 1):
            value = (value - 1.0 / math.factorial(k - 1)) / zb
            out[k][big] = value
    return out


def monomial_responses(lam: CArray, tau: Array, degree: int) -> CArray:
    """``integral_0^tau exp(lam (tau - s)) s^p ds`` for ``p = 0 .. degree``, per mode ``lam``
    [1/s] and instant ``tau`` [s]: shape ``(degree + 1, modes, instants)``."""
    z = np.outer(lam, tau)
    phi = phi_functions(z, degree + 1)
    p = np.arange(degree + 1)
    scale = np.array([math.factorial(int(k)) for k in p])[:, None, None]
    powers = tau[None, None, :] ** (p[:, None, None] + 1)
    out: CArray = scale * powers * phi[1:]
    return out
