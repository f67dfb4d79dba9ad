"""Small-signal analysis of large networks: the slowest modes of the sparse closed loop from
ARPACK (implicitly restarted Arnoldi, ``scipy.sparse.linalg.eigs``) in shift-invert form about
``lambda = 1``, the one-sample map never formed.

The operator is ``(Phi - I)^-1`` of the per-unit scaled homogeneous one-sample map of
:mod:`mgsim.engine.sparse` (:func:`_shift_invert`: one sparse LU of the equilibrium Jacobian
and GMRES on ``T phi_1(A T)``, whose products are Taylor actions). Its eigenvalues of largest
modulus, ``theta = 1 / (lambda - 1)``, are the modes nearest ``s = 0``: the slowest, so the
spectral radius and the slowest mode are exact, and clusters of near-degenerate slow modes
(identical DGs) are far apart in ``theta`` (ARPACK on ``Phi`` itself does not separate 200
modes within 2e-5 of each other in ``|lambda|``). A fast, lightly damped mode far from
``s = 0`` is not among them. Each mode lists the states of largest share in its right
eigenvector (``|r_i|^2`` normalized), not the participation factors of the dense analysis
(which need the left eigenvectors too).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.analysis.modes import Mode, Spectrum
from mgsim.assembly import Model
from mgsim.engine.sparse_path import SparsePath

Array = NDArray[np.float64]

SPARSE_MODES = 6
"""Modes :func:`sparse_spectrum` finds by default (the slowest)."""
TOLERANCE = 1e-10
"""ARPACK's relative accuracy of each ``theta = 1 / (lambda - 1)``."""
GMRES_TOLERANCE = 1e-12
"""Relative residual of each GMRES solve with ``T phi_1(A T)`` in the shift-invert operator."""
MAX_RESTARTS = 300
"""Arnoldi restarts allowed; modes not converged by then are left out (the slowest, largest
``|lambda|``, converge first)."""


START_SEED = 20261224
"""Seed of ARPACK's start vector (reproducible spectra)."""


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
    n, op = _shift_invert(model.at(k), k)
    count = max(1, min(count, n - 2))
    ncv = min(n, max(4 * count, 40))
    # a seeded start vector: the same model gives the same numbers, run after run (ARPACK's
    # own is random)
    v0 = np.random.default_rng(START_SEED).standard_normal(n)
    try:
        theta, vec = eigs(
            op, k=count, which="LM", ncv=ncv, tol=TOLERANCE, maxiter=MAX_RESTARTS, v0=v0
        )
    except ArpackNoConvergence as exc:  # keep what converged, if anything did
        theta, vec = exc.eigenvalues, exc.eigenvectors
        if len(theta) == 0:
            raise ArithmeticError(f"ARPACK found none of the {count} slowest modes") from None
    lam = 1.0 + 1.0 / theta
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


def _shift_invert(model: Model, k: int) -> tuple[int, object]:
    """``(Phi - I)^-1`` of the scaled homogeneous one-sample map at sample ``k`` as an operator,
    never forming ``Phi``.

    With the inverter voltage held, ``E - I = T phi_1(A T) A`` and ``Gamma = T phi_1(A T) B_u``
    (``E = exp(A T)``, ``phi_1(z) = (e^z - 1) / z``), so ``Phi - I = diag(T phi_1(A T), I) J``
    with the sparse equilibrium Jacobian ``J = [[A + B_u K_x, B_u K_z], [F_x, F_z - I]]`` of
    the law ``[u; z+] = [[K_x, K_z], [F_x, F_z]] [x; z]``. ``J`` is factorized once (sparse
    LU); ``T phi_1(A T) y = (E - I) A^-1 y`` is inverted by GMRES (its eigenvalues
    ``(e^{lambda T} - 1) / lambda`` stay away from 0 for ``|lambda T| < 2 pi``), each step one
    Taylor action and one sparse solve with ``A``.
    """
    import scipy.sparse as sp
    from scipy.sparse.linalg import LinearOperator, gmres, splu

    path = SparsePath(model)
    sys, terms = path.system_at(k), path.terms
    nx, nu = terms.nx, 2 * terms.n
    n = model.size
    J = terms.jacobian(sys.A_cl, sys.G)
    lu_J, lu_A = splu(J), splu(sp.csc_array(sys.A_cl))
    sx, scale = terms.scale, model.scale
    zeros = np.zeros(nu + 1)

    def phi1_pu(y: Array) -> Array:  # T phi_1(A T) on per-unit plant states
        a = lu_A.solve(y * sx)
        e_a = terms_exp(a)
        out: Array = (e_a - a) / sx
        return out

    def terms_exp(a: Array) -> Array:  # exp(A T) a [SI], the action with u = 0, no offset
        return sys.action.apply(np.concatenate([a / sx, zeros]))[:nx] * sx

    phi1 = LinearOperator((nx, nx), matvec=phi1_pu, dtype=np.float64)

    def matvec(v: Array) -> Array:
        w = np.asarray(v, dtype=np.float64).reshape(-1)
        y, info = gmres(phi1, w[:nx], rtol=GMRES_TOLERANCE, restart=60, maxiter=20)
        if info != 0:
            raise ArithmeticError("GMRES did not converge on T phi_1(A T)")
        rhs = np.concatenate([y * sx, w[nx:] * scale[nx:]])
        out: Array = lu_J.solve(rhs) / scale
        return out

    return n, LinearOperator((n, n), matvec=matvec, dtype=np.float64)
