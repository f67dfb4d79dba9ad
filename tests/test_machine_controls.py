"""A genset's controls (mgsim/physics/machine_controls.py) against their transfer functions
(scipy.signal, an independent realisation) and their limits, integrated by solve_ivp."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy import signal
from scipy.integrate import solve_ivp

from mgsim.physics.machine_controls import DEGOV1, SEXS, ST1A, TGOV1, LeadLagPSS

Array = NDArray[np.float64]
T_END = 30.0
TIMES = np.linspace(0.0, T_END, 301)


def _run(rates: Callable[[float, Array], Array], x0: Array) -> Array:
    sol = solve_ivp(rates, (0.0, T_END), x0, method="Radau", t_eval=TIMES, rtol=1e-10, atol=1e-12)
    assert sol.success
    y: Array = sol.y
    return y


def _step(num: list[float], den: list[float]) -> Array:
    """Unit-step response of ``num / den`` (polynomials in s) at :data:`TIMES`."""
    _, y = signal.step(signal.lti(num, den), T=TIMES)
    out: Array = y
    return out


def _conv(*polys: list[float]) -> list[float]:
    out = np.array([1.0])
    for p in polys:
        out = np.convolve(out, p)
    return [float(c) for c in out]


def test_governor_speed_step_follows_its_transfer_function() -> None:
    """TGOV1 from rest at tau_m = 0.5, speed 1 % low (valve limit not reached):
    ``tau_m - 0.5 = (0.01 / R) (1 + T_2 s) / ((1 + T_1 s)(1 + T_3 s))`` step."""
    gov = TGOV1(V_max=5.0)
    x0, P_ref = gov.steady(0.5)
    omega = np.array(0.99)
    assert np.max(np.abs(gov.rates(x0, np.array(1.0), np.array(P_ref)))) < 1e-15
    y = _run(lambda t, x: gov.rates(x, omega, np.array(P_ref)), x0)
    tau = gov.torque(y, omega)
    want = 0.5 + (0.01 / gov.R) * _step([gov.T_2, 1.0], _conv([gov.T_1, 1.0], [gov.T_3, 1.0]))
    assert np.max(np.abs(tau - want)) < 1e-8


def test_governor_valve_holds_at_its_limit() -> None:
    """A 10 % speed drop asks 0.5 + 2 pu of the valve: it stops at V_max = 1.2 and stays."""
    gov = TGOV1()
    x0, P_ref = gov.steady(0.5)
    y = _run(lambda t, x: gov.rates(x, np.array(0.9), np.array(P_ref)), x0)
    assert np.max(y[0]) <= gov.V_max + 1e-9
    assert y[0, -1] == pytest.approx(gov.V_max, abs=1e-9)
    # the reheater lag then follows the held valve: x_2 relaxes to (1 - T_2/T_3) V_max with
    # T_3 (the valve reached its limit within a few T_1 = 0.1 s, so to 1 % of the 30 s)
    decay = np.exp(-T_END / gov.T_3)
    x2 = x0[1] * decay + (1 - gov.T_2 / gov.T_3) * gov.V_max * (1 - decay)
    assert y[1, -1] == pytest.approx(x2, rel=1e-2)


def test_exciter_reference_step_follows_its_transfer_function() -> None:
    """SEXS, a 0.01 pu reference step from rest (limits not reached): ``v_f - v_f0 = K 0.01
    (1 + T_a s) / ((1 + T_b s)(1 + T_e s))`` step."""
    avr = SEXS()
    x0, V_ref = avr.steady(2.0, 1.0, 0.0)
    one, zero = np.array(1.0), np.array(0.0)
    assert np.max(np.abs(avr.rates(x0, one, np.array(V_ref), zero))) < 1e-15
    y = _run(lambda t, x: avr.rates(x, one, np.array(V_ref + 0.01), zero), x0)
    T_a = avr.T_a_over_T_b * avr.T_b
    want = 2.0 + avr.K * 0.01 * _step([T_a, 1.0], _conv([avr.T_b, 1.0], [avr.T_e, 1.0]))
    assert np.max(np.abs(avr.field(y, 1.0) - want)) < 1e-8


def test_exciter_field_holds_at_its_ceiling() -> None:
    """A 0.5 pu voltage dip drives the field to E_max and holds it there."""
    avr = SEXS()
    x0, V_ref = avr.steady(2.0, 1.0, 0.0)
    y = _run(lambda t, x: avr.rates(x, np.array(0.5), np.array(V_ref), np.array(0.0)), x0)
    assert np.max(avr.field(y, 1.0)) <= avr.E_max + 1e-9
    assert avr.field(y, 1.0)[-1] == pytest.approx(avr.E_max, abs=1e-9)


def test_stabilizer_speed_step_follows_its_transfer_function() -> None:
    """The two-lead-lag PSS on a 1e-4 pu speed step (output below its clamp):
    ``K_s T_w s (1 + T_1 s)(1 + T_3 s) / ((1 + T_w s)(1 + T_2 s)(1 + T_4 s))`` step; at rest
    its output is zero, and a larger step is clamped to L_max."""
    pss = LeadLagPSS()
    omega = np.array(1.0 + 1e-4)
    y = _run(lambda t, x: pss.rates(x, omega), pss.steady())
    num = _conv([pss.K_s * pss.T_w, 0.0], [pss.T_1, 1.0], [pss.T_3, 1.0])
    den = _conv([pss.T_w, 1.0], [pss.T_2, 1.0], [pss.T_4, 1.0])
    want = 1e-4 * _step(num, den)
    assert np.max(np.abs(pss.output(y, omega) - want)) < 1e-10
    assert pss.output(pss.steady(), np.array(1.0)) == 0.0
    big = np.array(1.05)
    y = _run(lambda t, x: pss.rates(x, big), pss.steady())
    assert np.max(pss.output(y, big)) == pytest.approx(pss.L_max)


def test_diesel_governor_speed_step_follows_its_transfer_function() -> None:
    """DEGOV1 from rest at tau_m = 0.5, speed 1 % low (throttle limit not reached): the
    loop closed by the droop on the throttle, ``a = 0.01 G / (1 + R G)`` with ``G`` the
    control box times the actuator, then the dead time's Pade approximant."""
    gov = DEGOV1(T_max=5.0)
    x0, P_ref = gov.steady(0.5)
    assert np.max(np.abs(gov.rates(x0, np.array(1.0), np.array(P_ref)))) < 1e-15
    assert float(gov.torque(x0, np.array(1.0))) == pytest.approx(0.5, abs=1e-15)
    y = _run(lambda t, x: gov.rates(x, np.array(0.99), np.array(P_ref)), x0)
    tau = gov.torque(y, np.array(0.99))
    n_g = _conv([gov.T_3, 1.0], [gov.K * gov.T_4, gov.K])
    d_g = _conv([gov.T_1 * gov.T_2, gov.T_1, 1.0], [1.0, 0.0], [gov.T_5, 1.0], [gov.T_6, 1.0])
    closed = np.polyadd(d_g, gov.R * np.array(n_g))
    h = gov.T_D
    n_p, d_p = [h * h / 12, -h / 2, 1.0], [h * h / 12, h / 2, 1.0]
    want = 0.5 + 0.01 * _step(_conv(n_g, n_p), _conv([float(c) for c in closed], d_p))
    assert np.max(np.abs(tau - want)) < 1e-8
    assert tau[-1] == pytest.approx(0.5 + 0.01 / gov.R, rel=1e-6)  # the droop's share


