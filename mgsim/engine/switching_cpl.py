"""Constant-power loads at switch level: the load currents by collocation inside each sample.

A constant-power load draws ``i = (2/3) conj(S) v / |v|^2``: rotation equivariant, so the
same law holds for the stationary space vectors. Over a control sample the network is
linear in its state with the bridge pulses and these currents as inputs. Each CPL bus's
current is replaced by the polynomial through its values ``W_j`` at the five Gauss-Lobatto
nodes of the sample (``W_0`` from the state at the sample start). The modes' exact
responses to the Lagrange basis polynomials are closed forms in the phi-functions
(:mod:`mgsim.physics.phi`). The bus voltages at the nodes are then affine in ``W``, and
Newton's method solves ``W = i(v(W))`` at the four later nodes (the load's 2 x 2 Jacobian
per bus and node in closed form). The linear part is exact; the error is that of a
degree-4 polynomial for a load current that, at switch level, carries the ripple of the
bus voltage (docs/switching.md gives the numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.engine.stationary import ModalPlant, StationaryNetwork
from mgsim.physics import loads as ph
from mgsim.physics.phi import monomial_responses

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]
Index = NDArray[np.intp]

NODES: Array = np.array([0.0, (1 - np.sqrt(3 / 7)) / 2, 0.5, (1 + np.sqrt(3 / 7)) / 2, 1.0])
"""Gauss-Lobatto nodes on [0, 1] [-]."""

LAGRANGE: Array = np.asarray(np.linalg.inv(np.vander(NODES, increasing=True)).T, dtype=float)
"""``LAGRANGE[j, p]``: coefficient of ``s^p`` in the Lagrange polynomial of node ``j``."""

MAX_ITERATIONS = 30
"""Newton iterations per sample before the run stops."""

TOLERANCE = 1e-12
"""Newton stops when the largest residual is below this share of the largest current [-]."""


class CplConvergenceError(ArithmeticError):
    """Newton's method for the constant-power load currents did not converge."""


def basis_responses(lam: CArray, T: float, tau: Array) -> CArray:
    """Response at the instants ``tau`` [s] of each mode to each Lagrange basis polynomial
    of the sample (``T`` [s]): ``(modes, 5, instants)`` [s]."""
    monomial = monomial_responses(lam, tau, len(NODES) - 1)  # (p, m, K)
    scaled = LAGRANGE / T ** np.arange(len(NODES))[None, :]
    out: CArray = np.einsum("jp,pmk->mjk", scaled, monomial)
    return out


@dataclass(frozen=True)
class Collocation:
    """One load setting's collocation of its constant-power buses.

    Attributes
    ----------
    buses
        The constant-power buses (bus order).
    p, q
        Their powers [W, var].
    H
        Modal input of each bus's load current [V/(A s)], ``(m, nw)``.
    K0, K_later, K_real
        The voltages at nodes 1-4 of the CPL buses per unit node current [ohm]: of
        ``W_0`` ``(4, nw, nw)``; of ``W_1 .. W_4`` as one matrix on the flattened ``(node,
        bus)`` ``(4 nw, 4 nw)``; and that as real 2 x 2 blocks ``(4, nw, 2, 8 nw)``.
    end
        The modes' responses at the sample's end to each basis polynomial, ``(m, 5)``.
    """

    buses: Index
    p: Array
    q: Array
    H: CArray
    K0: CArray
    K_later: CArray
    K_real: Array
    end: CArray
    v_o: Index
    T: float
    """Length of one sub-interval [s]."""
    omega: float
    substeps: int

    def times(self, start: float) -> Array:
        """The node instants [s] of the sub-interval starting at ``start`` [s]."""
        out: Array = start + NODES * self.T
        return out


