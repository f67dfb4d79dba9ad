"""Advance homogeneous affine recurrences ``X~_{k+1} = Phi~_k X~_k`` with strided storage.

Pure array code shared by the linear engine. Every map is given by its increment
``Delta = Phi - I`` and every sample advances the state as ``X + Delta X``, one product
per sample. A sampled loop's map is the identity plus a small increment along its slow
modes; a formed ``Phi`` rounds its entries near 1 to ``2^-53``, and a formed power
``Phi^m`` (even as an increment ``Phi^m - I``) carries the roundings of the products that
made it. Either rounding, applied again at every sample or block, builds up along a mode
that takes ``1e4`` samples to decay; the rounding of ``Delta X`` falls on the state,
differently at every sample, and does not (the delta-operator form of sampled systems:
R. H. Middleton and G. C. Goodwin, IEEE Trans. Autom. Control 31(11), 1986; docs/engine.md,
"Round-off along the slow modes").

Small loops (at most :data:`BLOCK_MAX_STATES` states), where a product per sample would be
mostly call overhead, go in blocks of :data:`BLOCK` samples instead: ``X_{k+j} = X_k +
(Phi^j - I) X_k`` inside a block, one stacked product (:func:`block_powers`). The increments
inside a block are composed in double precision: their rounding stays in the block. The step
from block to block, ``Phi^BLOCK - I``, is composed in extended precision (``np.longdouble``)
and rounded once, so that repeating it adds no more than one increment's rounding (composed
in double it took three_dg 3e-10 pu off an extended-precision reference, against 1.3e-11).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def step_into(delta: Array, X0: Array, out: Array) -> None:
    """Fill ``out`` ``(K, N)`` with the states of the ``K`` samples after ``X0``:
    ``X_{k+1} = X_k + delta X_k``, written in place (no temporaries per sample)."""
    prev = X0
    for row in out:
        np.matmul(delta, prev, out=row)
        row += prev
        prev = row


BLOCK = 64
"""Samples per block of a small loop (a power of 2)."""
BLOCK_MAX_STATES = 64
"""Loops of at most this many states advance in blocks (the extended-precision step costs
six products in ``np.longdouble``: 2 ms at 36 states)."""


Floats = TypeVar("Floats", bound=NDArray[np.floating[Any]])


def combine(a: Floats, b: Floats) -> Floats:
    """``Phi^(i + j) - I`` from ``a = Phi^i - I`` and ``b = Phi^j - I`` (double or extended
    precision)."""
    return cast(Floats, a + b + a @ b)


def block_powers(delta: Array, count: int = BLOCK) -> tuple[Array, Array]:
    """``(stack, step)``: ``Phi^j - I`` for ``j = 1 .. count``, ``(count, N, N)``, composed
    in double precision from ``delta = Phi - I``, and ``Phi^count - I`` (``count`` a power
    of 2) from ``log2(count)`` squarings ``(Phi^2j - I) = 2 (Phi^j - I) + (Phi^j - I)^2`` in
    extended precision, rounded once."""
    stack = np.empty((count, *delta.shape))
    stack[0] = delta
    for j in range(1, count):
        stack[j] = combine(delta, stack[j - 1])
    power = delta.astype(np.longdouble)
    for _ in range(count.bit_length() - 1):
        power = combine(power, power)
    return stack, np.asarray(power, dtype=np.float64)


def advance_constant(
    delta: Array,
    X0: Array,
    k0: int,
    k1: int,
    stored: NDArray[np.int64],
    cache: dict[str, Array] | None = None,
) -> tuple[Array, Array]:
    """Advance ``X~`` from sample ``k0`` to ``k1`` under one constant map, given by its
    increment.

    Parameters
    ----------
    delta
        ``(N+1, N+1)`` increment ``Phi~ - I`` of the homogeneous map (its last row zero), or
        ``(N, N)`` of a linear one.
    X0
        ``(N+1,)`` (or ``(N,)``) state at ``k0``.
    k0, k1
        First and last sample of the segment.
    stored
        Sorted sample indices to record; those in ``(k0, k1]`` are returned.
    cache
        Keeps the block powers (:func:`block_powers`) of ``delta`` between calls.

    Returns
    -------
    tuple
        ``(X at the stored samples in (k0, k1], shape (len, N+1); X at k1)``.
    """
    lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
    targets = stored[lo:hi]
    out = np.empty((len(targets), len(X0)))
    if len(targets) == k1 - k0:  # every sample stored: straight into the records
        # whole blocks, at least one sample after them: the end state always comes from the
        # accurate block steps and single samples, never from inside a block
        blocks = max(0, k1 - k0 - 1) // BLOCK if len(X0) <= BLOCK_MAX_STATES else 0
        if blocks:
            cache = {} if cache is None else cache
            if "stack" not in cache:
                cache["stack"], cache["step"] = block_powers(delta)
            stack, jump = cache["stack"], cache["step"]
            X = X0
            for b in range(blocks):
                block = out[b * BLOCK : (b + 1) * BLOCK]
                np.matmul(stack, X, out=block)
                block += X
                X = X + jump @ X  # the next block's start: Phi^BLOCK composed accurately
            step_into(delta, X, out[blocks * BLOCK :])
        else:
            step_into(delta, X0, out)
        return out, (out[-1] if len(out) else X0).copy()
    X, step, j = X0.copy(), np.empty_like(X0), 0
    for k in range(k0 + 1, k1 + 1):
        np.matmul(delta, X, out=step)
        X += step
        if j < len(targets) and targets[j] == k:
            out[j] = X
            j += 1
    return out, X


def advance_varying(
    increments: Callable[[int, int], Array],
    X0: Array,
    k0: int,
    k1: int,
    stored: NDArray[np.int64],
    chunk: int = 1024,
) -> tuple[Array, Array]:
    """Advance ``X~`` from ``k0`` to ``k1`` with a different map at every sample.

    ``increments(a, b)`` returns the increments ``Phi~ - I`` of the maps of samples
    ``a .. b-1``, shape ``(b-a, N+1, N+1)``; it is called in chunks of at most ``chunk``
    samples to bound memory.
    """
    lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
    targets = set(int(t) for t in stored[lo:hi])
    out = np.empty((hi - lo, len(X0)))
    X, j = X0, 0
    for a in range(k0, k1, chunk):
        b = min(a + chunk, k1)
        deltas = increments(a, b)
        for i in range(b - a):
            X = X + deltas[i] @ X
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
