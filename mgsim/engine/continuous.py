"""Continuous-time control: the primary control law applied without sampling.

With ``simulation.control: continuous`` the control law of :mod:`mgsim.control.base` acts at
every instant instead of once per ``T_s``::

    u(t)  = D y(t) + D_z z(t)
    dz/dt = (F y(t) + (F_z - I) z(t)) / T_s

(the discrete state update ``z_{k+1} = F y_k + F_z z_k`` read as a forward-Euler step of this
ODE: PI integrators integrate exactly, the backward-difference memory ``i*_{k-1}`` becomes a
first-order filter of ``i*`` with time constant ``T_s``, so ``(i* - z)/T_s`` is a filtered
derivative). With linear loads (constant impedance or constant current) the measurements are
affine in the plant state, so between breakpoints the closed loop is the LTI system
``dX/dt = G X + g``; it is advanced exactly, one matrix exponential per distinct segment,
sampled on the ``T_s`` grid for storage (``T_s`` is then only the output grid). Load ramps
follow the same per-sample staircase as in the sampled engine, their per-sample maps taken
from a Chebyshev interpolant exactly as :mod:`mgsim.engine.linear` does.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from mgsim.control.base import MeasurementIndex
from mgsim.engine.closed_loop import ref_angle
from mgsim.engine.linear import segments
from mgsim.engine.propagate import advance_constant, advance_varying, chebyshev_family
from mgsim.model.model import Model

Array = NDArray[np.float64]


def continuous_generator(model: Model, p: Array, q: Array, ref: Array) -> Array:
    """Homogeneous generator ``G~ = [[G, g], [0, 0]]`` of the continuous closed loop [SI, 1/s].

    Parameters
    ----------
    model
        A model without constant-power loads.
    p, q
        Load settings [pu], shape ``(n,)``.
    ref
        References ``[v_d*; v_q*]`` [V], shape ``(2n,)``.

    Returns
    -------
    NDArray
        ``(N+1, N+1)`` with ``N = nx + nz``: ``d[X; 1]/dt = G~ [X; 1]``.
    """
    pl, law, n, nx = model.plant, model.law, model.plant.n, model.plant.nx
    Y, i0 = model.loads.linear_terms(p, q, ref_angle(model, ref))
    mi = MeasurementIndex(nx, n)
    nz = law.nz
    S_v = np.zeros((2 * n, nx))
    S_v[:, 2 * n : 4 * n] = np.eye(2 * n)
    Yx = Y @ S_v
    A_cl = pl.net.A + pl.net.B_L @ Yx
    e = pl.net.B_L @ i0
    My = np.zeros((mi.size, nx))
    my = np.zeros(mi.size)
    My[mi.x] = np.eye(nx)
    My[mi.i_load] = Yx
    My[mi.di_load] = Yx @ A_cl  # v does not depend on u directly: exact rate
    my[mi.i_load] = i0
    my[mi.di_load] = Yx @ e
    my[mi.ref] = ref
    N = nx + nz
    G = np.zeros((N + 1, N + 1))
    G[:nx, :nx] = A_cl + pl.net.B_u @ law.D @ My
    G[:nx, nx:N] = pl.net.B_u @ law.D_z
    G[:nx, N] = pl.net.B_u @ (law.D @ my) + e
    G[nx:N, :nx] = law.F @ My / model.T_s
    G[nx:N, nx:N] = (law.F_z - np.eye(nz)) / model.T_s
    G[nx:N, N] = law.F @ my / model.T_s
    return G


def scaled_generator(model: Model, k: float, ref: Array) -> Array:
    """``G~`` on the per-unit scaled state for the loads at (fractional) sample ``k``."""
    p, q = model.loads.powers(np.array([k]))
    G = continuous_generator(model, p[0], q[0], ref)
    sc = np.append(model.scale, 1.0)
    out: Array = G * (sc[None, :] / sc[:, None])
    return out


def continuous_scaled_map(model: Model, k: float, ref: Array) -> Array:
    """``exp(G~ T_s)``: the continuous loop over one output sample, on the scaled state."""
    out: Array = scipy.linalg.expm(scaled_generator(model, k, ref) * model.T_s)
    return out


def run_continuous(
    model: Model,
    X0: Array,
    stored: NDArray[np.int64],
    check: Callable[[int, int, Array], None],
) -> Array:
    """Advance the scaled state of the continuous closed loop; same contract as
    :func:`mgsim.engine.linear.run_linear` (returns the scaled ``X`` at ``stored``)."""
    if model.loads.nonlinear:
        raise ValueError("continuous control is not available with constant-power loads")
    out = np.empty((len(stored), len(X0) + 1))
    out[0] = np.append(X0, 1.0)
    X = out[0]
    pos = 1
    for k0, k1, ramp in segments(model):
        ref = model.references(np.array([k0]))[0]
        if not ramp:
            phi = continuous_scaled_map(model, k0, ref)
            N = phi.shape[0] - 1
            try:
                xs = np.linalg.solve(np.eye(N) - phi[:N, :N], phi[:N, N])
            except np.linalg.LinAlgError:
                rec, X = advance_constant(phi, X, k0, k1, stored)
            else:
                rec, dX = advance_constant(phi[:N, :N], X[:N] - xs, k0, k1, stored)
                rec = np.hstack([rec + xs, np.ones((len(rec), 1))])
                X = np.append(dX + xs, 1.0)
        else:

            def node_map(s: float, k0: int = k0, k1: int = k1, ref: Array = ref) -> Array:
                return continuous_scaled_map(model, k0 + s * (k1 - k0), ref)

            family = chebyshev_family(node_map)

            def maps(
                a: int,
                b: int,
                k0: int = k0,
                k1: int = k1,
                family: Callable[[Array], Array] = family,
            ) -> Array:
                return family((np.arange(a, b) - k0) / (k1 - k0))

            rec, X = advance_varying(maps, X, k0, k1, stored)
        out[pos : pos + len(rec)] = rec
        check(pos, pos + len(rec), rec[:, :-1])
        pos += len(rec)
    return out[:, :-1]
