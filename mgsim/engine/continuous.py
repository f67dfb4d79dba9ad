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

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import load_terms, ref_angle, to_scaled, with_identity
from mgsim.physics.expm import expm_increment

Array = NDArray[np.float64]


def continuous_generator(model: Model, p: Array, q: Array, ref: Array) -> Array:
    """Homogeneous generator ``G~ = [[G, g], [0, 0]]`` of the continuous closed loop [SI, 1/s],
    ``d[X; 1]/dt = G~ [X; 1]``, ``(N+1, N+1)``; the arguments of
    :func:`mgsim.engine.closed_loop.closed_loop_map` (no constant-power loads)."""
    pl, law, nx = model.plant, model.law, model.plant.nx
    Y, i0 = model.loads.linear_terms(p, q, ref_angle(model, ref))
    A_cl, e, My, my = load_terms(model, Y, i0, ref)
    nz = law.nz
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
    return to_scaled(model, continuous_generator(model, p[0], q[0], ref))


def continuous_scaled_increment(model: Model, k: float, ref: Array) -> Array:
    """``exp(G~ T_s) - I``: the continuous loop over one output sample, on the scaled state,
    as an increment (what the engine advances with, :mod:`mgsim.engine.propagate`)."""
    return expm_increment(scaled_generator(model, k, ref) * model.T_s)


def continuous_scaled_map(model: Model, k: float, ref: Array) -> Array:
    """``exp(G~ T_s)``: the continuous loop over one output sample, on the scaled state."""
    return with_identity(continuous_scaled_increment(model, k, ref))
