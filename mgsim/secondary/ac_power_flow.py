"""AC power flow of the bus-voltage angles (``secondary.power_flow.kind: ac``).

Every bus holds its voltage magnitude ``V*`` (the inverters regulate it: a PV bus), the
slack bus also its angle 0. With the series line admittances ``y_k = 1 / (r_k + j x_k)``
[pu] (``x = omega L``) the bus admittance matrix is ``Y = sum_k y_k (e_f - e_t)(e_f -
e_t)^T`` (the filter capacitors are shunts: at a fixed magnitude they draw no active power),
and the active power injected at bus ``i`` is

    ``P_i = V_i sum_j V_j (G_ij cos(d_i - d_j) + B_ij sin(d_i - d_j))``    [pu].

Newton's method solves ``P_i(d) = P_i*`` at every bus but the slack, from the DC power
flow's angles (:func:`mgsim.secondary.power_flow.dc_power_flow`), the Jacobian
``dP_i/dd_j = V_i V_j (G_ij sin d_ij - B_ij cos d_ij)``, ``dP_i/dd_i = -Q_i - B_ii V_i^2``.
Unlike the DC flow it accounts for the lines' resistance and the angles' sines: at the
resulting operating point every DG but the slack delivers exactly its reference, the slack
the rest and the losses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.errors import SteadyStateError
from mgsim.secondary.power_flow import dc_power_flow

Array = NDArray[np.float64]

MAX_ITERATIONS = 30
"""Newton iterations before the power flow is declared not converged."""

TOLERANCE = 1e-12
"""Largest active-power mismatch accepted [pu]."""


class PowerFlowError(SteadyStateError):
    """The AC power flow found no solution (a run reports it as it reports a steady state
    not found)."""


def bus_admittance(
    n: int, line_from: NDArray[np.intp], line_to: NDArray[np.intp], r_pu: Array, x_pu: Array
) -> NDArray[np.complex128]:
    """``Y`` [pu] of the series lines (no shunts), ``(n, n)``."""
    y = 1.0 / (np.asarray(r_pu) + 1j * np.asarray(x_pu))
    Y = np.zeros((n, n), dtype=np.complex128)
    np.add.at(Y, (line_from, line_from), y)
    np.add.at(Y, (line_to, line_to), y)
    np.add.at(Y, (line_from, line_to), -y)
    np.add.at(Y, (line_to, line_from), -y)
    return Y


def injections(Y: NDArray[np.complex128], v_mag: Array, delta: Array) -> tuple[Array, Array]:
    """``(P, Q)`` [pu] injected at each bus for magnitudes ``v_mag`` and angles ``delta``."""
    v = v_mag * np.exp(1j * delta)
    s = v * np.conj(Y @ v)
    return s.real, s.imag


def ac_power_flow(
    p_injection: Array,
    line_from: NDArray[np.intp],
    line_to: NDArray[np.intp],
    r_pu: Array,
    x_pu: Array,
    slack: int,
    v_mag: Array,
) -> Array:
    """Bus voltage angles [rad] of the AC power flow, zero at the slack.

    Parameters
    ----------
    p_injection
        ``(n,)`` net active power injected at each bus, generation minus load [pu]; the
        slack's entry is not used (it balances the rest and the losses).
    line_from, line_to
        ``(m,)`` bus index at each line's ends.
    r_pu, x_pu
        ``(m,)`` series resistance and reactance of each line [pu of z_base].
    slack
        Index of the slack bus.
    v_mag
        ``(n,)`` voltage magnitudes held at the buses [pu].

    Raises
    ------
    PowerFlowError
        If Newton's method does not reach :data:`TOLERANCE` in :data:`MAX_ITERATIONS`
        (the injections are beyond what the lines carry, or the start is too far).
    """
    n = len(p_injection)
    f = np.asarray(line_from, dtype=np.intp)
    t = np.asarray(line_to, dtype=np.intp)
    b = np.asarray(x_pu) / (np.asarray(r_pu) ** 2 + np.asarray(x_pu) ** 2)
    delta = dc_power_flow(p_injection, f, t, b, slack, v_mag=v_mag)
    if n == 1:
        return delta
    Y = bus_admittance(n, f, t, r_pu, x_pu)
    G, B = Y.real, Y.imag
    keep = np.arange(n) != slack
    mismatch = np.inf
    for _ in range(MAX_ITERATIONS):
        P, Q = injections(Y, v_mag, delta)
        error = (p_injection - P)[keep]
        mismatch = float(np.max(np.abs(error)))
        if mismatch <= TOLERANCE:
            return delta
        d = delta[:, None] - delta[None, :]
        jac = np.outer(v_mag, v_mag) * (G * np.sin(d) - B * np.cos(d))
        jac[np.diag_indices(n)] = -Q - np.diag(B) * v_mag**2
        delta = delta.copy()
        delta[keep] += np.linalg.solve(jac[np.ix_(keep, keep)], error)
    raise PowerFlowError(
        f"the AC power flow did not converge (active-power mismatch {mismatch:.3g} pu after "
        f"{MAX_ITERATIONS} iterations): the generation references ask more than the lines "
        "carry; use secondary.power_flow.kind 'dc' or lower the loads"
    )
