"""A genset (mgsim/physics/genset.py) on a dynamic network: a terminal capacitor and an RL
line to an infinite bus (an ideal voltage source), in machine per unit in the common frame.
Checked: the backward initialization stays put, and the electromechanical mode against the
single-machine closed form. (The energy and power balances along trajectories check an
integrator; they belong with the engine's, not with solve_ivp's.)"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mgsim.physics.genset import Genset
from mgsim.physics.machine import MachineData, SixthOrder, TwoAxis
from mgsim.physics.machine_controls import SEXS, TGOV1, LeadLagPSS

Array = NDArray[np.float64]

GENROU = MachineData(
    H=3.0, D=0.0, r_a=0.003, x_l=0.15, x_d=1.9, x_q=1.7, x_d_t=0.302, x_q_t=0.5,
    x_d_st=0.3, x_q_st=0.3, T_d0_t=8.0, T_q0_t=0.8, T_d0_st=0.04, T_q0_st=0.02,
)  # fmt: skip
B_C, R_E, X_E = 0.05, 0.01, 0.3  # terminal susceptance, line resistance and reactance [pu]
W_B = GENROU.omega_b


class SMIB:
    """Genset states, then the terminal voltage ``v`` and the line current ``i_l`` (d, q)."""

    def __init__(self, genset: Genset, v_t: complex, v_inf: complex = 1.0 + 0j) -> None:
        self.genset, self.v_inf = genset, v_inf
        self.n = len(genset.states)
        i_l = (v_t - v_inf) / (R_E + 1j * X_E)
        i = i_l + 1j * B_C * v_t
        xg, self.P_ref, self.V_ref = genset.steady(v_t, i)
        self.x0 = np.concatenate([xg, [v_t.real, v_t.imag, i_l.real, i_l.imag]])

    def rates(self, t: float, x: Array, v_inf: complex | None = None) -> Array:
        del t
        n = self.n
        v, i_l = complex(x[n], x[n + 1]), complex(x[n + 2], x[n + 3])
        dg, i = self.genset.rates(x[:n], v, self.P_ref, self.V_ref)
        dv = (i - i_l - 1j * B_C * v) * W_B / B_C
        dl = (v - (self.v_inf if v_inf is None else v_inf) - R_E * i_l - 1j * X_E * i_l) * W_B / X_E
        return np.concatenate([dg, [dv.real, dv.imag, dl.real, dl.imag]])

    def current(self, x: Array) -> complex:
        n = self.n
        return self.genset.rates(x[:n], complex(x[n], x[n + 1]), self.P_ref, self.V_ref)[1]


def _full(machine: SixthOrder | TwoAxis) -> Genset:
    return Genset(machine, TGOV1(), SEXS(), LeadLagPSS())


@pytest.mark.parametrize("kind", [SixthOrder, TwoAxis])
def test_a_genset_initialized_backwards_stays_put(kind: type[SixthOrder] | type[TwoAxis]) -> None:
    """Machine, governor, exciter and stabilizer initialized from the terminal's voltage and
    current: every rate zero, and 2 s of Radau leave the state within 1e-9."""
    smib = SMIB(_full(kind(GENROU)), 1.02 * np.exp(0.25j))
    assert np.max(np.abs(smib.rates(0.0, smib.x0))) < 1e-9
    sol = solve_ivp(smib.rates, (0, 2), smib.x0, method="Radau", rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(sol.y[:, -1] - smib.x0)) < 1e-9


def test_electromechanical_mode_against_the_single_machine_closed_form() -> None:
    """Sixth order, no controls (constant field and torque), D = 0: the mode of the
    linearized system with the largest participation of the rotor angle and speed is
    within 5 % of the classical ``j sqrt(W_b K_S / (2 H))`` with ``K_S = E' V cos(delta')
    / X`` (``E'`` behind ``x'_d``, ``X = x'_d + x_e``, the terminal capacitor neglected) and
    lightly damped (the damper windings); the mode is named by its states."""
    machine = SixthOrder(GENROU)
    smib = SMIB(Genset(machine), 1.0 * np.exp(0.3j))
    x0 = smib.x0
    h = 1e-6
    J = np.column_stack(
        [(smib.rates(0, x0 + h * e) - smib.rates(0, x0 - h * e)) / (2 * h) for e in np.eye(len(x0))]
    )
    lam, V = np.linalg.eig(J)
    W = np.linalg.inv(V)
    participation = np.abs(V * W.T)
    names = [*smib.genset.states, "v_d", "v_q", "il_d", "il_q"]
    rotor = [names.index("delta"), names.index("omega")]
    k = int(np.argmax(participation[rotor].sum(axis=0) * (lam.imag > 0)))
    i0 = smib.current(x0)
    v_t = complex(x0[smib.n], x0[smib.n + 1])
    e_p = v_t + (GENROU.r_a + 1j * GENROU.x_d_t) * i0  # E' behind x'_d
    X = GENROU.x_d_t + X_E
    K_S = abs(e_p) * math.cos(np.angle(e_p)) / X
    want = math.sqrt(W_B * K_S / (2 * GENROU.H))
    assert lam[k].imag == pytest.approx(want, rel=0.05)
    assert -0.1 * want < lam[k].real < 0
    leading = [names[j] for j in np.argsort(-participation[:, k])[:2]]
    assert set(leading) == {"delta", "omega"}


@pytest.mark.slow
def test_the_stator_current_form_is_the_flux_form() -> None:
    """The sixth-order machine written with the stator current as its state (a network's
    inductor branch behind ``e''``) and with the stator fluxes: the same trajectories through
    a 0.1 s dip of the infinite bus to 0.6 pu (Radau, 1e-10), to 1e-7 pu."""
    from mgsim.physics.machine import StatorCurrentForm

    flux = SMIB(Genset(SixthOrder(GENROU)), 1.02 * np.exp(0.25j))
    vbr = StatorCurrentForm(GENROU)
    n = flux.n
    r0 = flux.x0[2:8]
    i0 = flux.current(flux.x0)
    v_f, tau_m = flux.V_ref, flux.P_ref
    x_st = GENROU.x_d_st

    def dip(t: float) -> complex:
        return 0.6 + 0j if 0.05 <= t < 0.15 else 1.0 + 0j

    def vbr_rates(t: float, y: Array) -> Array:
        r, i = y[:6], complex(y[6], y[7])
        v, i_l = complex(y[8], y[9]), complex(y[10], y[11])
        dr, emf = vbr.rates(r, i, v_f, tau_m)
        di = (emf - GENROU.r_a * i - 1j * x_st * i - v) * W_B / x_st
        dv = (i - i_l - 1j * B_C * v) * W_B / B_C
        dl = (v - dip(t) - R_E * i_l - 1j * X_E * i_l) * W_B / X_E
        return np.concatenate([dr, [di.real, di.imag, dv.real, dv.imag, dl.real, dl.imag]])

    y0 = np.concatenate([r0, [i0.real, i0.imag], flux.x0[n:]])
    assert np.max(np.abs(vbr_rates(0.0, y0))) < 1e-9
    t = np.linspace(0.0, 0.3, 301)
    opts = {"method": "Radau", "t_eval": t, "rtol": 1e-10, "atol": 1e-12, "max_step": 1e-3}
    a = solve_ivp(lambda s, x: flux.rates(s, x, dip(s)), (0, 0.3), flux.x0, **opts)
    b = solve_ivp(vbr_rates, (0, 0.3), y0, **opts)
    assert a.success and b.success
    assert np.max(np.abs(a.y[6:8] - b.y[4:6])) < 1e-7  # delta, omega
    assert np.max(np.abs(a.y[n:] - b.y[8:])) < 1e-7  # terminal voltage, line current
    i_flux = np.array([flux.current(a.y[:, k]) for k in range(len(t))])
    assert np.max(np.abs(i_flux - (b.y[6] + 1j * b.y[7]))) < 1e-7
    assert np.max(np.abs(a.y[7] - 1)) > 1e-3  # the dip moves the shaft
