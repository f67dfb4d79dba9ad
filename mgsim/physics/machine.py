"""The synchronous machine: Sauer-Pai sixth order with stator fluxes, and the two-axis model.

Machine per unit on the machine's own base (rated power, phase-peak voltage), generator
convention (stator current out of the machine), rotor ``dq`` frame with the q axis leading
the d axis (P. W. Sauer and M. A. Pai, *Power System Dynamics and Stability*, 1998, eqs
3.148-3.156 and 6.110; F. Milano, *Power System Modelling and Scripting*, 2010, eqs 15.6-15.15).

**Sixth order** (:class:`SixthOrder`, eight states ``[psi_d, psi_q, e'_q, e'_d, psi''_d,
psi''_q, delta, omega]``)::

    dpsi_d/dt   = W_b (r_a i_d + omega psi_q + v_d)
    dpsi_q/dt   = W_b (r_a i_q - omega psi_d + v_q)
    T'_d0 de'_q/dt  = -e'_q - (x_d - x'_d) (g_d1 i_d - g_d2 (psi''_d - e'_q)) + v_f
    T'_q0 de'_d/dt  = -e'_d + (x_q - x'_q) (g_q1 i_q - g_q2 (psi''_q + e'_d))
    T''_d0 dpsi''_d/dt = -psi''_d + e'_q - (x'_d - x_l) i_d
    T''_q0 dpsi''_q/dt = -psi''_q - e'_d - (x'_q - x_l) i_q
    i_d = (g_d1 e'_q + (1 - g_d1) psi''_d - psi_d) / x''_d
    i_q = (-g_q1 e'_d + (1 - g_q1) psi''_q - psi_q) / x''_q
    g_d1 = (x''_d - x_l) / (x'_d - x_l),  g_d2 = (1 - g_d1) / (x'_d - x_l)   (q likewise)

The stator keeps its flux dynamics: mgsim's network is dynamic, and an algebraic stator
against kHz network modes would be an algebraic loop. The q-axis rotor equation uses
``g_q2``, as Sauer and Pai write it (an implementation that reuses ``g_d2`` there is right only
when the d and q transient data coincide).

**Two-axis** (:class:`TwoAxis`, four states ``[e'_q, e'_d, delta, omega]``), the lower-order
option for comparison: the rotor's transient equations with ``g_d1 = g_q1 = 1`` and an
algebraic stator behind the transient reactances, ``v_d = e'_d - r_a i_d + x'_q i_q``,
``v_q = e'_q - r_a i_q - x'_d i_d``.

Both share the shaft, ``ddelta/dt = W_b (omega - 1)``, ``2 H domega/dt = tau_m - tau_e -
D (omega - 1)``, with ``tau_e = psi_d i_q - psi_q i_d`` (two-axis: ``(v_q + r_a i_q) i_q +
(v_d + r_a i_d) i_d``). The machine meets the common frame, which turns at the nominal
frequency, through its rotor angle: ``v_d + j v_q = (v_D + j v_Q) exp(-j (delta - pi/2))``
(:func:`to_machine`), and the stator current turns back the same way (:func:`to_common`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class MachineData:
    """Per-unit data of a synchronous machine on its own base.

    Attributes
    ----------
    H
        Inertia constant [s] (stored energy at rated speed over rated power).
    D
        Damping [pu torque per pu speed].
    r_a
        Stator resistance [pu].
    x_l
        Stator leakage reactance [pu].
    x_d, x_q
        Synchronous reactances [pu].
    x_d_t, x_q_t
        Transient reactances ``x'_d``, ``x'_q`` [pu].
    x_d_st, x_q_st
        Sub-transient reactances ``x''_d``, ``x''_q`` [pu].
    T_d0_t, T_q0_t
        Open-circuit transient time constants ``T'_d0``, ``T'_q0`` [s].
    T_d0_st, T_q0_st
        Open-circuit sub-transient time constants ``T''_d0``, ``T''_q0`` [s].
    omega_b
        Base (nominal) angular frequency [rad/s].
    """

    H: float
    D: float
    r_a: float
    x_l: float
    x_d: float
    x_q: float
    x_d_t: float
    x_q_t: float
    x_d_st: float
    x_q_st: float
    T_d0_t: float
    T_q0_t: float
    T_d0_st: float
    T_q0_st: float
    omega_b: float = 2 * math.pi * 60

    @property
    def gammas(self) -> tuple[float, float, float, float]:
        """``(g_d1, g_d2, g_q1, g_q2)`` of the module docstring."""
        g_d1 = (self.x_d_st - self.x_l) / (self.x_d_t - self.x_l)
        g_q1 = (self.x_q_st - self.x_l) / (self.x_q_t - self.x_l)
        return (
            g_d1,
            (1 - g_d1) / (self.x_d_t - self.x_l),
            g_q1,
            (1 - g_q1) / (self.x_q_t - self.x_l),
        )


def data_problems(m: MachineData) -> list[tuple[str, str]]:
    """What is inconsistent in machine data: ``(field, message)`` pairs (empty: usable).

    The reactances must fall ``x_d >= x'_d > x''_d > x_l >= 0`` (q likewise), time
    constants and the inertia be positive, resistance and damping non-negative, and the
    sub-transient time constants shorter than the transient ones.
    """
    out: list[tuple[str, str]] = []
    for name in ("H", "T_d0_t", "T_q0_t", "T_d0_st", "T_q0_st", "omega_b"):
        if not getattr(m, name) > 0:
            out.append((name, f"must be positive, got {getattr(m, name)}"))
    for name in ("r_a", "D", "x_l"):
        if getattr(m, name) < 0:
            out.append((name, f"must not be negative, got {getattr(m, name)}"))
    for axis in ("d", "q"):
        x, xt, xst = (getattr(m, f"x_{axis}{s}") for s in ("", "_t", "_st"))
        if not xt <= x:
            out.append((f"x_{axis}_t", f"x'_{axis} = {xt} exceeds x_{axis} = {x}"))
        if not xst < xt:
            out.append((f"x_{axis}_st", f"x''_{axis} = {xst} must be below x'_{axis} = {xt}"))
        if not m.x_l < xst:
            out.append(("x_l", f"x_l = {m.x_l} must be below x''_{axis} = {xst}"))
        t, tst = getattr(m, f"T_{axis}0_t"), getattr(m, f"T_{axis}0_st")
        if tst > 0 and t > 0 and not tst < t:
            out.append((f"T_{axis}0_st", f"T''_{axis}0 = {tst} s must be below T'_{axis}0 = {t} s"))
    return out


def to_machine(v: complex | ComplexArray, delta: float | Array) -> ComplexArray:
    """A common-frame phasor ``v_D + j v_Q`` in the rotor frame: ``v e^{-j (delta - pi/2)}``."""
    out: ComplexArray = v * np.exp(-1j * (np.asarray(delta) - math.pi / 2))
    return out


def to_common(i: complex | ComplexArray, delta: float | Array) -> ComplexArray:
    """A rotor-frame phasor ``i_d + j i_q`` in the common frame: ``i e^{j (delta - pi/2)}``."""
    out: ComplexArray = i * np.exp(1j * (np.asarray(delta) - math.pi / 2))
    return out


def _shaft(m: MachineData, omega: Array, tau_m: Array, tau_e: Array) -> tuple[Array, Array]:
    """``(ddelta/dt, domega/dt)`` [rad/s, pu/s] of the shaft."""
    return m.omega_b * (omega - 1.0), (tau_m - tau_e - m.D * (omega - 1.0)) / (2.0 * m.H)


def _sixth_order_rotor(
    m: MachineData, r: Array, i_d: Array, i_q: Array, v_f: Array, tau_m: Array
) -> tuple[Array, Array, Array, Array, Array]:
    """The sixth-order rotor and shaft at the rotor states ``r = [e'_q, e'_d, psi''_d,
    psi''_q, delta, omega]`` and the stator current ``i_d, i_q``: their rates ``(6, ...)``
    [pu/s] and the rotor's flux linkage ``psi_r = (psi_rd, psi_rq)`` with its rate
    (``psi = -x'' i + psi_r`` when ``x''_d = x''_q``), all from one set of equations."""
    g_d1, g_d2, g_q1, g_q2 = m.gammas
    e_q, e_d, p_d, p_q, _, omega = r
    psi_r = (g_d1 * e_q + (1 - g_d1) * p_d, -g_q1 * e_d + (1 - g_q1) * p_q)
    de_q = (-e_q - (m.x_d - m.x_d_t) * (g_d1 * i_d - g_d2 * (p_d - e_q)) + v_f) / m.T_d0_t
    de_d = (-e_d + (m.x_q - m.x_q_t) * (g_q1 * i_q - g_q2 * (p_q + e_d))) / m.T_q0_t
    dp_d = (-p_d + e_q - (m.x_d_t - m.x_l) * i_d) / m.T_d0_st
    dp_q = (-p_q - e_d - (m.x_q_t - m.x_l) * i_q) / m.T_q0_st
    # tau_e = psi_d i_q - psi_q i_d: the x'' i terms of psi cancel
    tau_e = psi_r[0] * i_q - psi_r[1] * i_d
    rates = np.array([de_q, de_d, dp_d, dp_q, *_shaft(m, omega, tau_m, tau_e)])
    dpsi_r = (g_d1 * de_q + (1 - g_d1) * dp_d, -g_q1 * de_d + (1 - g_q1) * dp_q)
    return rates, psi_r[0], psi_r[1], dpsi_r[0], dpsi_r[1]


@dataclass(frozen=True)
class SixthOrder:
    """The Sauer-Pai sixth-order machine with stator fluxes (module docstring)."""

    data: MachineData
    states: tuple[str, ...] = (
        "psi_d",
        "psi_q",
        "e_q_t",
        "e_d_t",
        "psi_d_st",
        "psi_q_st",
        "delta",
        "omega",
    )

    def currents(self, x: Array) -> tuple[Array, Array]:
        """Stator currents ``(i_d, i_q)`` [pu] of the states ``x`` ``(8, ...)``."""
        g_d1, _, g_q1, _ = self.data.gammas
        psi_d, psi_q, e_q, e_d, p_d, p_q = x[:6]
        i_d = (g_d1 * e_q + (1 - g_d1) * p_d - psi_d) / self.data.x_d_st
        i_q = (-g_q1 * e_d + (1 - g_q1) * p_q - psi_q) / self.data.x_q_st
        return i_d, i_q

    def torque(self, x: Array) -> Array:
        """Electrical torque ``tau_e = psi_d i_q - psi_q i_d`` [pu]."""
        i_d, i_q = self.currents(x)
        out: Array = x[0] * i_q - x[1] * i_d
        return out

    def rates(self, x: Array, v_d: Array, v_q: Array, v_f: Array, tau_m: Array) -> Array:
        """``dx/dt`` [pu/s] at the states ``x`` with the terminal voltage ``v_d, v_q`` (rotor
        frame) [pu], the field voltage ``v_f`` and the mechanical torque ``tau_m`` [pu]."""
        m = self.data
        psi_d, psi_q, omega = x[0], x[1], x[7]
        i_d, i_q = self.currents(x)
        rotor = _sixth_order_rotor(m, x[2:], i_d, i_q, v_f, tau_m)[0]
        stator = np.array(
            [
                m.omega_b * (m.r_a * i_d + omega * psi_q + v_d),
                m.omega_b * (m.r_a * i_q - omega * psi_d + v_q),
            ]
        )
        return np.concatenate([stator, rotor])

    def steady(self, v: complex, i: complex) -> tuple[Array, float, float]:
        """The states at rest (``omega = 1``) for the terminal voltage ``v`` and the current
        ``i`` out of the machine, common-frame phasors [pu]: ``(x, v_f, tau_m)``."""
        m = self.data
        delta, (_, v_q), (i_d, i_q) = _rest_frame(m, v, i)
        e_d = (m.x_q - m.x_q_t) * i_q
        p_q = -e_d - (m.x_q_t - m.x_l) * i_q
        e_q = v_q + m.r_a * i_q + m.x_d_t * i_d
        p_d = e_q - (m.x_d_t - m.x_l) * i_d
        psi_d, psi_q = e_q - m.x_d_t * i_d, -m.x_q * i_q
        x = np.array([psi_d, psi_q, e_q, e_d, p_d, p_q, delta, 1.0])
        return x, e_q + (m.x_d - m.x_d_t) * i_d, psi_d * i_q - psi_q * i_d


@dataclass(frozen=True)
class TwoAxis:
    """The two-axis machine (``e'_q``, ``e'_d`` and the shaft; algebraic stator)."""

    data: MachineData
    states: tuple[str, ...] = ("e_q_t", "e_d_t", "delta", "omega")

    def currents_at(self, x: Array, v_d: Array, v_q: Array) -> tuple[Array, Array]:
        """Stator currents [pu] at the terminal voltage ``v_d, v_q`` (rotor frame) [pu]:
        ``[[r_a, -x'_q], [x'_d, r_a]] [i_d; i_q] = [e'_d - v_d; e'_q - v_q]``."""
        m = self.data
        a, b = x[1] - v_d, x[0] - v_q
        det = m.r_a**2 + m.x_d_t * m.x_q_t
        return (m.r_a * a + m.x_q_t * b) / det, (m.r_a * b - m.x_d_t * a) / det

    def rates(self, x: Array, v_d: Array, v_q: Array, v_f: Array, tau_m: Array) -> Array:
        """``dx/dt`` [pu/s] (arguments as :meth:`SixthOrder.rates`)."""
        m = self.data
        e_q, e_d, _, omega = x
        i_d, i_q = self.currents_at(x, v_d, v_q)
        tau_e = (v_q + m.r_a * i_q) * i_q + (v_d + m.r_a * i_d) * i_d
        return np.array(
            [
                (-e_q - (m.x_d - m.x_d_t) * i_d + v_f) / m.T_d0_t,
                (-e_d + (m.x_q - m.x_q_t) * i_q) / m.T_q0_t,
                *_shaft(m, omega, tau_m, tau_e),
            ]
        )

    def steady(self, v: complex, i: complex) -> tuple[Array, float, float]:
        """The states at rest for terminal ``v`` and current ``i`` [pu] (as
        :meth:`SixthOrder.steady`)."""
        m = self.data
        delta, (v_d, v_q), (i_d, i_q) = _rest_frame(m, v, i)
        e_d = (m.x_q - m.x_q_t) * i_q
        e_q = v_q + m.r_a * i_q + m.x_d_t * i_d
        tau = (v_q + m.r_a * i_q) * i_q + (v_d + m.r_a * i_d) * i_d
        return np.array([e_q, e_d, delta, 1.0]), e_q + (m.x_d - m.x_d_t) * i_d, tau


def _rest_frame(
    m: MachineData, v: complex, i: complex
) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """Rotor angle and the rotor-frame voltage and current at rest: the q axis lies along
    ``E = v + (r_a + j x_q) i`` (at rest the d component of ``E`` vanishes), so
    ``delta = arg E``."""
    delta = float(np.angle(v + (m.r_a + 1j * m.x_q) * i))
    vm, im = complex(to_machine(v, delta)), complex(to_machine(i, delta))
    return delta, (vm.real, vm.imag), (im.real, im.imag)


@dataclass(frozen=True)
class StatorCurrentForm:
    """The sixth-order machine with the stator current as its stator state, for a network
    whose inductor branch carries it (``x''_d = x''_q = x''`` required).

    With an isotropic sub-transient reactance the stator is an inductor ``x'' / W_b`` in any
    frame, behind the voltage ``e''``; in the common frame (nominal speed)::

        (x'' / W_b) di/dt = e'' - r_a i - j x'' i - v
        e''  = exp(j (delta - pi/2)) (j omega psi_r + dpsi_r/dt / W_b)
        psi_r = g_d1 e'_q + (1 - g_d1) psi''_d + j (-g_q1 e'_d + (1 - g_q1) psi''_q)

    (from ``psi = -x'' i + psi_r`` in the stator equations of :class:`SixthOrder`;
    ``dpsi_r/dt`` from the rotor's rates, which read ``i``). The rotor keeps six states
    ``[e'_q, e'_d, psi''_d, psi''_q, delta, omega]``; ``tau_e = psi_rd i_q - psi_rq i_d``.
    """

    data: MachineData
    states: tuple[str, ...] = ("e_q_t", "e_d_t", "psi_d_st", "psi_q_st", "delta", "omega")

    def __post_init__(self) -> None:
        if self.data.x_d_st != self.data.x_q_st:
            raise ValueError("the stator-current form needs x''_d = x''_q")

    @property
    def x_branch(self) -> float:
        """The reactance of the branch that carries the stator, ``x''`` [pu]."""
        return self.data.x_d_st

    def rates(self, r: Array, i: complex, v_f: float, tau_m: float) -> tuple[Array, complex]:
        """``(rotor dr/dt [pu/s], e'' [pu, common frame])`` at the rotor states ``r``, the
        stator current ``i`` [pu, common frame, out of the machine], field voltage and
        mechanical torque [pu]."""
        m = self.data
        delta, omega = r[4], r[5]
        im = complex(to_machine(i, delta))
        rates, psi_rd, psi_rq, dpsi_rd, dpsi_rq = _sixth_order_rotor(
            m, r, np.array(im.real), np.array(im.imag), np.array(v_f), np.array(tau_m)
        )
        inner = 1j * omega * complex(psi_rd, psi_rq) + complex(dpsi_rd, dpsi_rq) / m.omega_b
        return rates, complex(to_common(inner, delta))

    def steady(self, v: complex, i: complex) -> tuple[Array, float, float]:
        """Rotor states, field voltage and torque at rest (as :meth:`SixthOrder.steady`)."""
        x, v_f, tau_m = SixthOrder(self.data).steady(v, i)
        return x[2:], v_f, tau_m


@dataclass(frozen=True)
class TwoAxisCurrentForm:
    """The two-axis machine with a dynamic stator, for a network inductor branch
    (``x'_d = x'_q = x'`` required): the stator an inductor ``x' / W_b`` behind ``e'`` in the
    common frame, the lower-order option beside :class:`StatorCurrentForm`::

        (x' / W_b) di/dt = e' - r_a i - j x' i - v
        e'  = exp(j (delta - pi/2)) (j omega psi_r + dpsi_r/dt / W_b),  psi_r = e'_q - j e'_d

    (from ``psi = -x' i + psi_r``, the two-axis stator flux; at rest it is :class:`TwoAxis`'s
    algebraic stator). States ``[e'_q, e'_d, delta, omega]``; ``tau_e = e'_q i_q + e'_d i_d``.
    """

    data: MachineData
    states: tuple[str, ...] = ("e_q_t", "e_d_t", "delta", "omega")

    def __post_init__(self) -> None:
        if self.data.x_d_t != self.data.x_q_t:
            raise ValueError("the two-axis current form needs x'_d = x'_q")

    @property
    def x_branch(self) -> float:
        """The reactance of the branch that carries the stator, ``x'`` [pu]."""
        return self.data.x_d_t

    def rates(self, r: Array, i: complex, v_f: float, tau_m: float) -> tuple[Array, complex]:
        """``(rotor dr/dt [pu/s], e' [pu, common frame])`` (as
        :meth:`StatorCurrentForm.rates`)."""
        m = self.data
        e_q, e_d, delta, omega = r
        im = complex(to_machine(i, delta))
        de_q = (-e_q - (m.x_d - m.x_d_t) * im.real + v_f) / m.T_d0_t
        de_d = (-e_d + (m.x_q - m.x_q_t) * im.imag) / m.T_q0_t
        tau_e = e_q * im.imag + e_d * im.real
        rates = np.array([de_q, de_d, *_shaft(m, np.asarray(omega), np.asarray(tau_m), tau_e)])
        inner = 1j * omega * complex(e_q, -e_d) + complex(de_q, -de_d) / m.omega_b
        return rates, complex(to_common(inner, delta))

    def steady(self, v: complex, i: complex) -> tuple[Array, float, float]:
        """Rotor states, field voltage and torque at rest (:meth:`TwoAxis.steady`)."""
        return TwoAxis(self.data).steady(v, i)
