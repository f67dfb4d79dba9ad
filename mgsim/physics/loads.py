"""Load currents in the dq frame for the ZIP load models, SI units.

A load is sized by its power ``S = P + jQ`` [VA, three-phase] at rated voltage ``V_r`` (the
phase peak base voltage). With ``P + jQ = 3/2 v conj(i)`` (``v = v_d + j v_q``, DESIGN.md
section 3):

* constant impedance: ``i = Y v`` with ``Y = (2/3) conj(S) / V_r^2``, i.e.
  ``i_d = g v_d + b v_q``, ``i_q = g v_q - b v_d`` with ``g = 2P/(3 V_r^2)``,
  ``b = 2Q/(3 V_r^2)``. Exact for a resistor; for Q != 0 it is the quasi-static (phasor)
  admittance: the reactive element's own dynamics are neglected.
* constant current: ``i = (2/3) conj(S) / V_r * e^{j delta_ref}``, a fixed dq current whose
  phase follows the bus-voltage *reference* angle (so the load is affine in the state).
* constant power: ``i = (2/3) conj(S) / conj(v)``, nonlinear in ``v``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def admittance(p: Array, q: Array, v_rated: float) -> tuple[Array, Array]:
    """Conductance ``g`` and susceptance ``b`` [S] of a constant-impedance load.

    Parameters
    ----------
    p, q
        Active [W] and reactive [var] power at rated voltage (three-phase).
    v_rated
        Rated phase peak voltage [V].
    """
    k = 2.0 / (3.0 * v_rated**2)
    return k * np.asarray(p, dtype=float), k * np.asarray(q, dtype=float)


def constant_current(p: Array, q: Array, v_rated: float, angle: Array) -> tuple[Array, Array]:
    """dq current [A] of a constant-current load whose phase reference is ``angle`` [rad].

    The current is ``(2/3)(P - jQ)/V_r`` rotated by ``angle``, so at a bus voltage of
    ``V_r`` at ``angle`` the load draws exactly ``P + jQ``.
    """
    k = 2.0 / (3.0 * v_rated)
    re, im = k * np.asarray(p), -k * np.asarray(q)
    c, s = np.cos(angle), np.sin(angle)
    return re * c - im * s, re * s + im * c


def constant_power(p: Array, q: Array, v_d: Array, v_q: Array) -> tuple[Array, Array]:
    """dq current [A] of a constant-power load: ``i = (2/3) conj(S) / conj(v)``."""
    den = 1.5 * (v_d**2 + v_q**2)
    return (p * v_d + q * v_q) / den, (p * v_q - q * v_d) / den


def constant_power_jacobian(
    p: Array, q: Array, v_d: Array, v_q: Array
) -> tuple[Array, Array, Array, Array]:
    """Partial derivatives ``(di_d/dv_d, di_d/dv_q, di_q/dv_d, di_q/dv_q)`` [S] of
    :func:`constant_power`."""
    w = v_d**2 + v_q**2
    den = 1.5 * w**2
    a = p * v_d + q * v_q
    b = p * v_q - q * v_d
    dd = (p * w - 2.0 * v_d * a) / den
    dq = (q * w - 2.0 * v_q * a) / den
    qd = (-q * w - 2.0 * v_d * b) / den
    qq = (p * w - 2.0 * v_q * b) / den
    return dd, dq, qd, qq