def test_diesel_governor_throttle_holds_at_its_limit() -> None:
    """A 10 % speed drop asks 0.5 + 2 pu of the throttle: it stops at T_max and stays; the
    delayed torque follows it there."""
    gov = DEGOV1()
    x0, P_ref = gov.steady(0.5)
    y = _run(lambda t, x: gov.rates(x, np.array(0.9), np.array(P_ref)), x0)
    assert np.max(y[4]) <= gov.T_max + 1e-9
    assert y[4, -1] == pytest.approx(gov.T_max, abs=1e-9)
    assert float(gov.torque(y[:, -1], np.array(0.9))) == pytest.approx(gov.T_max, abs=1e-8)


def test_static_exciter_reference_step_follows_its_transfer_function() -> None:
    """ST1A, a 0.01 pu reference step from rest (limits not reached): ``v_f - v_f0 = 0.01
    K_A (1 + T_C s)(1 + T_C1 s) / ((1 + T_B s)(1 + T_B1 s)(1 + T_A s))``; a terminal-voltage
    step acts through the transducer lag too, with the opposite sign."""
    avr = ST1A(T_C1=0.5, T_B1=0.2)
    x0, V_ref = avr.steady(1.5, 1.0, 0.0)
    assert np.max(np.abs(avr.rates(x0, np.array(1.0), np.array(V_ref), np.array(0.0)))) < 1e-12
    num = _conv([avr.T_C, 1.0], [avr.T_C1, 1.0])
    den = _conv([avr.T_B, 1.0], [avr.T_B1, 1.0], [avr.T_A, 1.0])
    y = _run(lambda t, x: avr.rates(x, np.array(1.0), np.array(V_ref + 0.01), np.array(0.0)), x0)
    want = 1.5 + 0.01 * avr.K_A * _step(num, den)
    assert np.max(np.abs(avr.field(y, np.array(1.0)) - want)) < 1e-8
    y = _run(lambda t, x: avr.rates(x, np.array(1.01), np.array(V_ref), np.array(0.0)), x0)
    want = 1.5 - 0.01 * avr.K_A * _step(num, _conv(den, [avr.T_R, 1.0]))
    assert np.max(np.abs(avr.field(y, np.array(1.01)) - want)) < 1e-8


def test_static_exciter_ceiling_scales_with_the_terminal_voltage() -> None:
    """The bridge is fed from the terminal: at V_t = 0.5 the field stops at 0.5 V_Rmax,
    while the amplifier holds at its own limit V_Amax."""
    avr = ST1A(V_Amax=5.0, V_Rmax=6.0)
    x0, V_ref = avr.steady(1.5, 1.0, 0.0)
    y = _run(lambda t, x: avr.rates(x, np.array(0.5), np.array(V_ref), np.array(0.0)), x0)
    assert y[3, -1] == pytest.approx(avr.V_Amax, abs=1e-9)
    assert float(avr.field(y[:, -1], np.array(0.5))) == pytest.approx(0.5 * 6.0, abs=1e-12)
