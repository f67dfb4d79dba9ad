"""A synchronous-reference-frame PLL per bus, sampled once per control sample.

The bus voltage ``v = (v_d, v_q)`` is given in the common frame that turns at the nominal
``omega_n``. The PLL holds its angle ``theta`` relative to that frame and a PI integrator
``xi`` [rad/s]; at every sample::

    e      = (-v_d sin theta + v_q cos theta) / |v|     (q component in the PLL frame,
                                                           amplitude normalized)
    w      = K_p e + xi                               (frequency deviation [rad/s])
    xi    += K_i T_s e
    theta += T_s w
    f      = f_n + w / (2 pi)                         [Hz]

Linearized (``e ~ phi - theta``, ``phi`` the voltage angle) it is the loop
``s^2 + K_p s + K_i`` in continuous time: ``K_i = omega_c^2`` and ``K_p = 2 zeta omega_c``
give the natural frequency ``omega_c = 2 pi bandwidth`` and the damping ``zeta``. It starts
locked: ``theta`` at the first sample's voltage angle, ``xi = 0``, so a run at rest reads
``f_n`` to round-off.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def pll_gains(bandwidth: float, damping: float) -> tuple[float, float]:
    """``(K_p [1/s], K_i [1/s^2])`` of the loop ``s^2 + K_p s + K_i`` with natural frequency
    ``2 pi bandwidth`` [Hz] and damping ``damping`` [-]."""
    wc = 2.0 * np.pi * bandwidth
    return 2.0 * damping * wc, wc * wc


@dataclass
class Pll:
    """The PLLs of ``n`` buses (state kept between calls of :meth:`advance`)."""

    K_p: float
    K_i: float
    T_s: float
    f_n: float
    theta: Array | None = None
    xi: Array = field(default_factory=lambda: np.zeros(0))

    def advance(self, v_dq: Array) -> Array:
        """The frequencies [Hz] at the samples of ``v_dq`` ``(k, n, 2)`` (any unit)."""
        k, n = v_dq.shape[:2]
        if self.theta is None:
            self.theta = np.arctan2(v_dq[0, :, 1], v_dq[0, :, 0]) if k else np.zeros(n)
            self.xi = np.zeros(n)
        out = np.empty((k, n))
        theta, xi = self.theta, self.xi
        for j in range(k):
            vd, vq = v_dq[j, :, 0], v_dq[j, :, 1]
            mag = np.hypot(vd, vq)
            e = np.divide(
                -vd * np.sin(theta) + vq * np.cos(theta), mag, out=np.zeros(n), where=mag > 0
            )
            w = self.K_p * e + xi
            xi = xi + self.K_i * self.T_s * e
            theta = theta + self.T_s * w
            out[j] = self.f_n + w / (2.0 * np.pi)
        self.theta, self.xi = theta, xi
        return out


def bus_frequency(v_dq: Array, T_s: float, f_n: float, bandwidth: float, damping: float) -> Array:
    """Every bus's PLL frequency [Hz] over a whole run of bus voltages ``(K, n, 2)``."""
    K_p, K_i = pll_gains(bandwidth, damping)
    return Pll(K_p, K_i, T_s, f_n).advance(v_dq)
