"""The synchronous machine (mgsim/physics/machine.py) against closed forms: its rest state,
an open-circuit field step (the exponential of T'_d0), a three-phase terminal short from no
load (the sub-transient/transient/steady envelope), and the swing mode of a classical
machine against an infinite bus. The trajectories are integrated by solve_ivp (Radau, tight
tolerances) on the machine's own rate equations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mgsim.physics.machine import (
    MachineData,
    SixthOrder,
    TwoAxis,
    data_problems,
    to_common,
    to_machine,
)

Array = NDArray[np.float64]

# ANDES GENROU defaults (CURENT/andes, andes/models/synchronous/genrou.py) with x''_d = x''_q
# = 0.3 and x_l = 0.15, H = 3 s, r_a = 0.003 (typical values, not from a source)
GENROU = MachineData(
    H=3.0, D=0.0, r_a=0.003, x_l=0.15, x_d=1.9, x_q=1.7, x_d_t=0.302, x_q_t=0.5,
    x_d_st=0.3, x_q_st=0.3, T_d0_t=8.0, T_q0_t=0.8, T_d0_st=0.04, T_q0_st=0.02,
)  # fmt: skip


@pytest.mark.parametrize("kind", [SixthOrder, TwoAxis])
@pytest.mark.parametrize(("v", "s"), [(1.0, 0.8 + 0.3j), (1.05 * np.exp(0.4j), 0.5 - 0.2j)])
def test_the_rest_state_does_not_move(
    kind: type[SixthOrder] | type[TwoAxis], v: complex, s: complex
) -> None:
    """At the state :meth:`steady` gives for a terminal voltage and a power, every rate is
    zero and the machine delivers that power (``P + j Q = v conj(i)``)."""
    machine = kind(GENROU)
    i = np.conj(s / v)
    x, v_f, tau_m = machine.steady(v, i)
    vm = complex(to_machine(v, x[-2]))
    rates = machine.rates(x, np.array(vm.real), np.array(vm.imag), np.array(v_f), np.array(tau_m))
    assert np.max(np.abs(rates)) < 1e-12, rates
    if isinstance(machine, SixthOrder):
        i_d, i_q = machine.currents(x)
    else:
        i_d, i_q = machine.currents_at(x, np.array(vm.real), np.array(vm.imag))
    i_c = complex(to_common(complex(i_d, i_q), x[-2]))
    assert abs(v * np.conj(i_c) - s) < 1e-12
    assert tau_m == pytest.approx(s.real + GENROU.r_a * abs(i) ** 2, abs=1e-12)


def test_open_circuit_field_step_follows_the_transient_time_constant() -> None:
    """Two-axis, open circuit (``i = 0``): ``e'_q(t) = v_f (1 - exp(-t / T'_d0))`` from
    rest at zero field, exactly."""
    machine = TwoAxis(GENROU)

    def rates(t: float, x: Array) -> Array:
        del t
        return machine.rates(x, x[1], x[0], np.array(1.0), np.array(0.0))  # v = e': i = 0

    t = np.linspace(0.0, 20.0, 41)
    sol = solve_ivp(
        rates, (0, 20), [0.0, 0.0, 0.0, 1.0], method="Radau", t_eval=t, rtol=1e-11, atol=1e-13
    )
    assert np.max(np.abs(sol.y[0] - (1 - np.exp(-t / GENROU.T_d0_t)))) < 1e-9


def test_sixth_order_open_circuit_field_step() -> None:
    """Sixth order on a 1e4 pu resistor (open circuit to 1e-4): the terminal voltage follows
    ``v_f (1 - exp(-t / T'_d0))`` within 1 % of ``v_f`` once the sub-transient has died out
    (t >= 0.5 s), and the 2 x 2 linear closed form of ``e'_q, psi''_d`` with ``i = 0`` to 1e-3."""
    machine = SixthOrder(GENROU)
    R = 1e4

    def rates(t: float, x: Array) -> Array:
        del t
        i_d, i_q = machine.currents(x)
        return machine.rates(x, R * i_d, R * i_q, np.array(1.0), np.array(0.0))

    x0 = np.zeros(8)
    x0[-1] = 1.0
    t = np.linspace(0.5, 20.0, 40)
    sol = solve_ivp(rates, (0, 20), x0, method="Radau", t_eval=t, rtol=1e-10, atol=1e-12)
    i_d, i_q = machine.currents(sol.y)
    v = R * np.hypot(i_d, i_q)
    assert np.max(np.abs(v - (1 - np.exp(-t / GENROU.T_d0_t)))) < 1e-2
    # the d axis with i = 0: d/dt [e'_q, psi''_d] = K [e'_q, psi''_d] + [v_f / T'_d0, 0]
    m = GENROU
    g_d1, g_d2, _, _ = m.gammas
    K = np.array(
        [
            [(-1 - (m.x_d - m.x_d_t) * g_d2) / m.T_d0_t, (m.x_d - m.x_d_t) * g_d2 / m.T_d0_t],
            [1 / m.T_d0_st, -1 / m.T_d0_st],
        ]
    )
    lam, V = np.linalg.eig(K)
    steady = np.linalg.solve(K, [-1 / m.T_d0_t, 0.0])
    c = np.linalg.solve(V, -steady)
    e = steady[:, None] + (V * c) @ np.exp(np.outer(lam, t))
    psi_d = g_d1 * e[0].real + (1 - g_d1) * e[1].real
    assert np.max(np.abs(v - psi_d)) < 1e-3


def test_three_phase_short_from_no_load_follows_the_envelope() -> None:
    """Sixth order at rated open-circuit voltage, speed held (``H`` very large), terminal
    shorted at t = 0: the cycle average of ``i_d`` (the fundamental-frequency current in the
    phases) follows ``E [(1/x''_d - 1/x'_d) e^{-t/T''_d} + (1/x'_d - 1/x_d) e^{-t/T'_d} +
    1/x_d]`` with ``T'_d = T'_d0 x'_d / x_d``, ``T''_d = T''_d0 x''_d / x'_d`` within 3 %, from
    two cycles to 3 s; the offset (``i_q`` swinging at the fundamental in the rotor frame)
    decays with ``T_a = x''_d / (W_b r_a)``."""
    import dataclasses

    m = dataclasses.replace(GENROU, H=1e9)
    machine = SixthOrder(m)
    x0, v_f, _ = machine.steady(1.0 + 0j, 0j)
    zero = np.array(0.0)

    def rates(t: float, x: Array) -> Array:
        del t
        return machine.rates(x, zero, zero, np.array(v_f), zero)

    period = 1 / 60
    t = np.arange(0.0, 3.0, period / 64)
    sol = solve_ivp(rates, (0, t[-1]), x0, method="Radau", t_eval=t, rtol=1e-10, atol=1e-12)
    i_d, i_q = machine.currents(sol.y)
    per = 64
    n = len(t) // per
    mean_d = i_d[: n * per].reshape(n, per).mean(axis=1)
    mid = t[: n * per].reshape(n, per).mean(axis=1)
    Td_t, Td_st = m.T_d0_t * m.x_d_t / m.x_d, m.T_d0_st * m.x_d_st / m.x_d_t
    envelope = (
        (1 / m.x_d_st - 1 / m.x_d_t) * np.exp(-mid / Td_st)
        + (1 / m.x_d_t - 1 / m.x_d) * np.exp(-mid / Td_t)
        + 1 / m.x_d
    )
    keep = mid > 2 * period
    assert np.max(np.abs(mean_d[keep] / envelope[keep] - 1)) < 0.03
    swing = i_q[: n * per].reshape(n, per)
    amplitude = 0.5 * (swing.max(axis=1) - swing.min(axis=1))
    T_a = m.x_d_st / (m.omega_b * m.r_a)
    ratio = amplitude[int(0.5 / period)] / amplitude[int(0.1 / period)]
    assert ratio == pytest.approx(math.exp(-0.4 / T_a), rel=0.05)


def test_classical_swing_mode_against_an_infinite_bus() -> None:
    """Two-axis with frozen fluxes (``T'_d0 = T'_q0`` huge, ``x'_d = x'_q``, ``r_a = 0``)
    behind a reactance ``x_e`` on an infinite bus: the linearized swing mode is
    ``-D/(4H) +- j sqrt(W_b K_S / (2H) - (D/4H)^2)``, ``K_S = E' V cos(delta_0) / X``."""
    import dataclasses

    m = dataclasses.replace(GENROU, x_q_t=0.302, r_a=0.0, D=2.0, T_d0_t=1e12, T_q0_t=1e12)
    machine, x_e, V = TwoAxis(m), 0.4, 1.0 + 0j
    X = m.x_d_t + x_e
    i0 = np.conj((0.8 + 0.2j) / (V + 1j * x_e * np.conj((0.8 + 0.2j) / V)))
    v_t = V + 1j * x_e * i0  # the terminal, behind x_e from the bus
    x0, v_f, tau_m = machine.steady(v_t, i0)

    def shaft(y: Array) -> Array:
        x = np.array([x0[0], x0[1], y[0], y[1]])
        e = complex(to_common(complex(x0[1], x0[0]), y[0]))
        i = (e - V) / (1j * X)
        vm = complex(to_machine(V + 1j * x_e * i, y[0]))
        return machine.rates(
            x, np.array(vm.real), np.array(vm.imag), np.array(v_f), np.array(tau_m)
        )[2:]

    y0 = x0[2:]
    assert np.max(np.abs(shaft(y0))) < 1e-12
    h = 1e-7
    J = np.column_stack([(shaft(y0 + h * e) - shaft(y0 - h * e)) / (2 * h) for e in np.eye(2)])
    e0 = complex(to_common(complex(x0[1], x0[0]), x0[2]))  # E' in the common frame
    K_S = abs(e0) * abs(V) * math.cos(np.angle(e0) - np.angle(V)) / X
    want = -m.D / (4 * m.H) + 1j * math.sqrt(m.omega_b * K_S / (2 * m.H) - (m.D / (4 * m.H)) ** 2)
    got = np.linalg.eigvals(J)
    assert np.min(np.abs(got - want)) < 1e-6 * abs(want)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"x_d_st": 0.31}, "x_d_st"),
        ({"x_l": 0.35}, "x_l"),
        ({"T_d0_t": -1.0}, "T_d0_t"),
        ({"x_q_t": 1.8}, "x_q_t"),
        ({"T_q0_st": 0.9}, "T_q0_st"),
        ({"H": 0.0}, "H"),
    ],
)
def test_inconsistent_machine_data_is_named(change: dict[str, float], field: str) -> None:
    """x''_d >= x'_d, x_l >= x'', negative time constants, x'_q > x_q, T'' >= T', H = 0."""
    import dataclasses

    assert data_problems(GENROU) == []
    problems = data_problems(dataclasses.replace(GENROU, **change))
    assert field in [f for f, _ in problems], problems


