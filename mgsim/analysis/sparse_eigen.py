"""Small-signal analysis of large networks: the slowest modes of the sparse closed loop from
ARPACK (implicitly restarted Arnoldi, ``scipy.sparse.linalg.eigs``) on the one-sample map as
an operator, never formed.

The operator is the homogeneous part of one sample of :mod:`mgsim.engine.sparse` on the
per-unit scaled state: the control law ``[u; z+] = G [x; z]`` and the Taylor action of
``exp(T_s M)`` on ``[x; u; 0]``. Its eigenvalues of largest modulus are the slowest modes
(``Re s = ln|lambda| / T_s`` grows with ``|lambda|``), so the spectral radius and the slowest
mode are exact; the least-damped mode is the least damped among those found (a fast, lightly
damped mode far inside the unit circle can be missed: ask for more with ``count``). Each mode
lists the states of largest share in its right eigenvector (``|r_i|^2`` normalized), not the
participation factors of the dense analysis (which need the left eigenvectors too).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.analysis.modes import Mode, Spectrum
from mgsim.assembly import Model
from mgsim.engine.sparse import SparsePath

Array = NDArray[np.float64]

SPARSE_MODES = 6
"""Modes :func:`sparse_spectrum` finds by default (the slowest)."""
TOLERANCE = 1e-8
"""ARPACK's relative accuracy of each eigenvalue (``|lambda|`` near 1: ``Re s`` to about
1e-4 1/s at T_s = 0.1 ms). Identical DGs give clusters of near-degenerate slow modes (200
within 2e-5 of each other on a 100-DG grid), which converge slowly; the slowest pair comes
first."""
MAX_RESTARTS = 300
"""Arnoldi restarts allowed; modes not converged by then are left out (the slowest, largest
``|lambda|``, converge first)."""


def _operator(model: Model, k: int) -> tuple[int, object]:
    """The scaled homogeneous one-sample map at sample ``k`` as a ``LinearOperator``."""
    from scipy.sparse.linalg import LinearOperator

    path = SparsePath(model)
    sys, terms = path.system_at(k), path.terms
    nx, nu = terms.nx, 2 * terms.n
    scale = model.scale

    def matvec(v: Array) -> Array:
        X = np.asarray(v, dtype=np.float64).reshape(-1) * scale
        uz = sys.G @ X
        w = np.concatenate([X[:nx] / terms.scale, uz[:nu] / terms.v_base, [0.0]])
        x_next = sys.action.apply(w)[:nx] * terms.scale
        out: Array = np.concatenate([x_next, uz[nu:]]) / scale
        return out

    n = model.size
    return n, LinearOperator((n, n), matvec=matvec, dtype=np.float64)


def sparse_spectrum(
    model: Model, time: float = 0.0, count: int = SPARSE_MODES, top: int = 3
) -> Spectrum:
    """The ``count`` slowest modes of a sparse model's sampled closed loop at the operating
    point of ``time`` [s] (linear loads: the loop does not depend on the state).

    Raises
    ------
    ArithmeticError
        If ARPACK does not converge.
    """
    from scipy.sparse.linalg import ArpackNoConvergence, eigs

    k = int(np.clip(round(time / model.T_s), 0, max(model.n_samples - 1, 0)))
    n, op = _operator(model, k)
    count = max(1, min(count, n - 2))
    ncv = min(n, max(4 * count, 100))
    try:
        lam, vec = eigs(op, k=count, which="LM", ncv=ncv, tol=TOLERANCE, maxiter=MAX_RESTARTS)
    except ArpackNoConvergence as exc:  # keep what converged, if anything did
        lam, vec = exc.eigenvalues, exc.eigenvectors
        if len(lam) == 0:
            raise ArithmeticError(f"ARPACK found none of the {count} slowest modes") from None
    names = model.layout.names()
    share = np.abs(vec) ** 2
    share /= np.maximum(share.sum(axis=0, keepdims=True), 1e-300)
    modes = []
    with np.errstate(divide="ignore"):
        s = np.log(lam.astype(np.complex128)) / model.T_s
    for j in range(len(lam)):
        order = np.argsort(-share[:, j])[:top]
        parts = tuple((names[i], float(share[i, j])) for i in order)
        modes.append(Mode(complex(lam[j]), complex(s[j]), parts))
    modes.sort(key=lambda m: (-m.s.real, -m.s.imag))
    return Spectrum(tuple(modes), model.T_s, "sampled", time, of_states=n)
