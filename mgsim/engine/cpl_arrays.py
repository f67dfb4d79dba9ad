"""The arrays of the compiled constant-power kernel (:mod:`mgsim.engine.cpl_kernel`).

The plan's matrices transposed and padded for the compiled products, the partition of
Newton's unknowns into those eliminated once per load setting (``l``) and those solved at
every iteration (``c``), and the work arrays. Plain numpy: importing this module does not
import numba.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from mgsim.engine.cpl_loads import LoadParams
from mgsim.engine.cpl_numpy import Plan
from mgsim.physics.backend import Matrix, dense

Array = NDArray[np.float64]
Index = NDArray[np.intp]

MAX_REDUCTIONS = 4
"""A bus without a constant-power load whose conductance or susceptance changes more often
than this within one call (a load ramp) joins the unknowns solved at every iteration, rather
than the elimination being redone at every change (a step event redoes it once)."""


def padded(n: int) -> int:
    """``n`` rounded up to a multiple of 8 (a padded row length)."""
    return -(-n // 8) * 8


class Matrices(NamedTuple):
    """The plan's matrices (SI units); ``...T``: transposed, with the columns padded to a
    multiple of 8 (:func:`~mgsim.engine.cpl_jit.matvec_t`), ``H..``: blocks of the coupling
    ``H`` between the unknowns ``l`` and ``c`` (module docstring)."""

    AvT: Array
    BLvT: Array
    DT: Array
    D_zT: Array
    FT: Array
    F_zT: Array
    knownT: Array
    endT: Array
    HT: Array
    Hll: Array
    Hlc: Array
    Hcl: Array
    Hcc: Array


class Indices(NamedTuple):
    """``sv``: the bus voltages in the plant state; ``il, ic``: the unknowns eliminated once
    per load setting (``l``) and those solved at every iteration (``c``: the buses with a
    constant-power load and those whose load changes at most samples), node after node, d
    axis then q axis; ``bl, bc``: their buses."""

    sv: Index
    il: Index
    ic: Index
    bl: Index
    bc: Index


class Work(NamedTuple):
    """Work arrays (outputs of transposed products padded). ``x, z``: the closed-loop state;
    ``W``: the node currents; ``A, L, piv``: ``M_ll`` factorized (``UT, LT``: ``U`` and ``L``
    transposed), ``G`` (columns padded), ``Ht``, ``S``: the Schur complement; ``Jl, Jc``:
    Jacobian blocks; ``key``: the conductances and susceptances [S] of the buses ``bl`` that
    ``A, G, Ht`` are for (NaN: none yet)."""

    a: Array
    b: Array
    v: Array
    V: Array
    cur: Array
    r: Array
    t: Array
    rhs: Array
    delta: Array
    Vb: Array
    y: Array
    xi: Array
    u: Array
    z1: Array
    tmp: Array
    w: Array
    dw: Array
    hdw: Array
    xn: Array
    x: Array
    z: Array
    W: Array
    yl: Array
    J: Array
    A: Array
    L: Array
    UT: Array
    LT: Array
    G: Array
    Ht: Array
    S: Array
    Jl: Array
    Jc: Array
    key: Array
    piv: Index


class Kernel(NamedTuple):
    """A plan as the kernel takes it, for one partition of the unknowns, with its work
    arrays (not shared between threads). ``cpl``: the buses with a constant-power load;
    ``h`` [s], ``tol`` [A]; ``nx, nu, nz``: plant states, inverter inputs, controller
    states."""

    mats: Matrices
    idx: Indices
    cpl: NDArray[np.bool_]
    nodes: Array
    h: float
    tol: float
    hermite: bool
    substeps: int
    max_iterations: int
    nx: int
    nu: int
    nz: int
    work: Work


def _dense(a: Matrix, transpose: bool = False) -> Array:
    """``a`` (or its transpose with the columns padded with zeros to a multiple of 8) as a
    C-contiguous float64 array; a sparse matrix made dense."""
    d = dense(a)
    if not transpose:
        return np.ascontiguousarray(d, dtype=np.float64)
    out = np.zeros((d.shape[1], padded(d.shape[0])))
    out[:, : d.shape[0]] = d.T
    return out


def _work(mats: Matrices, idx: Indices, n: int, s: int, nx: int, nu: int, nz: int) -> Work:
    """Work arrays for the plan's matrices and indices, ``n`` buses, ``s`` nodes."""
    m, size, nl, nc = 2 * n, s * 2 * n, idx.il.size, idx.ic.size
    e = np.empty
    return Work(
        *(e(padded(m)), e(padded(m)), e(m), e(padded(size)), e(size), e(size), e(nc), e(nc)),
        *(e(size), e(padded(size)), e(mats.DT.shape[0]), e(mats.endT.shape[0])),
        *(e(padded(nu)), e(padded(nz)), e(padded(max(nu, nz))), e(m), e(m), e(m)),
        *(e(mats.endT.shape[1]), e(nx), e(nz), e(size), e(nl), e((4, n))),
        A=np.zeros((nl, padded(nl))),  # padded rows: see lu_factor
        L=np.zeros((nl, nl)),
        UT=e((nl, nl)),
        LT=e((nl, nl)),
        G=np.zeros((nl, padded(nc))),
        Ht=e((nc, nc)),
        S=np.zeros((nc, padded(nc))),
        Jl=e((4, s * idx.bl.size)),
        Jc=e((4, s * idx.bc.size)),
        key=np.full((2, idx.bl.size), np.nan),
        piv=np.zeros(nl, dtype=np.intp),
    )


