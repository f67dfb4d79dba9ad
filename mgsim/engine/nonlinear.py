"""The general path for constant-power loads: exponential collocation of the load currents.

Over a control sample ``[t_k, t_k+1)`` the inverter voltage is held (ZOH) and the plant is
linear in its state with the load currents of the buses as the only other input, ``dx/dt = A
x + B_u u + B_L w(t)``, ``w = i_L(v)``. The sample is split into ``substeps`` equal
sub-intervals; on each, ``w`` is replaced by the polynomial through its value (and, with
``hermite``, its rate) at the sub-interval start and its unknown values at ``nodes``
Gauss-Lobatto collocation nodes, the plant is solved exactly for that input (precomputed
maps, :mod:`mgsim.engine.cpl_nodes`), and the node values are found by Newton's method on
``W = i_L(v(W))`` (the load Jacobian is a 2 x 2 block per bus and node, in closed form). The
unknowns are the ``2n`` bus currents per node only; the linear part is exact.
tests/test_engine_nonlinear.py measures the error against ``solve_ivp``; docs/engine.md gives
the numbers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

import mgsim.engine.cpl_numpy as cpl_numpy
from mgsim.assembly import Model
from mgsim.engine.cpl_loads import LoadParams, load_params
from mgsim.engine.cpl_nodes import node_matrices

Array = NDArray[np.float64]

MAX_ITERATIONS = 30
"""Newton iterations allowed per sub-interval before the run stops with an error."""

SUBSTEPS = 1
"""Sub-intervals per control sample."""

NODES = 5
"""Collocation nodes per sub-interval."""

HERMITE = True
"""Whether the load-current rate at each sub-interval start is interpolated too."""


class ConvergenceError(ArithmeticError):
    """The per-sample load-current iteration did not converge."""

    def __init__(self, k: int) -> None:
        super().__init__(f"the constant-power load iteration did not converge at sample {k}")
        self.k = k


def plan(model: Model, substeps: int, nodes: int, hermite: bool) -> cpl_numpy.Plan:
    """The per-sample plan of ``model`` (node maps built once: the plant's ``A`` is fixed)."""
    pl, law = model.plant, model.law
    sv = np.arange(pl.nx)[pl.layout.span("v_od", "v_oq")]
    return cpl_numpy.Plan(
        nx=pl.nx,
        n=pl.n,
        sv=sv,
        Av=np.ascontiguousarray(pl.net.A[sv]),
        BLv=np.ascontiguousarray(pl.net.B_L[sv]),
        D=law.D,
        D_z=law.D_z,
        F=law.F,
        F_z=law.F_z,
        nm=node_matrices(model, substeps, nodes, hermite),
        substeps=substeps,
        cpl=np.asarray(model.loads.model == 2),
        tol=1e-13 * pl.pu.i_base,
        max_iterations=MAX_ITERATIONS,
    )


class PerSamplePath:
    """The general per-sample path of one model: constant-power loads today.

    Built once per run (the node maps); :meth:`advance` steps the SI state ``[x; z]`` sample
    by sample through one segment.
    """

    def __init__(
        self,
        model: Model,
        substeps: int = SUBSTEPS,
        nodes: int = NODES,
        hermite: bool = HERMITE,
    ) -> None:
        self.model = model
        self.plan = plan(model, substeps, nodes, hermite)

    def _run(self, X: Array, k0: int, R: Array, prm: LoadParams) -> Array:
        """States after each of the ``len(R)`` samples from ``X`` at ``k0``."""
        out = np.empty((len(R), len(X)))
        for i in range(len(R)):
            X1 = cpl_numpy.step(self.plan, X, R[i], prm, i)
            if X1 is None:
                raise ConvergenceError(k0 + i)
            out[i] = X = X1
        return out

    def step(self, X: Array, k: int, p: Array, q: Array, ref: Array) -> Array:
        """The state at sample ``k + 1`` from the state ``X`` [SI] at ``k``, with the loads
        ``p, q`` [pu] and references ``ref`` [V] of sample ``k``.

        Raises
        ------
        ConvergenceError
            If the load-current iteration does not converge.
        """
        prm = load_params(self.model, p[None], q[None], ref[None])
        state: Array = self._run(X, k, ref[None], prm)[0]
        return state

    def advance(self, X: Array, k0: int, k1: int, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the SI state from sample ``k0`` to ``k1``.

        Returns
        -------
        tuple
            The states at the stored samples in ``(k0, k1]`` and the state at ``k1``.

        Raises
        ------
        ConvergenceError
            If the load-current iteration does not converge (with the sample).
        """
        if k1 <= k0:
            return np.empty((0, len(X))), X
        ks = np.arange(k0, k1)
        P, Q = self.model.loads.powers(ks)
        R = self.model.references(ks)
        states = self._run(X, k0, R, load_params(self.model, P, Q, R))
        lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
        return states[stored[lo:hi] - k0 - 1], states[-1]
