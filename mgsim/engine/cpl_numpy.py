"""One control sample of the constant-power collocation method, written with numpy. The method
is described in :mod:`mgsim.engine.nonlinear`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.engine.cpl_loads import LoadParams, current, jacobian_blocks
from mgsim.engine.cpl_nodes import NodeMatrices

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Plan:
    """Everything one sample needs besides the state and the load settings (SI units).

    Attributes
    ----------
    nx, n
        Plant states and buses.
    sv
        Indices of ``[v_od; v_oq]`` in the plant state.
    Av, BLv
        Rows ``sv`` of the plant's ``A`` [1/s] and ``B_L`` [V/(A s)]: the bus-voltage rate.
    D, D_z, F, F_z
        The sampled control law ``u = D y + D_z z``, ``z+ = F y + F_z z``.
    nm
        The node matrices of one sub-interval.
    substeps
        Sub-intervals per control sample.
    cpl
        Buses with a constant-power load.
    tol
        Newton's stopping threshold on the largest current update [A].
    max_iterations
        Newton iterations allowed per sub-interval.
    """

    nx: int
    n: int
    sv: NDArray[np.intp]
    Av: Array
    BLv: Array
    D: Array
    D_z: Array
    F: Array
    F_z: Array
    nm: NodeMatrices
    substeps: int
    cpl: NDArray[np.bool_]
    tol: float
    max_iterations: int


def rate(plan: Plan, x: Array, w: Array, prm: LoadParams, k: int) -> Array:
    """``d i_L/dt`` [A/s] at the plant state ``x`` with load currents ``w`` (exact: the bus
    voltages do not depend on the inverter voltage directly)."""
    n = plan.n
    vdot = plan.Av @ x + plan.BLv @ w
    dd, dq, qd, qq = jacobian_blocks(x[plan.sv], prm, k, plan.cpl)
    out: Array = np.concatenate([dd * vdot[:n] + dq * vdot[n:], qd * vdot[:n] + qq * vdot[n:]])
    return out


def solve_nodes(plan: Plan, Vb: Array, W: Array, prm: LoadParams, k: int) -> Array | None:
    """Newton's method for the node currents ``W = i_L(Vb + H W)`` (shape ``(s, 2n)``) from
    the guess ``W``; None if it does not converge."""
    n, H = plan.n, plan.nm.coupling
    s = W.shape[0]
    eye = np.eye(H.shape[0])
    Hr = H.reshape(s, 2, n, H.shape[1])
    for _ in range(plan.max_iterations):
        V = (Vb + H @ W.ravel()).reshape(s, 2 * n)
        res = (W - current(V, prm, k, plan.cpl)).ravel()
        dd, dq, qd, qq = (a[..., None] for a in jacobian_blocks(V, prm, k, plan.cpl))
        JH = np.stack([dd * Hr[:, 0] + dq * Hr[:, 1], qd * Hr[:, 0] + qq * Hr[:, 1]], axis=1)
        delta = np.linalg.solve(eye - JH.reshape(H.shape), -res)
        W = W + delta.reshape(s, 2 * n)
        if bool(np.max(np.abs(delta)) <= plan.tol):
            return W
    return None


Control = Callable[[Array, Array], tuple[Array, Array]]
"""``control(y, z) -> (u, z+)``: a control law other than the plan's linear one (the limited
law of :mod:`mgsim.engine.limiter_law`)."""


def step(
    plan: Plan, X: Array, R: Array, prm: LoadParams, k: int, control: Control | None = None
) -> Array | None:
    """The closed-loop state ``[x; z]`` [SI] one sample after ``X``, with the references
    ``R`` [V] and load settings of sample ``k`` of ``prm`` (and the law ``control`` when
    given); None if Newton fails."""
    nm = plan.nm
    x, z = X[: plan.nx], X[plan.nx :]
    w = current(x[plan.sv], prm, k, plan.cpl)
    dw = rate(plan, x, w, prm, k)
    y = np.concatenate([x, w, dw, R])
    if control is None:
        u = plan.D @ y + plan.D_z @ z
        z1 = plan.F @ y + plan.F_z @ z
    else:
        u, z1 = control(y, z)
    for sub in range(plan.substeps):
        if sub and nm.hermite:
            dw = rate(plan, x, w, prm, k)
        xi = np.concatenate([x, u, w, nm.h * dw] if nm.hermite else [x, u, w])
        W = solve_nodes(plan, nm.known @ xi, w + np.outer(nm.nodes, nm.h * dw), prm, k)
        if W is None:
            return None
        x = nm.end @ np.concatenate([xi, W.ravel()])
        w = W[-1]
    return np.concatenate([x, z1])
