"""Carrier-based PWM of a three-phase two-level bridge with regular sampling.

Space vectors are complex, ``a = a_alpha + j a_beta`` (amplitude-invariant Clarke transform);
the common dq frame is ``a_dq = exp(-j theta) a_alphabeta`` with ``theta = omega_n t``
(docs/conventions.md). Leg ``l`` (a, b, c) switches its pole between the DC rails 0 and
``V_dc``; the bridge's space vector is ``V_dc sum_l c_l s_l`` with ``c_l = (2/3)
exp(j 2 pi l / 3)`` and ``s_l`` in {0, 1}; the common-mode part drops out of a three-wire
network.

Per carrier period ``[t_c, t_c + T_c)`` the modulator samples its reference once (regular
sampling) and compares it with a symmetric triangle whose peak is at the period's start:
leg ``l`` is on during ``[t_c + (1 - d_l) T_c / 2, t_c + (1 + d_l) T_c / 2]`` with the duty
ratio ``d_l = 1/2 + (v*_l + v_0) / V_dc`` clipped to [0, 1] (clipping is over-modulation),
``v_0 = -(max v* + min v*) / 2`` for min-max injection (space-vector equivalent) or 0 for
plain sine-triangle. Unclipped, the carrier-period mean of the bridge vector is the
reference vector exactly (the volt-second identity).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

LEG_VECTORS: CArray = np.asarray((2.0 / 3.0) * np.exp(2j * np.pi * np.arange(3) / 3.0), complex)
"""``c_l``: the space vector of leg ``l`` (a, b, c) at 1 V [-]."""


PHASES: CArray = np.asarray(np.exp(-2j * np.pi * np.arange(3) / 3.0), complex)
"""``exp(-j 2 pi l / 3)``: phase ``l`` of a space vector ``s`` is ``Re(s PHASES[l])``."""


def leg_references(v: CArray) -> Array:
    """The phase references ``v*_l = Re(v exp(-j 2 pi l / 3))`` [V] of space vectors ``v``,
    shape ``(..., 3)``."""
    out: Array = np.real(v[..., None] * PHASES)
    return out


def duty_ratios(v: CArray, v_dc: Array | float, modulation: str) -> tuple[Array, NDArray[np.bool_]]:
    """Duty ratios of the three legs for reference vectors ``v`` [V].

    Parameters
    ----------
    v
        Reference space vectors [V], any shape.
    v_dc
        DC-link voltage [V], broadcast against ``v``.
    modulation
        ``"min_max"`` or ``"sine_triangle"``.

    Returns
    -------
    tuple
        Duty ratios [-] of shape ``(..., 3)`` clipped to [0, 1], and whether each reference
        was clipped (over-modulation), shape of ``v``.
    """
    ref = leg_references(v)
    if modulation == "min_max":
        ref = ref - 0.5 * (ref.max(axis=-1) + ref.min(axis=-1))[..., None]
    d = 0.5 + ref / np.asarray(v_dc)[..., None]
    clipped: NDArray[np.bool_] = np.asarray(((d < 0.0) | (d > 1.0)).any(axis=-1))
    duty: Array = np.clip(d, 0.0, 1.0)
    return duty, clipped


@dataclass(frozen=True)
class Modulator:
    """The carriers of one control sample: ``carriers`` periods of ``T_c`` [s] each."""

    carriers: int
    T_c: float
    omega: float
    """Frame speed ``omega_n`` [rad/s]."""
    phase: float
    """Where in its period each carrier takes its angle [-]: 1/2 mid-carrier, 0 its start."""
    modulation: str

    def angles(self, theta: Array | float) -> Array:
        """The angle [rad] at which each carrier period of a sample starting at frame angle
        ``theta`` [rad] turns the command to abc, shape ``theta.shape + (carriers,)``."""
        j = np.arange(self.carriers)
        out: Array = np.asarray(theta)[..., None] + self.omega * (j + self.phase) * self.T_c
        return out

    def edges(
        self, u_dq: CArray, theta: float, v_dc: Array
    ) -> tuple[Array, Array, NDArray[np.bool_]]:
        """Switching instants over one control sample.

        Parameters
        ----------
        u_dq
            The commanded inverter voltages [V] in the common dq frame, shape ``(n,)``.
        theta
            Frame angle at the sample start [rad].
        v_dc
            DC-link voltages [V], shape ``(n,)``.

        Returns
        -------
        tuple
            ``(on, off)`` [s] from the sample start, shape ``(n, 3, carriers)`` (leg ``l`` of
            DG ``i`` is on during ``[on, off]`` in each carrier), and which DGs over-modulate
            in each carrier, shape ``(n, carriers)``.
        """
        j = np.arange(self.carriers)
        v = u_dq[:, None] * np.exp(1j * self.angles(theta))[None, :]
        d, clipped = duty_ratios(v, v_dc[:, None], self.modulation)  # (n, carriers, 3)
        start = (j * self.T_c)[None, None, :]
        half = 0.5 * self.T_c * np.moveaxis(d, -1, 1)  # (n, 3, carriers)
        return start + 0.5 * self.T_c - half, start + 0.5 * self.T_c + half, clipped


def pulse_integrals(
    lam: CArray, end: Array | float, on: Array, off: Array, start: float = 0.0
) -> CArray:
    """``integral over [on, off] clipped to [start, end] of exp(lam (end - s)) ds`` [s] per
    mode ``lam`` [1/s] and pulse, shape ``lam.shape + on.shape`` (``end`` broadcast to the
    pulse shape): the response of each mode at ``end`` to a unit input on during the pulse,
    from ``start`` on.

    Written ``exp(lam (end - b)) expm1(lam (b - a)) / lam`` with ``a, b`` the clipped edges,
    which keeps its digits for short pulses and slow modes (``lam = 0`` gives ``b - a``).
    """
    a = np.minimum(np.maximum(on, start), end)
    b = np.minimum(np.maximum(off, start), end)
    L = lam.reshape(lam.shape + (1,) * np.ndim(a))
    width = b - a
    x = L * width
    safe = np.where(L == 0, 1.0, L)
    ratio = np.where(L == 0, width + 0j, np.expm1(x) / safe)
    out: CArray = np.exp(L * (end - b)) * ratio
    return out


def dead_time_edges(
    on: Array, off: Array, current_on: Array, current_off: Array, dead_time: float
) -> tuple[Array, Array]:
    """The pulses with a dead time: a commanded rising edge is delayed by ``dead_time`` [s]
    where the phase current at it is positive (it leaves the leg: the lower diode holds
    the pole at 0), a falling edge where it is negative (the upper diode holds it at
    ``V_dc``); ``current_on`` / ``current_off`` [A] are the currents at the commanded
    edges, shaped like ``on`` / ``off``."""
    return on + dead_time * (current_on > 0), off + dead_time * (current_off < 0)
