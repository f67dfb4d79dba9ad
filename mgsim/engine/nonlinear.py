"""The general path for constant-power loads: exact plant sub-steps with the load currents on
a first-order hold, iterated to self-consistency, and Richardson-extrapolated.

Each control sample ``[t_k, t_k+1)`` is split into ``m`` equal sub-steps of length ``h``.
The inverter voltage is held (ZOH) over the whole sample; over each sub-step the load
current is taken as the straight line (chord) between its values at the sub-step ends (with
the load settings of sample ``k``), the plant is advanced exactly for that input by one
augmented matrix exponential, and the end value is found by fixed-point iteration (a
contraction: a load current moves the bus voltage by about ``h / (2 C_f)`` per ampere within
a sub-step). The chord error is ``O(h^2)`` over the sample; the sample is computed with ``m``
and ``2m`` sub-steps and combined as ``(4 x_2m - x_m) / 3``, which cancels the leading term.
tests/test_engine_nonlinear.py measures the error against ``solve_ivp``; docs/engine.md gives
the numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.control.base import MeasurementIndex
from mgsim.engine.closed_loop import control_output, measure, ref_angle
from mgsim.physics.discretize import foh

Array = NDArray[np.float64]

MAX_ITERATIONS = 60
"""Fixed-point iterations allowed per sub-step before the run stops with an error."""

SUBSTEPS = 8
"""Sub-steps ``m`` of the coarse solution per control sample (the fine one uses ``2m``)."""


class ConvergenceError(ArithmeticError):
    """The per-sample load-current iteration did not converge."""

    def __init__(self, k: int) -> None:
        super().__init__(f"the constant-power load iteration did not converge at sample {k}")
        self.k = k


@dataclass(frozen=True)
class _Step:
    """Sub-step matrices: ``x+ = Ad x + Gu u + GL0 w0 + GL1 (w1 - w0)``, ``m`` per sample."""

    m: int
    Ad: Array
    Gu: Array
    GL0: Array
    GL1: Array


def _step_matrices(model: Model, m: int) -> _Step:
    pl = model.plant
    nu = pl.net.B_u.shape[1]  # inputs: the inverter voltages, then the load currents
    B = np.hstack([pl.net.B_u, pl.net.B_L])
    Ad, G0, G1 = foh(pl.net.A, B, model.T_s / m)
    # the inverter voltage is held over the whole sample: its sub-step response sums up
    return _Step(m, Ad, G0[:, :nu], G0[:, nu:], G1[:, nu:])


def _advance(
    model: Model, st: _Step, x: Array, u: Array, w0: Array, load: Callable[[Array], Array]
) -> Array | None:
    sv = model.plant.layout.span("v_od", "v_oq")
    tol = 1e-13 * model.plant.pu.i_base
    ub = st.Gu @ u
    for _ in range(st.m):
        base = st.Ad @ x + ub + (st.GL0 - st.GL1) @ w0
        w1 = w0
        for _ in range(MAX_ITERATIONS):
            x1 = base + st.GL1 @ w1
            w_new = load(x1[sv])
            done = bool(np.max(np.abs(w_new - w1)) <= tol)
            w1 = w_new
            if done:
                break
        else:
            return None
        x = base + st.GL1 @ w1
        w0 = w1
    return x


class PerSamplePath:
    """The general per-sample path of one model: constant-power loads today.

    Built once per run (the sub-step matrices); :meth:`advance` steps the SI state
    ``[x; z]`` sample by sample through one segment.
    """

    def __init__(self, model: Model, substeps: int = SUBSTEPS) -> None:
        self.model = model
        self.coarse = _step_matrices(model, substeps)
        self.fine = _step_matrices(model, 2 * substeps)

    def step(self, X: Array, k: int, p: Array, q: Array, ref: Array) -> Array:
        """The state at sample ``k + 1`` from the state ``X`` [SI] at ``k``, with the loads
        ``p, q`` [pu] and references ``ref`` [V] of sample ``k``.

        Raises
        ------
        ConvergenceError
            If the load-current iteration does not converge.
        """
        model, law = self.model, self.model.law
        mi = MeasurementIndex(model.plant.nx, model.plant.n)
        x, z = X[: model.plant.nx], X[model.plant.nx :]
        y = measure(model, x[None], p[None], q[None], ref[None])[0]
        u = control_output(model, y[None], z[None])[0]
        w0 = y[mi.i_load]
        load = model.loads.current_at(p, q, ref_angle(model, ref))
        xc = _advance(model, self.coarse, x, u, w0, load)
        xf = _advance(model, self.fine, x, u, w0, load)
        if xc is None or xf is None:
            raise ConvergenceError(int(k))
        return np.concatenate([(4.0 * xf - xc) / 3.0, law.F @ y + law.F_z @ z])

    def advance(self, X: Array, k0: int, k1: int, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the SI state from sample ``k0`` to ``k1``.

        Returns
        -------
        tuple
            The states at the stored samples in ``(k0, k1]`` and the state at ``k1``.
        """
        ks = np.arange(k0, k1)
        P, Q = self.model.loads.powers(ks)
        R = self.model.references(ks)
        lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
        out = np.empty((int(hi - lo), len(X)))
        pos = 0
        for i, k in enumerate(ks):
            X = self.step(X, int(k), P[i], Q[i], R[i])
            if pos < len(out) and stored[lo + pos] == k + 1:
                out[pos] = X
                pos += 1
        return out, X
