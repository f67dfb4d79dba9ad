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

from mgsim.control.base import MeasurementIndex
from mgsim.engine.closed_loop import control_output, measure, ref_angle
from mgsim.model.model import Model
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
    pl, n = model.plant, model.plant.n
    B = np.hstack([pl.net.B_u, pl.net.B_L])
    Ad, G0, G1 = foh(pl.net.A, B, model.T_s / m)
    # the inverter voltage is held over the whole sample: its sub-step response sums up
    return _Step(m, Ad, G0[:, : 2 * n], G0[:, 2 * n :], G1[:, 2 * n :])


def _advance(
    model: Model, st: _Step, x: Array, u: Array, w0: Array, load: Callable[[Array], Array]
) -> Array | None:
    sv = slice(2 * model.plant.n, 4 * model.plant.n)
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


def run_nonlinear(
    model: Model,
    X0: Array,
    stored: NDArray[np.int64],
    check: Callable[[int, int, Array], None],
    chunk: int = 512,
    substeps: int = SUBSTEPS,
) -> Array:
    """Advance the closed loop (SI state ``[x; z]``) sample by sample; return it at ``stored``.

    ``check`` is called like in :func:`mgsim.engine.linear.run_linear`, on scaled states.
    """
    law = model.law
    n, nx = model.plant.n, model.plant.nx
    mi = MeasurementIndex(nx, n)
    coarse, fine = _step_matrices(model, substeps), _step_matrices(model, 2 * substeps)
    out = np.empty((len(stored), len(X0)))
    out[0] = X0
    X, pos = X0.copy(), 1
    for a in range(0, model.n_samples, chunk):
        b = min(a + chunk, model.n_samples)
        ks = np.arange(a, b)
        P, Q = model.loads.powers(ks)
        R = model.references(ks)
        ang = ref_angle(model, R)
        start = pos
        for i, k in enumerate(ks):
            x, z = X[:nx], X[nx:]
            y = measure(model, x[None], P[i : i + 1], Q[i : i + 1], R[i : i + 1])[0]
            u = control_output(model, y[None], z[None])[0]
            w0 = y[mi.i_load]
            load = model.loads.current_at(P[i], Q[i], ang[i])
            xc = _advance(model, coarse, x, u, w0, load)
            xf = _advance(model, fine, x, u, w0, load)
            if xc is None or xf is None:
                raise ConvergenceError(int(k))
            X = np.concatenate([(4.0 * xf - xc) / 3.0, law.F @ y + law.F_z @ z])
            if pos < len(stored) and stored[pos] == k + 1:
                out[pos] = X
                pos += 1
        check(start, pos, out[start:pos] / model.scale)
    return out
