"""DC power flow and the dq voltage references of eq (7).

Per-unit conventions (DESIGN.md section 3): with the amplitude-invariant Park transform a bus
voltage ``v_od + j v_oq = V e^{j delta}`` has magnitude ``V`` in pu of the phase peak base, and
the active power a line ``k`` from bus ``f`` to bus ``t`` carries out of ``f`` is, exactly for a
lossless line (``r = 0``, ``b = 1/x``),

    ``P_k = V_f V_t b_k sin(delta_f - delta_t)``        [pu of s_base].

The DC power flow linearises this for small angle differences,

    ``P_k = V_f V_t b_k (delta_f - delta_t)``,

and neglects losses and reactive power. With the voltage magnitudes fixed (``v_mag``, ones by
default: the textbook DC power flow) the injections are linear in the angles,
``P = B delta`` with ``B = E diag(V_f V_t b) E^T`` (``E`` the bus-line incidence matrix).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.graph import is_connected

LineModel = Literal["reactance_only", "susceptance"]
"""Branch weight of the DC power flow: ``1/x`` or ``x/(r^2 + x^2)``."""


def branch_susceptance(
    r_pu: NDArray[np.float64], x_pu: NDArray[np.float64], line_model: LineModel
) -> NDArray[np.float64]:
    """Branch weights ``b`` of the DC power flow.

    Parameters
    ----------
    r_pu
        ``(m,)`` series resistance of each line [pu of z_base].
    x_pu
        ``(m,)`` series reactance ``omega L`` of each line [pu of z_base], positive.
    line_model
        ``"reactance_only"``: ``b = 1 / x`` (resistance ignored, the classic DC power flow).
        ``"susceptance"``: ``b = x / (r^2 + x^2) = -Im(1 / (r + j x))``, the series susceptance.

    Returns
    -------
    NDArray
        ``(m,)`` branch weights [pu, i.e. 1/pu of z_base].

    Raises
    ------
    ValueError
        If the shapes differ, a reactance is not positive, a resistance is negative, or
        ``line_model`` is unknown.
    """
    r = np.asarray(r_pu, dtype=np.float64)
    x = np.asarray(x_pu, dtype=np.float64)
    if r.shape != x.shape:
        raise ValueError(f"r_pu of shape {r.shape} and x_pu of shape {x.shape} differ")
    if np.any(~(x > 0)):
        raise ValueError("every line reactance must be positive")
    if np.any(~(r >= 0)):
        raise ValueError("line resistances must be non-negative")
    b: NDArray[np.float64]
    if line_model == "reactance_only":
        b = 1.0 / x
    elif line_model == "susceptance":
        b = x / (r**2 + x**2)
    else:
        raise ValueError(f"unknown line model {line_model!r}")
    return b


def _branch_weights(
    n: int,
    line_from: NDArray[np.intp],
    line_to: NDArray[np.intp],
    b: NDArray[np.float64],
    v_mag: NDArray[np.float64] | None,
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """Check the line data and return ``(from, to, V_f V_t b)`` per line."""
    f = np.asarray(line_from, dtype=np.intp)
    t = np.asarray(line_to, dtype=np.intp)
    bb = np.asarray(b, dtype=float)
    if not (f.shape == t.shape == bb.shape) or f.ndim != 1:
        raise ValueError("line_from, line_to and b must be 1-D arrays of the same length")
    if f.size and (min(f.min(), t.min()) < 0 or max(f.max(), t.max()) >= n):
        raise ValueError(f"line end indices must lie in 0..{n - 1}")
    if np.any(~(bb > 0)):
        raise ValueError("every branch weight b must be positive")
    v = np.ones(n) if v_mag is None else np.asarray(v_mag, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"v_mag must have shape ({n},), got {v.shape}")
    if np.any(~(v > 0)):
        raise ValueError("voltage magnitudes must be positive")
    return f, t, bb * v[f] * v[t]


def dc_power_flow(
    p_injection: NDArray[np.float64],
    line_from: NDArray[np.intp],
    line_to: NDArray[np.intp],
    b: NDArray[np.float64],
    slack: int,
    v_mag: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Bus voltage angles of the DC power flow, with ``delta[slack] = 0``.

    Solves ``sum_{lines k at i} +-V_f V_t b_k (delta_f - delta_t) = P_i`` at every bus except
    the slack (the reduced ``B`` matrix). The slack's own injection is whatever balances the
    others, so it absorbs any mismatch ``sum(p_injection) != 0`` (e.g. the estimated losses);
    its entry of ``p_injection`` is not used.

    Parameters
    ----------
    p_injection
        ``(n,)`` net active power injected at each bus, generation minus load [pu of s_base].
    line_from, line_to
        ``(m,)`` bus index at the sending and receiving end of each line [-].
    b
        ``(m,)`` positive branch weights [pu], see :func:`branch_susceptance`.
    slack
        Index of the slack bus (angle reference) [-].
    v_mag
        ``(n,)`` bus voltage magnitudes used in the products ``V_f V_t b`` [pu of the phase
        peak base]; ``None`` means all ones (the textbook DC power flow).

    Returns
    -------
    NDArray
        ``(n,)`` bus voltage angles [rad], zero at the slack.

    Raises
    ------
    ValueError
        If shapes or indices are inconsistent, a weight or magnitude is not positive, or some
        bus is not connected to the slack through lines.
    """
    p = np.asarray(p_injection, dtype=float)
    if p.ndim != 1:
        raise ValueError(f"p_injection must be 1-D, got shape {p.shape}")
    n = p.shape[0]
    if not 0 <= slack < n:
        raise ValueError(f"slack index {slack} is not a bus index (0..{n - 1})")
    f, t, y = _branch_weights(n, line_from, line_to, b, v_mag)
    if not is_connected(set(range(n)), zip(f.tolist(), t.tolist(), strict=True)):
        raise ValueError("every bus must be connected to the slack through lines")
    bmat = np.zeros((n, n))
    np.add.at(bmat, (f, f), y)
    np.add.at(bmat, (t, t), y)
    np.add.at(bmat, (f, t), -y)
    np.add.at(bmat, (t, f), -y)
    keep = np.arange(n) != slack
    delta = np.zeros(n)
    if n > 1:
        delta[keep] = np.linalg.solve(bmat[np.ix_(keep, keep)], p[keep])
    return delta


