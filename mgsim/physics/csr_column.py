"""One column through scipy's CSR kernel: the product and the truncated Taylor series of the
sparse engine's every sample (:mod:`mgsim.physics.expm_action`), without the operator's
dispatch and the block loop's per-term temporaries (the same arithmetic, the same bits)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

try:  # scipy's CSR kernel itself: `A @ x` adds its dispatch to every term
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a scipy without it takes the operator
    _csr_matvec = None

HAS_KERNEL = _csr_matvec is not None
"""Whether scipy's CSR kernel is there (else the callers take the operator)."""


def column_product(M: Any, x: Array) -> Array:
    """``M @ x`` for a CSR ``M`` and one column ``x`` ``(n, 1)``, by scipy's kernel."""
    if _csr_matvec is None:  # pragma: no cover - a scipy without the kernel
        out: Array = M @ x
        return out
    y = np.zeros(M.shape[0])  # the kernel adds to y
    _csr_matvec(M.shape[0], M.shape[1], M.indptr, M.indices, M.data, x.reshape(-1), y)
    return y[:, None]


def series_on_column(
    M: Any, F: Array, coef: tuple[float, ...], steps: int, tol: float, eta: float
) -> Array:
    """:meth:`mgsim.physics.expm_action.TaylorAction.apply` on one balanced column ``F``
    ``(n,)`` (updated in place and returned): ``steps`` times the series with the
    coefficients ``coef`` (``1/j``) of the prepared CSR matrix ``M``, stopped when two
    consecutive terms fall below ``tol`` of the sum, then times ``eta``."""
    assert _csr_matvec is not None
    n = M.shape[0]
    work = np.empty(n)
    for _ in range(steps):
        term = F
        c1 = float(np.add.reduce(np.abs(term, out=work)))
        bound = c1  # ||F|| <= the sum of the terms' norms: ||F|| only when it can pass
        for c in coef:
            nxt = np.zeros(n)  # the kernel adds to it
            _csr_matvec(n, n, M.indptr, M.indices, M.data, term, nxt)
            nxt *= c
            F += nxt
            term = nxt
            c2 = float(np.add.reduce(np.abs(term, out=work)))
            bound, small = bound + c2, (c1 + c2) / tol
            if small <= bound and small <= float(np.add.reduce(np.abs(F, out=work))):
                break
            c1 = c2
        if eta != 1.0:
            F *= eta
    return F
