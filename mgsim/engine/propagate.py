"""Advance homogeneous affine recurrences ``X~_{k+1} = Phi~_k X~_k`` with strided storage.

Pure array code shared by the linear engine: constant maps are advanced by cached matrix
powers (one product per stored sample), sample-varying maps one product per sample.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def advance_constant(
    phi: Array,
    X0: Array,
    k0: int,
    k1: int,
    stored: NDArray[np.int64],
    powers: dict[int, Array] | None = None,
) -> tuple[Array, Array]:
    """Advance ``X~`` from sample ``k0`` to ``k1`` under one constant map.

    Parameters
    ----------
    phi
        ``(N+1, N+1)`` homogeneous map.
    X0
        ``(N+1,)`` state at ``k0``.
    k0, k1
        First and last sample of the segment.
    stored
        Sorted sample indices to record; those in ``(k0, k1]`` are returned.
    powers
        Cache of ``phi ** steps`` by ``steps`` (and of stacks of them, see
        :func:`_power_stack`), shared between calls with the same ``phi`` (filled as needed).

    Returns
    -------
    tuple
        ``(X at the stored samples in (k0, k1], shape (len, N+1); X at k1)``.
    """
    lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
    targets = stored[lo:hi]
    if powers is None:
        powers = {}
    out = np.empty((len(targets), len(X0)))
    X, k, j = X0, k0, 0
    while j < len(targets):
        steps = int(targets[j] - k)
        run = _uniform_run(targets, j, steps)
        if run >= 2 * BLOCK and len(X0) <= BLOCK_MAX_STATES:
            # many stored samples at one stride: advance a block of them with one batched
            # product of the stacked powers phi^steps, phi^(2 steps), ... (same math,
            # fewer sequential steps, so less Python overhead and round-off)
            stack = _power_stack(phi, steps, powers)
            while run >= BLOCK:
                block = stack @ X
                out[j : j + BLOCK] = block
                X, j, run = block[-1], j + BLOCK, run - BLOCK
            k = int(targets[j - 1])
            continue
        if run >= 2 * LANES and len(X0) > BLOCK_MAX_STATES:
            out[j : j + run] = _advance_lanes(phi, X, steps, run, powers)
            X, j = out[j + run - 1], j + run
            k = int(targets[j - 1])
            continue
        P = powers.get(steps)
        if P is None:
            P = powers[steps] = np.linalg.matrix_power(phi, steps)
        X = P @ X
        out[j] = X
        k, j = int(targets[j]), j + 1
    if k != k1:
        X = np.linalg.matrix_power(phi, k1 - k) @ X
    return out, X


BLOCK = 64
"""Stored samples advanced together by :func:`advance_constant` when they share a stride."""
BLOCK_MAX_STATES = 200
"""Above this many states the stacked powers cost more than they save."""


LANES = 16
"""Large systems: a run of equally spaced stored samples is advanced in this many lanes."""


def _advance_lanes(phi: Array, X: Array, steps: int, run: int, powers: dict[int, Array]) -> Array:
    """``phi^(steps (t + 1)) X`` for ``t = 0 .. run - 1`` on a large system, as matrix-matrix
    products: the anchors ``phi^(steps LANES a) X`` one after the other, then every lane
    ``o = 1 .. LANES`` from all anchors at once (``phi^(steps o)`` times the anchor matrix):
    the same powers as the sequential products, at the speed of BLAS-3."""
    stack = _power_stack(phi, steps, powers, LANES)
    n_anchor = -(-run // LANES)
    anchors = np.empty((n_anchor, len(X)))
    anchors[0] = X
    for a in range(1, n_anchor):
        anchors[a] = stack[LANES - 1] @ anchors[a - 1]
    lanes = np.matmul(stack, anchors.T)  # (LANES, N, anchors): lane o, anchor a
    out: Array = lanes.transpose(2, 0, 1).reshape(n_anchor * LANES, len(X))[:run]
    return out


def _uniform_run(targets: NDArray[np.int64], j: int, steps: int) -> int:
    """How many targets from ``j`` on follow each other at ``steps`` samples."""
    gaps = np.diff(targets[j:])
    bad = np.flatnonzero(gaps != steps)
    return int(bad[0]) + 1 if bad.size else len(targets) - j


def _power_stack(phi: Array, steps: int, powers: dict[int, Array], count: int = BLOCK) -> Array:
    """``(count, N, N)`` stack of ``phi^(steps i)``, i = 1..count, cached in ``powers`` under
    a negative key (plain powers use positive keys): ``-steps`` for a :data:`BLOCK` stack,
    ``-(count 10^9 + steps)`` for another count."""
    key = -steps if count == BLOCK else -(count * 10**9 + steps)
    stack = powers.get(key)
    if stack is None:
        P = powers.get(steps)
        if P is None:
            P = powers[steps] = np.linalg.matrix_power(phi, steps)
        stack = np.empty((count, *phi.shape))
        stack[0] = P
        for i in range(1, count):
            stack[i] = P @ stack[i - 1]
        powers[key] = stack
    return stack


def advance_varying(
    maps: Callable[[int, int], Array],
    X0: Array,
    k0: int,
    k1: int,
    stored: NDArray[np.int64],
    chunk: int = 1024,
) -> tuple[Array, Array]:
    """Advance ``X~`` from ``k0`` to ``k1`` with a different map at every sample.

    ``maps(a, b)`` returns the maps of samples ``a .. b-1``, shape ``(b-a, N+1, N+1)``; it is
    called in chunks of at most ``chunk`` samples to bound memory.
    """
    lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
    targets = set(int(t) for t in stored[lo:hi])
    out = np.empty((hi - lo, len(X0)))
    X, j = X0, 0
    for a in range(k0, k1, chunk):
        b = min(a + chunk, k1)
        phis = maps(a, b)
        for i in range(b - a):
            X = phis[i] @ X
            if a + i + 1 in targets:
                out[j] = X
                j += 1
    return out, X


def chebyshev_family(
    f: Callable[[float], Array], tol: float = 1e-14, m0: int = 8, m_max: int = 64
) -> Callable[[Array], Array]:
    """Chebyshev interpolant of a smooth matrix-valued ``f(s)`` on ``s`` in ``[0, 1]``.

    The number of nodes doubles from ``m0`` until the two last coefficients are below
    ``tol`` times the largest entry of ``f`` (use scaled, per-unit maps), so the interpolant
    matches ``f`` to round-off for the analytic families the engine uses (matrix exponentials of
    matrices affine in ``s``). Returns ``g(s_array) -> (len, *shape)``.

    Raises
    ------
    ValueError
        If ``m_max`` nodes do not reach the tolerance.
    """
    m = m0
    while True:
        j = np.arange(m)
        t = np.cos(np.pi * (j + 0.5) / m)
        vals = np.stack([f(0.5 * (tj + 1.0)) for tj in t])
        shape = vals.shape[1:]
        flat = vals.reshape(m, -1)
        T = np.cos(np.outer(np.arange(m), np.pi * (j + 0.5) / m))
        coef = (2.0 / m) * (T @ flat)
        coef[0] *= 0.5
        tail = float(np.abs(coef[-2:]).max()) / (float(np.abs(flat).max()) + 1e-300)
        if tail <= tol:
            break
        if m >= m_max:
            raise ValueError(f"Chebyshev interpolation did not converge (tail {tail:.1e})")
        m *= 2
    coef_final = coef

    def evaluate(s: Array) -> Array:
        x = 2.0 * np.asarray(s, dtype=float) - 1.0
        Tk = np.empty((len(x), len(coef_final)))
        Tk[:, 0] = 1.0
        if len(coef_final) > 1:
            Tk[:, 1] = x
        for i in range(2, len(coef_final)):
            Tk[:, i] = 2.0 * x * Tk[:, i - 1] - Tk[:, i - 2]
        res: Array = (Tk @ coef_final).reshape(len(x), *shape)
        return res

    return evaluate
