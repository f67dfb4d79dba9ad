"""A whole run of control samples of the constant-power collocation method, compiled with numba.

The computation is :func:`mgsim.engine.cpl_numpy.step`'s, sample by sample (the method is
described in :mod:`mgsim.engine.nonlinear`): the measurement, the control law, Newton's method
on the node currents with the same start, the same step, stopping rule and tolerance, and the
state at the sample end. The loop over the samples runs inside the compiled code, so a run
costs no Python per sample; the products are loops over the plan's small dense matrices
(:mod:`mgsim.engine.cpl_jit`).

Newton's linear system ``(I - J H) delta = r`` is solved by block elimination. The unknowns of
the buses whose load neither is constant-power nor changes at most samples (``l``) have a
Jacobian that depends on neither the voltage nor the sample, so ``M_ll = I - J_l H_ll`` is
factorized once per load setting (:func:`_reduce`, again when an event changes it) together
with ``G = M_ll^-1 M_lc`` and ``Ht = H_cc - H_cl G``; each iteration then factorizes only the
Schur complement ``I - J_c Ht`` of the other unknowns (``c``; the partition:
:class:`mgsim.engine.cpl_arrays.Prepared`). The step is numpy's up to round-off:
tests/test_cpl_kernel.py compares the two.

Importing this module imports numba (an optional dependency, the ``fast`` extra); the first
call compiles, and numba keeps the compiled code in ``__pycache__`` for later processes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.engine.cpl_arrays import Kernel, Prepared
from mgsim.engine.cpl_jit import (
    current,
    i_minus_jh,
    jacobian,
    jit,
    jit_expand,
    lu_factor,
    lu_solve,
    lu_solve_vec,
    matvec_t,
    put,
    solve,
)
from mgsim.engine.cpl_loads import LoadParams
from mgsim.engine.cpl_numpy import Plan

Array = NDArray[np.float64]
Index = NDArray[np.intp]


@jit_expand
def _reduce(kn: Kernel, prm: Array, k: int) -> None:
    """Factorize ``M_ll`` and form ``G`` and ``Ht`` (module docstring) for the load settings
    ``prm[k]`` (:meth:`~mgsim.engine.cpl_loads.LoadParams.stacked`)."""
    mx, ws, bl, s = kn.mats, kn.work, kn.idx.bl, kn.nodes.size
    for i in range(s):  # the impedance loads' [[g, b], [-b, g]] (the others' parts vanish)
        for t in range(bl.size):
            g, b = prm[k, 0, bl[t]], prm[k, 1, bl[t]]
            col = i * bl.size + t
            ws.Jl[0, col], ws.Jl[1, col], ws.Jl[2, col], ws.Jl[3, col] = g, b, -b, g
    i_minus_jh(ws.Jl, s, mx.Hll, True, ws.A)
    i_minus_jh(ws.Jl, s, mx.Hlc, False, ws.G)
    lu_factor(ws.A, ws.L, ws.piv)
    lu_solve(ws.A, ws.L, ws.piv, ws.G)
    nl, nc, acc = ws.G.shape[0], ws.Ht.shape[0], ws.rhs
    for i in range(nl):
        for j in range(nl):
            ws.UT[j, i], ws.LT[j, i] = ws.A[i, j], ws.L[i, j]
    for a in range(nc):
        for e in range(nc):
            acc[e] = 0.0
        for t in range(nl):
            for e in range(nc):
                acc[e] += mx.Hcl[a, t] * ws.G[t, e]
        for e in range(nc):
            ws.Ht[a, e] = mx.Hcc[a, e] - acc[e]


@jit_expand
def _newton_delta(kn: Kernel, prm: Array, k: int) -> None:
    """Newton's step ``delta`` [A] from ``(I - J H) delta = r`` at the node voltages ``V``
    [V] by block elimination (module docstring; ``A, L, G, Ht`` from :func:`_reduce`)."""
    ws, il, ic, bc = kn.work, kn.idx.il, kn.idx.ic, kn.idx.bc
    m, nb, y, Jc, rhs = 2 * kn.cpl.size, bc.size, kn.work.yl, kn.work.Jc, kn.work.rhs
    for a in range(il.size):
        y[a] = ws.r[il[a]]
    lu_solve_vec(ws.UT, ws.LT, ws.piv, y)  # M_ll^-1 r_l
    for a in range(ic.size):
        acc = 0.0
        for j in range(il.size):
            acc += kn.mats.Hcl[a, j] * y[j]
        ws.t[a] = acc
    for i in range(kn.nodes.size):  # rhs = r_c - M_cl M_ll^-1 r_l = r_c + J_c H_cl (..)
        jacobian(ws.V, i * m, prm, k, kn.cpl, ws.J)
        for e in range(nb):
            pd, pq, col = 2 * i * nb + e, 2 * i * nb + nb + e, i * nb + e
            for f in range(4):
                Jc[f, col] = ws.J[f, bc[e]]
            rhs[pd] = ws.r[ic[pd]] + (Jc[0, col] * ws.t[pd] + Jc[1, col] * ws.t[pq])
            rhs[pq] = ws.r[ic[pq]] + (Jc[2, col] * ws.t[pd] + Jc[3, col] * ws.t[pq])
    i_minus_jh(Jc, kn.nodes.size, ws.Ht, True, ws.S)
    solve(ws.S, rhs)
    for a in range(ic.size):
        ws.delta[ic[a]] = rhs[a]
    for a in range(il.size):
        acc = y[a]
        for e in range(ic.size):
            acc -= ws.G[a, e] * rhs[e]
        ws.delta[il[a]] = acc


@jit_expand
def _solve_nodes(kn: Kernel, prm: Array, k: int) -> bool:
    """Newton's method for the node currents ``W = i_L(Vb + H W)`` [A] (flat, node after
    node) in place from the guess in ``W``; False if it does not converge
    (:func:`mgsim.engine.cpl_numpy.solve_nodes`)."""
    ws, m = kn.work, 2 * kn.cpl.size
    size = ws.W.size
    for _ in range(kn.max_iterations):
        matvec_t(kn.mats.HT, ws.W, 0, ws.V)
        for e in range(size):
            ws.V[e] += ws.Vb[e]
        for i in range(kn.nodes.size):
            current(ws.V, i * m, prm, k, kn.cpl, ws.cur)
        for e in range(size):
            ws.r[e] = -(ws.W[e] - ws.cur[e])
        _newton_delta(kn, prm, k)
        done = True
        for e in range(size):
            ws.W[e] += ws.delta[e]
            if not abs(ws.delta[e]) <= kn.tol:  # a NaN does not converge
                done = False
        if done:
            return True
    return False


@jit_expand
def _rate(kn: Kernel, prm: Array, k: int) -> None:
    """``dw = d i_L/dt`` [A/s] at the plant state ``x`` with load currents ``w``
    (:func:`mgsim.engine.cpl_numpy.rate`)."""
    ws, n = kn.work, kn.cpl.size
    matvec_t(kn.mats.AvT, ws.x, 0, ws.a)
    matvec_t(kn.mats.BLvT, ws.w, 0, ws.b)
    for e in range(2 * n):
        ws.v[e] = ws.x[kn.idx.sv[e]]
    jacobian(ws.v, 0, prm, k, kn.cpl, ws.J)
    for j in range(n):
        vd, vq = ws.a[j] + ws.b[j], ws.a[n + j] + ws.b[n + j]
        ws.dw[j] = ws.J[0, j] * vd + ws.J[1, j] * vq
        ws.dw[n + j] = ws.J[2, j] * vd + ws.J[3, j] * vq


@jit_expand
def _affine(AT: Array, y: Array, BT: Array, z: Array, tmp: Array, out: Array) -> None:
    """``out = A @ y + B @ z`` from the transposed ``AT, BT`` (``tmp`` as long as ``out``)."""
    matvec_t(AT, y, 0, out)
    matvec_t(BT, z, 0, tmp)
    for e in range(out.size):
        out[e] += tmp[e]


@jit_expand
def _sample(kn: Kernel, R: Array, prm: Array, k: int) -> bool:
    """Advance the closed-loop state ``[x; z]`` [SI] in the work arrays by sample ``k``, with
    the references ``R[k]`` [V] and the load settings ``prm[k]``; False if Newton fails
    (:func:`mgsim.engine.cpl_numpy.step`)."""
    ws, mx, n, s = kn.work, kn.mats, kn.cpl.size, kn.nodes.size
    nx, nu, m, nxi = kn.nx, kn.nu, 2 * n, kn.mats.knownT.shape[0]
    same, bl = True, kn.idx.bl
    for t in range(bl.size):
        same = same and prm[k, 0, bl[t]] == ws.key[0, t] and prm[k, 1, bl[t]] == ws.key[1, t]
    if not same:  # the first sample, or an event changed the loads of the buses bl
        _reduce(kn, prm, k)
        for t in range(bl.size):
            ws.key[0, t], ws.key[1, t] = prm[k, 0, bl[t]], prm[k, 1, bl[t]]
    for e in range(m):
        ws.v[e] = ws.x[kn.idx.sv[e]]
    current(ws.v, 0, prm, k, kn.cpl, ws.w)
    _rate(kn, prm, k)
    put(ws.y, 0, ws.x, 0, nx)  # y = [x; w; dw; R]
    put(ws.y, nx, ws.w, 0, m)
    put(ws.y, nx + m, ws.dw, 0, m)
    put(ws.y, nx + 2 * m, R[k], 0, m)
    _affine(mx.DT, ws.y, mx.D_zT, ws.z, ws.tmp, ws.u)
    _affine(mx.FT, ws.y, mx.F_zT, ws.z, ws.tmp, ws.z1)
    for sub in range(kn.substeps):
        if sub and kn.hermite:
            _rate(kn, prm, k)
        for e in range(m):
            ws.hdw[e] = kn.h * ws.dw[e]
        put(ws.xi, 0, ws.x, 0, nx)  # xi = [x; u; w; (h dw)]
        put(ws.xi, nx, ws.u, 0, nu)
        put(ws.xi, nx + nu, ws.w, 0, m)
        if kn.hermite:
            put(ws.xi, nx + nu + m, ws.hdw, 0, m)
        matvec_t(mx.knownT, ws.xi, 0, ws.Vb)
        for i in range(s):
            for j in range(m):
                ws.W[i * m + j] = ws.w[j] + kn.nodes[i] * ws.hdw[j]
        if not _solve_nodes(kn, prm, k):
            return False
        put(ws.xi, nxi, ws.W, 0, ws.W.size)
        matvec_t(mx.endT, ws.xi, 0, ws.xn)
        put(ws.x, 0, ws.xn, 0, nx)
        put(ws.w, 0, ws.W, (s - 1) * m, m)
    put(ws.z, 0, ws.z1, 0, kn.nz)
    return True


@jit
def _run(kn: Kernel, X: Array, R: Array, prm: Array, out: Array) -> int:
    """The states after each of the ``len(R)`` samples from ``X`` into the rows of ``out``;
    the first sample whose iteration fails (its rows on are not written), or -1."""
    ws, nx, nz = kn.work, kn.nx, kn.nz
    put(ws.x, 0, X, 0, nx)
    put(ws.z, 0, X, nx, nz)
    for i in range(R.shape[0]):
        if not _sample(kn, R, prm, i):
            return i
        put(out[i], 0, ws.x, 0, nx)
        put(out[i], nx, ws.z, 0, nz)
    return -1


def prepare(plan: Plan) -> Prepared:
    """``plan`` as :func:`run` takes it (once per run; its work arrays are not shared between
    threads)."""
    return Prepared(plan)


def run(prepared: Prepared, X: Array, R: Array, prm: LoadParams) -> tuple[Array, int]:
    """The states ``[x; z]`` [SI] after each of the ``len(R)`` samples from ``X``: the
    compiled :func:`mgsim.engine.cpl_numpy.step`, all samples in one call.

    Parameters
    ----------
    prepared
        The per-sample plan as the kernel takes it (:func:`prepare`).
    X
        The closed-loop state [SI] at the first sample, shape ``(nX,)``.
    R
        References [V] of the samples, shape ``(K, 2n)``.
    prm
        Load settings of the samples (``K`` rows).

    Returns
    -------
    tuple
        The states, shape ``(K, nX)``, and the index of the first sample whose load-current
        iteration did not converge (its row and those after it are undefined), or -1.
    """
    out = np.empty((len(R), len(X)))
    X0 = np.ascontiguousarray(X, dtype=np.float64)
    R = np.ascontiguousarray(R, dtype=np.float64)
    return out, int(_run(prepared.kernel(prm), X0, R, prm.stacked(), out))