def dc_line_flows(
    delta: NDArray[np.float64],
    line_from: NDArray[np.intp],
    line_to: NDArray[np.intp],
    b: NDArray[np.float64],
    v_mag: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Active power on each line in the DC approximation, ``V_f V_t b (delta_f - delta_t)``.

    Parameters
    ----------
    delta
        ``(n,)`` bus voltage angles [rad].
    line_from, line_to
        ``(m,)`` bus index at the sending and receiving end of each line [-].
    b
        ``(m,)`` positive branch weights [pu].
    v_mag
        ``(n,)`` bus voltage magnitudes [pu]; ``None`` means all ones.

    Returns
    -------
    NDArray
        ``(m,)`` active power leaving the sending bus of each line [pu of s_base].
    """
    d = np.asarray(delta, dtype=float)
    f, t, y = _branch_weights(d.shape[0], line_from, line_to, b, v_mag)
    flows: NDArray[np.float64] = y * (d[f] - d[t])
    return flows


def voltage_references(
    v_set: NDArray[np.float64], delta: NDArray[np.float64]
) -> NDArray[np.float64]:
    """dq bus-voltage references of eq (7): ``v_od* = V* cos(delta*)``, ``v_oq* = V* sin(delta*)``.

    The second line of the printed eq (7) repeats ``v_od``; it must be ``v_oq`` (a typo).

    Parameters
    ----------
    v_set
        ``(n,)`` voltage magnitude setpoints ``V*`` [pu of the phase peak base].
    delta
        ``(n,)`` phase-angle references ``delta*`` [rad].

    Returns
    -------
    NDArray
        ``(n, 2)`` references, column 0 ``v_od*`` and column 1 ``v_oq*`` [pu of the phase peak
        base].
    """
    v = np.asarray(v_set, dtype=float)
    d = np.asarray(delta, dtype=float)
    if v.shape != d.shape or v.ndim != 1:
        raise ValueError(f"v_set of shape {v.shape} and delta of shape {d.shape} differ")
    return np.column_stack((v * np.cos(d), v * np.sin(d)))
