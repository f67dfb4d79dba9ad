"""Compiled building blocks of :mod:`mgsim.engine.cpl_kernel`: numba's options, small dense
linear algebra and the load model.

The matrices are a few tens of rows: numpy's and LAPACK's per-call overhead would be most of
their cost, so the products and LU factorizations with partial pivoting are loops. The loops
use unsigned indices (no negative-index wraparound, so that LLVM vectorizes them); matrices
padded to a multiple of 8 columns are updated over whole padded rows (a fixed number of full
vector operations). Importing this module imports numba.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Index = NDArray[np.intp]
_F = TypeVar("_F", bound=Callable[..., Any])

OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "_nrt": False}
"""numba's options: machine code cached on disk (``__pycache__``), numpy's floating-point
semantics (no exception on a division by zero) and no reference counting (``_nrt``: every
array comes from the caller, none is allocated; numba would otherwise update an array's
reference count, atomically, wherever it is passed on, which at these sizes costs more than
the arithmetic)."""


_njit: Any = numba.njit  # its type information does not know ``_nrt``


def jit(f: _F) -> _F:
    """``f`` compiled with :data:`OPTIONS`."""
    return cast(_F, _njit(**OPTIONS)(f))


def jit_inline(f: _F) -> _F:
    """:func:`jit`, inlined into its callers by LLVM (small functions called in loops)."""
    return cast(_F, _njit(forceinline=True, **OPTIONS)(f))


def jit_expand(f: _F) -> _F:
    """:func:`jit`, expanded into its callers by numba (the functions that take the kernel's
    tuples of arrays: compiled on their own, their signatures would be hundreds of
    arguments)."""
    return cast(_F, _njit(inline="always", **OPTIONS)(f))


@jit_inline
def put(dst: Array, at: int, src: Array, start: int, count: int) -> None:
    """``dst[at : at + count] = src[start : start + count]``."""
    for e in range(count):
        dst[at + e] = src[start + e]


@jit_inline
def matvec_t(MT: Array, v: Array, at: int, out: Array) -> None:
    """``out = M @ v[at : at + M.shape[1]]`` from ``MT``, ``M``'s transpose with its columns
    padded to a multiple of 8 (``out`` as long): each row summed in column order, vectorized
    across the rows."""
    rows = np.uint64(MT.shape[1])
    for r in range(rows):
        out[r] = 0.0
    for c in range(MT.shape[0]):
        vc = v[at + c]
        for r in range(rows):
            out[r] += MT[np.uint64(c), r] * vc


@jit_inline
def pivot_rows(A: Array, c: Any, m: Any, width: Any) -> Any:
    """Partial pivoting at step ``c`` of an ``m``-row factorization: the row ``p >= c`` of the
    largest ``|A[p, c]|`` (the first of equals) swapped with row ``c`` over ``width`` columns;
    returns ``p``."""
    one = np.uint64(1)
    p, big = c, abs(A[c, c])
    for r in range(c + one, m):
        if abs(A[r, c]) > big:
            p, big = r, abs(A[r, c])
    if p != c:
        for j in range(width):
            A[c, j], A[p, j] = A[p, j], A[c, j]
    return p


@jit
def lu_factor(A: Array, L: Array, piv: Index) -> None:
    """LU factorization with partial pivoting of ``A[:, :m]`` (``m = len(piv)``) in place:
    ``A``'s upper triangle becomes ``U``, ``L[r, c]`` the multiplier of row ``r`` at step
    ``c`` and ``piv[c]`` the row swapped with ``c`` (LAPACK's ``getf2``; :func:`lu_solve`
    replays it).

    ``A`` may have padding columns after the first ``m`` (a multiple of 8 in all; zero stays
    zero): the row updates run over whole padded rows, the columns left of the pivot
    included (no longer read), so that each is a fixed number of full vector operations; the
    entries that are read get the same arithmetic as over the trailing columns alone.
    """
    m, one = np.uint64(piv.size), np.uint64(1)
    width = np.uint64(A.shape[1])
    for c in range(m):
        piv[c] = pivot_rows(A, c, m, width)
        inv = 1.0 / A[c, c]
        for r in range(c + one, m):
            f = A[r, c] * inv
            L[r, c] = f
            for j in range(width):
                A[r, j] -= f * A[c, j]


@jit
def lu_solve(A: Array, L: Array, piv: Index, B: Array) -> None:
    """Solve ``A X = B`` in place from :func:`lu_factor`'s ``A, L, piv``, ``B`` of shape
    ``(m, k)`` (``k`` right-hand sides, columns of zeros for padding stay zero): the row
    swaps and eliminations as the factorization made them, then the back substitution
    column by column (BLAS's ``trsv``), each a vector operation over ``B``'s rows."""
    m, one, k = np.uint64(piv.size), np.uint64(1), np.uint64(B.shape[1])
    for c in range(m):
        p = np.uint64(piv[c])
        if p != c:
            for j in range(k):
                B[c, j], B[p, j] = B[p, j], B[c, j]
        for r in range(c + one, m):
            f = L[r, c]
            for j in range(k):
                B[r, j] -= f * B[c, j]
    for t in range(m):
        row = m - one - t
        for j in range(k):
            B[row, j] = B[row, j] / A[row, row]
        for i in range(row):
            f = A[i, row]
            for j in range(k):
                B[i, j] -= f * B[row, j]


@jit
def lu_solve_vec(UT: Array, LT: Array, piv: Index, b: Array) -> None:
    """Solve ``A x = b`` in place with :func:`lu_solve`'s arithmetic from the transposes
    ``UT, LT`` of :func:`lu_factor`'s ``U`` (``A``'s upper triangle) and ``L`` (one vector:
    the loops run along the rows of the transposes)."""
    m, one = np.uint64(piv.size), np.uint64(1)
    for c in range(m):
        p = np.uint64(piv[c])
        b[c], b[p] = b[p], b[c]
        bc = b[c]
        for r in range(c + one, m):
            b[r] -= LT[c, r] * bc
    for t in range(m):
        row = m - one - t
        b[row] = b[row] / UT[row, row]
        x = b[row]
        for i in range(row):
            b[i] -= UT[row, i] * x


@jit
def solve(A: Array, b: Array) -> None:
    """Solve ``A[:, :m] x = b`` (``m = len(b)``) in place by LU factorization with partial
    pivoting (:func:`lu_factor`'s arithmetic and padding, the multipliers applied to ``b``
    as they are found): ``A`` is overwritten, ``b`` becomes ``x``."""
    m, one = np.uint64(b.size), np.uint64(1)
    width = np.uint64(A.shape[1])
    for c in range(m):
        p = pivot_rows(A, c, m, width)
        b[c], b[p] = b[p], b[c]
        inv = 1.0 / A[c, c]
        for r in range(c + one, m):
            f = A[r, c] * inv
            for j in range(width):
                A[r, j] -= f * A[c, j]
            b[r] -= f * b[c]
    for t in range(m):
        row = m - one - t
        acc = b[row]
        for j in range(row + one, m):
            acc -= A[row, j] * b[j]
        b[row] = acc / A[row, row]


@jit_inline
def current(v: Array, at: int, prm: Array, k: int, cpl: NDArray[np.bool_], out: Array) -> None:
    """Load currents ``[i_d; i_q]`` [A] at the bus voltages ``[v_d; v_q] = v[at : at + 2n]``
    [V] with the settings ``prm[k]`` (:meth:`~mgsim.engine.cpl_loads.LoadParams.stacked`)
    into ``out[at : at + 2n]`` (:func:`mgsim.engine.cpl_loads.current`)."""
    n = cpl.size
    for j in range(n):
        vd, vq = v[at + j], v[at + n + j]
        g, b, sp, sq = prm[k, 0, j], prm[k, 1, j], prm[k, 4, j], prm[k, 5, j]
        den = 1.5 * (vd * vd + vq * vq) if cpl[j] else 1.0
        out[at + j] = g * vd + b * vq + prm[k, 2, j] + (sp * vd + sq * vq) / den
        out[at + n + j] = g * vq - b * vd + prm[k, 3, j] + (sp * vq - sq * vd) / den


@jit_inline
def jacobian(v: Array, at: int, prm: Array, k: int, cpl: NDArray[np.bool_], J: Array) -> None:
    """The blocks ``(di_d/dv_d, di_d/dv_q, di_q/dv_d, di_q/dv_q)`` [S] of :func:`current`
    at ``v[at : at + 2n]`` per bus into the rows of ``J`` (shape ``(4, n)``;
    :func:`mgsim.engine.cpl_loads.jacobian_blocks`)."""
    n = cpl.size
    for j in range(n):
        vd = v[at + j] if cpl[j] else 1.0
        vq = v[at + n + j] if cpl[j] else 0.0
        p, q = prm[k, 4, j], prm[k, 5, j]
        w = vd * vd + vq * vq
        den = 1.5 * (w * w)
        a = p * vd + q * vq
        c = p * vq - q * vd
        g, b = prm[k, 0, j], prm[k, 1, j]
        J[0, j] = g + (p * w - 2.0 * vd * a) / den
        J[1, j] = b + (q * w - 2.0 * vq * a) / den
        J[2, j] = (-q * w - 2.0 * vd * c) / den - b
        J[3, j] = g + (p * w - 2.0 * vq * c) / den


@jit_inline
def i_minus_jh(Jb: Array, s: int, Hs: Array, diag: bool, out: Array) -> None:
    """``out = diag I - J Hs`` in ``out``'s first ``Hs.shape[1]`` columns, ``J`` block
    diagonal with the 2 x 2 blocks ``Jb`` (shape ``(4, s nb)``, :func:`jacobian`'s rows, one
    column per node and bus): per node ``i``, the rows of ``Hs`` hold the ``nb`` d-axis
    unknowns, then the ``nb`` q-axis ones. ``-x`` and ``1 - x`` as numpy's ``eye - JH``
    computes them."""
    nb = Jb.shape[1] // s if s else 0
    for i in range(s):
        for t in range(nb):
            pd, pq, col = np.uint64(2 * i * nb + t), np.uint64(2 * i * nb + nb + t), i * nb + t
            dd, dq, qd, qq = Jb[0, col], Jb[1, col], Jb[2, col], Jb[3, col]
            for c in range(np.uint64(Hs.shape[1])):
                hd, hq = Hs[pd, c], Hs[pq, c]
                out[pd, c] = -(dd * hd + dq * hq)
                out[pq, c] = -(qd * hd + qq * hq)
            if diag:
                out[pd, pd] += 1.0
                out[pq, pq] += 1.0
