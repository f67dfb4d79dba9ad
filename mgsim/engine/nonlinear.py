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

The samples of a run go to the compiled kernel :mod:`mgsim.engine.cpl_kernel` when numba can
be imported (the ``fast`` extra) and :data:`NO_NUMBA_ENV` is not set, else one at a time to
the numpy version :func:`mgsim.engine.cpl_numpy.step` (the same iteration, about 30 times
slower; the results agree to round-off). numba is imported on the first run with
constant-power loads, not with this module.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from types import ModuleType
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import NDArray

import mgsim.engine.cpl_numpy as cpl_numpy
from mgsim.assembly import Model
from mgsim.engine.cpl_loads import LoadParams, load_params
from mgsim.engine.cpl_nodes import node_matrices
from mgsim.engine.limiter_law import limited_output, limited_update

if TYPE_CHECKING:
    from mgsim.engine.cpl_arrays import Prepared

Array = NDArray[np.float64]

MAX_ITERATIONS = 30
"""Newton iterations allowed per sub-interval before the run stops with an error."""

SUBSTEPS = 1
"""Sub-intervals per control sample."""

NODES = 5
"""Collocation nodes per sub-interval."""

HERMITE = True
"""Whether the load-current rate at each sub-interval start is interpolated too."""

NO_NUMBA_ENV = "MGSIM_NO_NUMBA"
"""Environment variable: set to a non-empty value other than ``0``, the numpy version runs
even where numba is installed."""

INPUT_WINDOW = 8192
"""Samples whose references and load settings :meth:`PerSamplePath.advance` computes at once
(a run comes to it in chunks)."""

USE_KERNEL = True
"""Whether to use the compiled kernel where numba imports (tests set it False)."""


@functools.cache
def _import_kernel() -> ModuleType | None:
    """:mod:`mgsim.engine.cpl_kernel`, or None where numba does not import (tried once)."""
    try:
        import mgsim.engine.cpl_kernel as compiled
    except ImportError:
        return None
    return compiled


def kernel() -> ModuleType | None:
    """:mod:`mgsim.engine.cpl_kernel`, or None where it is switched off (:data:`USE_KERNEL`,
    :data:`NO_NUMBA_ENV`) or numba does not import."""
    if not USE_KERNEL or os.environ.get(NO_NUMBA_ENV, "") not in ("", "0"):
        return None
    return _import_kernel()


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


def limited_control(model: Model) -> cpl_numpy.Control | None:
    """The limited law of a model with inverter limits as ``control(y, z) -> (u, z+)``
    (:mod:`mgsim.engine.limiter_law`); None without limits."""
    if model.limits is None or model.law.stage is None:
        return None

    def control(y: Array, z: Array) -> tuple[Array, Array]:
        out = limited_output(model, y[None], z[None])
        return out.u[0], limited_update(model, y[None], z[None], out)[0]

    return control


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
        self.control = limited_control(model)
        self._kernel: Prepared | None = None
        self._window: tuple[int, int, Array, LoadParams] | None = None

    def _run(self, X: Array, k0: int, R: Array, prm: LoadParams) -> Array:
        """States after each of the ``len(R)`` samples from ``X`` at ``k0`` (compiled where
        :func:`kernel` gives the kernel)."""
        compiled = kernel() if self.control is None else None  # limits: the numpy step
        if compiled is not None:
            if self._kernel is None:
                self._kernel = compiled.prepare(self.plan)
            states, failed = compiled.run(self._kernel, X, R, prm)
            if failed >= 0:
                raise ConvergenceError(k0 + failed)
            return cast(Array, states)
        out = np.empty((len(R), len(X)))
        for i in range(len(R)):
            X1 = cpl_numpy.step(self.plan, X, R[i], prm, i, self.control)
            if X1 is None:
                raise ConvergenceError(k0 + i)
            out[i] = X = X1
        return out

    def _inputs(self, k0: int, k1: int) -> tuple[Array, LoadParams]:
        """References [V] and load settings of the samples ``k0 .. k1 - 1``, from a window of
        :data:`INPUT_WINDOW` samples computed at once (they depend on the sample only)."""
        w = self._window
        if w is None or k0 < w[0] or k1 > w[1]:
            hi = max(k1, min(self.model.n_samples, k0 + INPUT_WINDOW))
            ks = np.arange(k0, hi)
            P, Q = self.model.loads.powers(ks)
            R = self.model.references(ks)
            w = self._window = (k0, hi, R, load_params(self.model, P, Q, R))
        a, b = k0 - w[0], k1 - w[0]
        prm = w[3]
        part = {f.name: getattr(prm, f.name)[a:b] for f in dataclasses.fields(prm)}
        return w[2][a:b], LoadParams(**part)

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
        states = self._run(X, k0, *self._inputs(k0, k1))
        lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
        return states[stored[lo:hi] - k0 - 1], states[-1]
