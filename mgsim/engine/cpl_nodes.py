"""Node matrices of the collocation method for constant-power loads (:mod:`mgsim.engine.nonlinear`).

Over one sub-interval ``[0, h]`` of a control sample the plant is ``dx/dt = A x + B_u u +
B_L w(t)`` with the inverter voltage ``u`` held and ``w`` the load currents of all buses. The
load current is replaced by the polynomial ``p(tau)`` (``tau = t / h``) that interpolates its
known value ``w_0`` at ``tau = 0`` (and, with ``hermite``, its known rate ``h dw/dt``) and the
unknown values ``W_j`` at the collocation nodes ``c_1 < ... < c_s = 1`` (Gauss-Lobatto points
of ``[0, 1]`` without 0). For that input the plant is solved exactly: every quantity needed is
a linear map of ``[x; u; w_0; (h dw_0); W_1 .. W_s]``, from one augmented matrix exponential
per node (the responses of ``A`` to the monomials ``tau^j``, converted to the interpolation
conditions). The maps are built once per run: ``A`` is the bare plant's, fixed.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.physics.expm import expm

Array = NDArray[np.float64]


def lobatto_nodes(s: int) -> Array:
    """The ``s`` Gauss-Lobatto nodes of ``[0, 1]`` after 0 (the last is 1), shape ``(s,)``.

    The ``s + 1`` Lobatto points are 0, 1 and the roots of ``P'_s`` (Legendre) mapped to
    ``[0, 1]``; ``s = 1`` gives the chord (trapezoidal) node ``{1}``.
    """
    if s < 1:
        raise ValueError(f"at least one collocation node is needed, got {s}")
    inner = np.polynomial.legendre.Legendre.basis(s).deriv().roots() if s > 1 else np.array([])
    out: Array = np.concatenate([(np.sort(np.real(inner)) + 1.0) / 2.0, [1.0]])
    return out


@dataclass(frozen=True)
class NodeMatrices:
    """The linear maps of one sub-interval (SI units).

    Attributes
    ----------
    nodes
        Collocation nodes ``c_1 .. c_s`` [-] in ``(0, 1]``.
    h
        Sub-interval length [s].
    hermite
        Whether the rate ``h dw_0/dt`` at ``tau = 0`` is an interpolation condition.
    known
        ``(s 2n, nx + nu + nk 2n)``: node bus voltages ``[v_d; v_q]`` [V] of node ``i`` in
        rows ``i 2n .. (i+1) 2n`` from ``xi = [x; u; w_0; (h dw_0)]`` (``nk`` = 1 or 2).
    coupling
        ``(s 2n, s 2n)`` [V/A]: node bus voltages from the node currents ``W``.
    end
        ``(nx, nx + nu + nk 2n + s 2n)``: the plant state at ``tau = 1`` from ``[xi; W]``.
    """

    nodes: Array
    h: float
    hermite: bool
    known: Array
    coupling: Array
    end: Array


def _conditions(nodes: Array, hermite: bool) -> Array:
    """``C`` with monomial coefficients ``a = C @ [w_0; (h dw_0); W_1 .. W_s]`` of the
    interpolant ``p(tau) = sum_j a_j tau^j`` (one row per power, one column per condition)."""
    deg = len(nodes) + (1 if hermite else 0)
    powers = np.arange(deg + 1)
    rows = [np.where(powers == 0, 1.0, 0.0)]
    if hermite:
        rows.append(np.where(powers == 1, 1.0, 0.0))
    rows.extend(nodes[i] ** powers for i in range(len(nodes)))
    out: Array = np.linalg.inv(np.array(rows))
    return out


def _responses(model: Model, h: float, c: float, deg: int) -> tuple[Array, Array, list[Array]]:
    """``(E, F, [Gamma_j])`` at ``tau = c``: ``exp(A c h)``, the held-input response
    ``int_0^{ch} exp(A s) ds B_u`` and ``Gamma_j = int_0^{ch} exp(A (ch - t)) B_L (t/h)^j dt``,
    ``j = 0 .. deg``, from one augmented exponential (a chain of integrators in ``tau``)."""
    net = model.plant.net
    nx, nu, nw = net.B_u.shape[0], net.B_u.shape[1], net.B_L.shape[1]
    size = nx + nu + (deg + 1) * nw
    M = np.zeros((size, size))
    M[:nx, :nx] = net.A * h
    M[:nx, nx : nx + nu] = net.B_u * h
    M[:nx, nx + nu : nx + nu + nw] = net.B_L * h
    for j in range(deg):
        a = nx + nu + j * nw
        M[a : a + nw, a + nw : a + 2 * nw] = np.eye(nw)
    ex = expm(M * c)
    gam = [
        ex[:nx, nx + nu + j * nw : nx + nu + (j + 1) * nw] * factorial(j) for j in range(deg + 1)
    ]
    return ex[:nx, :nx], ex[:nx, nx : nx + nu], gam


def _condition_maps(model: Model, h: float, c: float, C: Array) -> tuple[Array, Array, Array]:
    """``(E, F, G)`` at ``tau = c`` with ``G`` of shape ``(nx, n_cond nw)``: the response to
    each interpolation condition (columns of condition ``l`` in block ``l``)."""
    E, F, gam = _responses(model, h, c, C.shape[0] - 1)
    G = np.hstack([sum(gam[j] * C[j, col] for j in range(C.shape[0])) for col in range(C.shape[1])])
    return E, F, np.asarray(G, dtype=np.float64)


def node_matrices(model: Model, substeps: int, nodes: int, hermite: bool) -> NodeMatrices:
    """The maps of one of ``substeps`` equal sub-intervals of a control sample with ``nodes``
    Lobatto collocation nodes (see the module docstring).

    Parameters
    ----------
    model
        The model (its plant's ``A``, ``B_u``, ``B_L``; the loads are inputs).
    substeps
        Sub-intervals per control sample.
    nodes
        Collocation nodes per sub-interval.
    hermite
        Whether the load-current rate at the sub-interval start is interpolated too.
    """
    h = model.T_s / substeps
    c = lobatto_nodes(nodes)
    C = _conditions(c, hermite)
    nk = 2 if hermite else 1
    nw = model.plant.net.B_L.shape[1]
    sv = model.plant.layout.span("v_od", "v_oq")
    known_rows, coupling_rows = [], []
    for ci in c:
        E, F, G = _condition_maps(model, h, float(ci), C)
        known_rows.append(np.hstack([E, F, G[:, : nk * nw]])[sv])
        coupling_rows.append(G[:, nk * nw :][sv])
    E, F, G = _condition_maps(model, h, 1.0, C)
    return NodeMatrices(
        nodes=c,
        h=h,
        hermite=hermite,
        known=np.vstack(known_rows),
        coupling=np.vstack(coupling_rows),
        end=np.hstack([E, F, G]),
    )
