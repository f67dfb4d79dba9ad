"""Continuous-time matrices of the averaged plant, eqs (1)-(6), in SI units.

State order used by every function here (one block per quantity, d block then q block)::

    x = [i_ad (n), i_aq (n), v_od (n), v_oq (n), i_ld (m), i_lq (m)]

with ``n`` DGs (= buses) and ``m`` lines. Inputs are the inverter voltages
``u = [v_ad (n), v_aq (n)]`` [V] and the load currents ``i_L = [i_Ld (n), i_Lq (n)]`` [A].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class NetworkMatrices:
    """``dx/dt = A x + B_u u + B_L i_L`` for the averaged network.

    Attributes
    ----------
    A
        State matrix [1/s, SI state units].
    B_u
        Input matrix of the inverter voltages [A/(V s) on the i_a rows].
    B_L
        Input matrix of the load currents [V/(A s) on the v_o rows].
    """

    A: Array
    B_u: Array
    B_L: Array


def network_matrices(
    r_f: Array,
    L_f: Array,
    C_f: Array,
    r_l: Array,
    L_l: Array,
    incidence: Array,
    omega: float,
) -> NetworkMatrices:
    """Assemble eqs (1)-(6) for any number of DGs and lines.

    Parameters
    ----------
    r_f, L_f, C_f
        Filter resistance [ohm], inductance [H] and capacitance [F] per DG, shape ``(n,)``.
    r_l, L_l
        Line resistance [ohm] and inductance [H], shape ``(m,)``.
    incidence
        Bus-by-line incidence ``E`` (+1 at the sending bus), shape ``(n, m)``: ``E @ i_l``
        is the line current leaving each bus and ``E.T @ v`` the drop along each line.
    omega
        Angular frequency of the common dq frame [rad/s].

    Returns
    -------
    NetworkMatrices
        ``A`` of shape ``(4n+2m, 4n+2m)``, ``B_u`` and ``B_L`` of shape ``(4n+2m, 2n)``.
    """
    n, m = incidence.shape
    nx = 4 * n + 2 * m
    ia_d, ia_q = np.arange(n), n + np.arange(n)
    vo_d, vo_q = 2 * n + np.arange(n), 3 * n + np.arange(n)
    il_d, il_q = 4 * n + np.arange(m), 4 * n + m + np.arange(m)
    A = np.zeros((nx, nx))
    # (1)-(2): filter inductor
    for own, other, sign, vo in ((ia_d, ia_q, 1.0, vo_d), (ia_q, ia_d, -1.0, vo_q)):
        A[own, own] = -r_f / L_f
        A[own, other] = sign * omega
        A[own, vo] = -1.0 / L_f
    # (3)-(4): filter capacitor (bus voltage)
    for own, other, sign, ia, il in ((vo_d, vo_q, 1.0, ia_d, il_d), (vo_q, vo_d, -1.0, ia_q, il_q)):
        A[own, ia] = 1.0 / C_f
        A[own, other] = sign * omega
        A[np.ix_(own, il)] = -incidence / C_f[:, None]
    # (5)-(6): lines
    for own, other, sign, vo in ((il_d, il_q, 1.0, vo_d), (il_q, il_d, -1.0, vo_q)):
        A[own, own] = -r_l / L_l
        A[own, other] = sign * omega
        A[np.ix_(own, vo)] = incidence.T / L_l[:, None]
    B_u = np.zeros((nx, 2 * n))
    B_u[ia_d, np.arange(n)] = 1.0 / L_f
    B_u[ia_q, n + np.arange(n)] = 1.0 / L_f
    B_L = np.zeros((nx, 2 * n))
    B_L[vo_d, np.arange(n)] = -1.0 / C_f
    B_L[vo_q, n + np.arange(n)] = -1.0 / C_f
    return NetworkMatrices(A=A, B_u=B_u, B_L=B_L)


def stored_energy(x: Array, L_f: Array, C_f: Array, L_l: Array, n: int, m: int) -> Array:
    """Energy stored in filter inductors, capacitors and line inductors [J].

    With the amplitude-invariant transform a three-phase inductor carrying dq current
    ``i`` stores ``3/4 L |i|^2`` (the 3/2 power factor times ``L |i|^2 / 2``).

    Parameters
    ----------
    x
        States, shape ``(4n+2m,)`` or ``(k, 4n+2m)`` [SI].
    L_f, C_f, L_l
        Filter inductance [H], capacitance [F] and line inductance [H].
    n, m
        Numbers of DGs and lines.
    """
    x = np.atleast_2d(x)
    ia2 = x[:, :n] ** 2 + x[:, n : 2 * n] ** 2
    vo2 = x[:, 2 * n : 3 * n] ** 2 + x[:, 3 * n : 4 * n] ** 2
    il2 = x[:, 4 * n : 4 * n + m] ** 2 + x[:, 4 * n + m :] ** 2
    out: Array = 0.75 * (ia2 @ L_f + vo2 @ C_f + il2 @ L_l)
    return out