class Prepared:
    """A plan's kernels, one per partition of the unknowns, built on first use (a run or a
    segment with a load ramp needs a second)."""

    def __init__(self, plan: Plan) -> None:
        nm = plan.nm
        self.plan = plan
        self.H = _dense(nm.coupling)
        products = (plan.Av, plan.BLv, plan.D, plan.D_z, plan.F, plan.F_z, nm.known, nm.end)
        self.products = tuple(_dense(a, transpose=True) for a in (*products, self.H))
        self.kernels: dict[tuple[bool, ...], Kernel] = {}

    def kernel(self, prm: LoadParams) -> Kernel:
        """The kernel for the samples of ``prm``: the buses whose conductance or
        susceptance changes more than :data:`MAX_REDUCTIONS` times among them are solved
        at every iteration, with the constant-power ones."""
        changes = np.sum((np.diff(prm.g, axis=0) != 0) | (np.diff(prm.b, axis=0) != 0), axis=0)
        solved = tuple(bool(c) for c in self.plan.cpl | (changes > MAX_REDUCTIONS))
        if solved not in self.kernels:
            self.kernels[solved] = self._build(np.array(solved))
        return self.kernels[solved]

    def _build(self, solved: NDArray[np.bool_]) -> Kernel:
        """The kernel whose unknowns ``c`` are those of the buses ``solved``."""
        plan, nm, H = self.plan, self.plan.nm, self.H
        n, s = plan.n, nm.nodes.size
        unknown = np.arange(s * 2 * n).reshape(s, 2, n)  # node, axis, bus
        il, ic = unknown[:, :, ~solved].ravel(), unknown[:, :, solved].ravel()
        blocks = (
            np.ascontiguousarray(H[np.ix_(a, b)])
            for a, b in ((il, il), (il, ic), (ic, il), (ic, ic))
        )
        mats = Matrices(*self.products, *blocks)
        buses = np.arange(n)
        ints = (plan.sv, il, ic, buses[~solved], buses[solved])
        idx = Indices(*(np.ascontiguousarray(i, dtype=np.intp) for i in ints))
        cpl = np.ascontiguousarray(plan.cpl, dtype=np.bool_)
        nx, nu, nz = plan.nx, plan.D.shape[0], plan.F.shape[0]
        nodes = np.ascontiguousarray(nm.nodes, dtype=np.float64)
        method = (
            float(nm.h),
            float(plan.tol),
            bool(nm.hermite),
            plan.substeps,
            plan.max_iterations,
        )
        work = _work(mats, idx, n, s, nx, nu, nz)
        return Kernel(mats, idx, cpl, nodes, *method, nx, nu, nz, work)