def test_critical_clearing_time_of_a_terminal_fault_is_the_equal_area_one() -> None:
    """The two-axis machine as the classical model (``x_d = x'_d = x_q = x'_q``, so ``E'``
    stays put under any current; ``r_a = D = 0``) behind ``x_e`` on an infinite bus, a bolted
    terminal fault (``v = 0``: no electrical power) cleared after ``k T_s``: the largest
    stable ``k`` brackets the equal-area time ``t_cr = sqrt(4 H (delta_cr - delta_0) / (W_b
    P_m))``, ``cos delta_cr = (pi - 2 delta_0) sin delta_0 - cos delta_0``, within one
    ``T_s = 100 us`` (the same network before and after the fault)."""
    import dataclasses

    m = dataclasses.replace(GENROU, x_d=0.302, x_q=0.302, x_q_t=0.302, r_a=0.0, D=0.0)
    machine, x_e, V, T_s = TwoAxis(m), 0.4, 1.0 + 0j, 1e-4
    X = m.x_d_t + x_e
    s = 0.8 + 0.2j  # the machine's output at the infinite bus's side
    i0 = np.conj(s / V)
    x0, v_f, tau_m = machine.steady(V + 1j * x_e * i0, i0)

    def terminal(x: Array, faulted: bool) -> complex:
        if faulted:
            return 0j
        e = complex(to_common(complex(x[1], x[0]), x[2]))  # E' behind x'_d, common frame
        return (x_e * e + m.x_d_t * V) / X  # the divider between E' and the bus

    def rates(x: Array, faulted: bool) -> Array:
        vm = complex(to_machine(terminal(x, faulted), x[2]))
        return machine.rates(
            x, np.array(vm.real), np.array(vm.imag), np.array(v_f), np.array(tau_m)
        )

    def stable(k: int) -> bool:
        fault = solve_ivp(lambda t, x: rates(x, True), (0.0, k * T_s), x0, rtol=1e-11,
                          atol=1e-13)  # fmt: skip
        after = solve_ivp(lambda t, x: rates(x, False), (0.0, 5.0), fault.y[:, -1], rtol=1e-11,
                          atol=1e-13, max_step=1e-2)  # fmt: skip
        return bool(np.max(after.y[2]) < math.pi)

    e0 = complex(to_common(complex(x0[1], x0[0]), x0[2]))
    delta_0 = float(np.angle(e0) - np.angle(V))
    P_max = abs(e0) * abs(V) / X
    assert tau_m == pytest.approx(P_max * math.sin(delta_0), rel=1e-12)
    delta_cr = math.acos((math.pi - 2 * delta_0) * math.sin(delta_0) - math.cos(delta_0))
    t_cr = math.sqrt(4 * m.H * (delta_cr - delta_0) / (m.omega_b * tau_m))
    lo, hi = 1, int(2 * t_cr / T_s)
    assert stable(lo) and not stable(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    assert lo * T_s <= t_cr < hi * T_s, (lo * T_s, t_cr)  # t_cr = 0.20211 s: in [0.2021, 0.2022)