def collocation(
    plant: ModalPlant,
    network: StationaryNetwork,
    buses: Index,
    power: tuple[Array, Array],
    substeps: int,
) -> Collocation:
    """The collocation of the buses ``buses`` with powers ``power = (p, q)`` [W, var] on
    ``plant``, over ``substeps`` sub-intervals of each sample (``simulation.switching.
    load_substeps``: the load current carries the bus voltage's switching ripple, which one
    polynomial per sample follows only to about 3e-4 pu)."""
    p, q = power
    h = plant.T / substeps
    H = plant.V_inv @ network.B_L[:, buses]
    gamma = basis_responses(plant.lam, h, NODES * h)  # (m, 5, 5)
    V_o = plant.V[network.v_o[buses], :]
    K = np.einsum("bm,mji,mc->ijbc", V_o, gamma[:, :, 1:], H)  # (node, basis, bus, bus)
    nw = len(buses)
    later = K[:, 1:].transpose(0, 2, 1, 3).reshape(4 * nw, 4 * nw)  # (node bus, basis bus)
    real = np.empty((4 * nw, 2, 4 * nw, 2))
    real[:, 0, :, 0], real[:, 0, :, 1] = later.real, -later.imag
    real[:, 1, :, 0], real[:, 1, :, 1] = later.imag, later.real
    return Collocation(buses, p, q, H, K[:, 0], later, real.reshape(4, nw, 2, 8 * nw),
                       gamma[:, :, -1], network.v_o, h, plant.omega, substeps)  # fmt: skip


def currents(c: Collocation, v: CArray) -> CArray:
    """The constant-power currents [A] at bus voltages ``v`` [V] (``(..., nw)``)."""
    i_d, i_q = ph.constant_power(c.p, c.q, v.real, v.imag)
    out: CArray = i_d + 1j * i_q
    return out


def _factor(c: Collocation, v: CArray) -> Array:
    """The inverse of ``d R / d W`` (real; at most 8 x 6 unknowns) of the residual ``R = W -
    i(v(W))`` at the four later nodes, at the node voltages ``v`` ``(4, nw)``."""
    dd, dq, qd, qq = ph.constant_power_jacobian(c.p, c.q, v.real, v.imag)  # each (4, nw)
    Jf = np.stack([np.stack([dd, dq], -1), np.stack([qd, qq], -1)], -2)  # (4, nw, 2, 2)
    N = c.K_real.shape[-1]
    jac = np.eye(N) - np.einsum("ibcd,ibdn->ibcn", Jf, c.K_real).reshape(N, N)
    inverse: Array = np.linalg.inv(jac)
    return inverse


def solve(c: Collocation, v_free: CArray, inverse: Array | None = None) -> tuple[CArray, Array]:
    """The node currents ``W`` ``(5, nw)`` [A] for the bus voltages ``v_free`` ``(5, nw)``
    [V] the linear part gives at the nodes (the CPL currents left out), by a chord
    iteration on the inverse Jacobian ``inverse`` (of an earlier sub-interval; taken afresh when
    none is given or the iteration slows), and the inverse used.

    Raises
    ------
    CplConvergenceError
        If the iteration does not converge in :data:`MAX_ITERATIONS`.
    """
    nw = len(c.buses)
    W = np.empty((5, nw), dtype=np.complex128)
    W[0] = currents(c, v_free[0])
    W[1:] = W[0][None, :] * np.exp(1j * c.omega * NODES[1:] * c.T)[:, None]
    base = (v_free[1:] + np.einsum("ibc,c->ib", c.K0, W[0])).ravel()
    scale = max(float(np.abs(W[0]).max()), 1e-300)
    w = W[1:].ravel()
    last = np.inf
    for _ in range(MAX_ITERATIONS):
        v = (base + c.K_later @ w).reshape(4, nw)
        residual = w - currents(c, v).ravel()
        size = float(np.abs(residual).max())
        if size <= TOLERANCE * scale:
            W[1:] = w.reshape(4, nw)
            return W, inverse if inverse is not None else _factor(c, v)
        if inverse is None or size > 0.1 * last:
            inverse = _factor(c, v)
        last = size
        r = np.stack([residual.real, residual.imag], -1).ravel()
        step = (inverse @ r).reshape(4 * nw, 2)
        w = w - (step[:, 0] + 1j * step[:, 1])
    raise CplConvergenceError(
        f"the constant-power load currents did not converge in {MAX_ITERATIONS} iterations"
    )


def load_response(c: Collocation, W: CArray) -> CArray:
    """The modal response at the sample's end to the node currents ``W`` ``(5, nw)`` [A],
    ``(m,)``."""
    out: CArray = (c.end * (c.H @ W.T)).sum(axis=1)
    return out


def load_waveform(c: Collocation, lam: CArray, W: CArray, tau: Array) -> CArray:
    """The modal response to the node currents ``W`` at the instants ``tau`` [s] inside the
    sample, ``(instants, m)``."""
    gamma = basis_responses(lam, c.T, tau)  # (m, 5, K)
    per_basis = c.H @ W.T  # (m, 5)
    out: CArray = np.einsum("mjk,mj->km", gamma, per_basis)
    return out
