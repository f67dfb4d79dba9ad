"""Exact discretization of linear time-invariant systems over one sample (augmented expm):
held inputs (zero-order hold), ramps (first-order hold) and inputs that rotate over the sample
(a dq voltage held constant in the stationary frame)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.expm import expm

Array = NDArray[np.float64]


def zoh(A: Array, B: Array, T: float) -> tuple[Array, Array]:
    """Zero-order-hold discretization of ``dx/dt = A x + B u`` over ``T`` [s].

    Returns ``(A_d, B_d)`` with ``x(T) = A_d x(0) + B_d u`` for ``u`` held constant, from one
    matrix exponential of the augmented matrix ``[[A, B], [0, 0]] T`` (the engine itself
    uses :func:`hold_integral`).
    """
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    E = expm(M * T)
    return E[:nx, :nx], E[:nx, nx:]


def foh(A: Array, B: Array, T: float) -> tuple[Array, Array, Array]:
    """First-order-hold (ramp) discretization of ``dx/dt = A x + B w(t)`` over ``T`` [s].

    For ``w(t) = w_0 + (w_1 - w_0) t / T`` returns ``(A_d, G_0, G_1)`` with
    ``x(T) = A_d x(0) + G_0 w_0 + G_1 (w_1 - w_0)``.
    """
    nx, nw = B.shape
    M = np.zeros((nx + 2 * nw, nx + 2 * nw))
    M[:nx, :nx] = A
    M[:nx, nx : nx + nw] = B
    M[nx : nx + nw, nx + nw :] = np.eye(nw) / T
    E = expm(M * T)
    return E[:nx, :nx], E[:nx, nx : nx + nw], E[:nx, nx + nw :]


def exponential_hold(A: Array, B: Array, W: Array, T: float) -> tuple[Array, Array]:
    """Exact discretization of ``dx/dt = A x + B w(t)`` over ``T`` [s] for an input that
    moves by ``dw/dt = W w`` from its sampled value ``w(0)``.

    Returns ``(A_d, B_d)`` with ``x(T) = A_d x(0) + B_d w(0)``, from one matrix exponential
    of the augmented matrix ``[[A, B], [0, W]] T``. ``W = 0`` is the zero-order hold
    (:func:`zoh`); a rotation generator (:func:`dq_rotation_generator`) holds a dq input
    constant in the stationary frame.

    Parameters
    ----------
    A
        ``(nx, nx)`` [1/s].
    B
        ``(nx, nw)`` [units of x per unit of w per s].
    W
        ``(nw, nw)``, the input's generator over the sample [1/s].
    T
        Sample time [s].
    """
    nx, nw = B.shape
    M = np.zeros((nx + nw, nx + nw))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    M[nx:, nx:] = W
    E = expm(M * T)
    return E[:nx, :nx], E[:nx, nx:]


HOLD_THETA = 0.25
"""The integral's series is summed for ``alpha_3(A T / 2^s) <= HOLD_THETA``."""
HOLD_DEGREE = 12
"""Terms of the series of ``phi_1``: the remainder is below ``HOLD_THETA^13 / 14!``
(2e-19) of the sum."""


def _norm1(X: Array) -> float:
    return float(np.abs(X).sum(axis=0).max()) if X.size else 0.0


def hold_integral(A: Array, T: float) -> Array:
    """``Psi = integral_0^T exp(A tau) dtau`` [s]: what a held input and a constant rate
    move the state by over ``T`` [s] (``exp(A T) - I = Psi A``, ``B_d = Psi B``).

    Scaling and squaring on ``Psi`` itself: ``h = T / 2^s`` with
    ``alpha_3 = max(||X^3||^(1/3), ||X^4||^(1/4)) <=`` :data:`HOLD_THETA` for ``X = A h``
    (1-norms; the bound of the series' remainder through ``alpha_3`` is Al-Mohy and Higham,
    SIAM J. Matrix Anal. Appl. 31(3), 2009, Theorem 4.2, which holds for a remainder from
    power 13 on), ``Psi(h) = h phi_1(X)`` from :data:`HOLD_DEGREE` terms of its Taylor series
    (Paterson-Stockmeyer in ``X^4``: five products with the powers), ``exp(A h) - I =
    X phi_1(X)``, then ``s`` doublings ``Psi(2h) = Psi(h) (2 I + exp(A h) - I)`` and
    ``exp(2 A h) - I = (exp(A h) - I) (exp(A h) + I)``, two products each (no matrix near
    the identity is ever rounded). The sampled engine writes the closed loop's increment as
    ``Psi`` times the rate of the closed loop with the voltage held, formed in continuous
    time (docs/engine.md, "Round-off along the slow modes").

    Parameters
    ----------
    A
        ``(n, n)`` [1/s].
    T
        Interval [s].
    """
    A = np.asarray(A, dtype=np.float64)
    n = len(A)
    if not np.isfinite(A).all():
        return np.full_like(A, np.nan)
    X = A * T
    X2 = X @ X
    powers = [np.eye(n), X, X2, X2 @ X, X2 @ X2]
    alpha = max(_norm1(powers[3]) ** (1 / 3), _norm1(powers[4]) ** 0.25)
    s = max(0, int(np.ceil(np.log2(alpha / HOLD_THETA)))) if alpha > 0.0 else 0
    powers = [P * 0.5 ** (k * s) for k, P in enumerate(powers)]
    a = [1.0 / math.factorial(k + 1) for k in range(HOLD_DEGREE + 1)]
    blocks = [sum(a[4 * j + i] * powers[i] for i in range(4)) for j in range(3)]
    series = blocks[2] + a[12] * powers[4]  # phi_1 = B_0 + X^4 (B_1 + X^4 (B_2 + a_12 X^4))
    for j in (1, 0):
        series = blocks[j] + powers[4] @ series
    h = T * 0.5**s
    psi: Array = series * h
    increment = powers[1] @ series
    for j in range(s):
        psi = 2.0 * psi + psi @ increment
        if j < s - 1:
            increment = 2.0 * increment + increment @ increment
    return psi


def dq_rotation_generator(n: int, omega: float) -> Array:
    """Generator ``W`` [1/s] of ``n`` dq pairs ordered ``[a_d (n); a_q (n)]`` that are
    constant in the stationary frame while the dq frame turns at ``omega`` [rad/s].

    A space vector ``a e^{j omega t}`` held fixed makes ``a = a_d + j a_q`` turn backwards,
    ``da/dt = -j omega a``: ``da_d/dt = omega a_q``, ``da_q/dt = -omega a_d`` (the frame terms
    of docs/conventions.md section 1), so ``exp(W tau) = R(-omega tau)`` of
    :func:`dq_rotation`.
    """
    W = np.zeros((2 * n, 2 * n))
    d, q = np.arange(n), n + np.arange(n)
    W[d, q] = omega
    W[q, d] = -omega
    return W


def dq_rotation(n: int, angle: float) -> Array:
    """Rotation ``R(angle)`` of ``n`` dq pairs ordered ``[a_d (n); a_q (n)]`` by ``angle``
    [rad] from the d axis towards the q axis: ``a -> a e^{j angle}``."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros((2 * n, 2 * n))
    d, q = np.arange(n), n + np.arange(n)
    R[d, d] = c
    R[d, q] = -s
    R[q, d] = s
    R[q, q] = c
    return R
