"""The initial steady state against an independent phasor solution, and power balance."""

from __future__ import annotations

import numpy as np
from support import PI, fake_secondary, scenario, simulated

from mgsim.assembly import build_model
from mgsim.engine.run import simulate


def _phasors(d: np.ndarray, q: np.ndarray) -> np.ndarray:
    out: np.ndarray = d + 1j * q
    return out


def test_steady_state_matches_phasor_solution() -> None:
    for ctl, q in ((None, (0.3, -0.2)), (PI, (0.0, 0.0))):
        sc = scenario(q=q) if ctl is None else scenario(controller=ctl, q=q)
        res = simulate(build_model(sc, secondary=fake_secondary()))
        pl = res.model.plant
        n = pl.n
        w = 2 * np.pi * sc.base.f_nominal
        x = res.x[0]
        lay = pl.layout
        V = _phasors(x[lay["v_od"]], x[lay["v_oq"]])
        # bus voltages are on their references
        ref = _phasors(res.v_ref[0, :n], res.v_ref[0, n:])
        assert np.max(np.abs(V - ref)) / pl.pu.v_base < 1e-10
        # network admittance: line currents, loads, capacitors, injections
        bus = {b.id: k for k, b in enumerate(sc.buses)}
        I_line = np.array(
            [(V[bus[ln.from_bus]] - V[bus[ln.to]]) / (ln.r + 1j * w * ln.L) for ln in sc.lines]
        )
        v_r = np.sqrt(2 / 3) * sc.base.v_ll_rms
        S = np.array([(b.load.P + 1j * b.load.Q) * sc.base.s_base for b in sc.buses if b.load])
        I_load = (2 / 3) * np.conj(S) * V / v_r**2
        Ybus_lines = np.zeros((n, n), dtype=complex)
        for ln in sc.lines:
            y = 1 / (ln.r + 1j * w * ln.L)
            a, b = bus[ln.from_bus], bus[ln.to]
            Ybus_lines[a, a] += y
            Ybus_lines[b, b] += y
            Ybus_lines[a, b] -= y
            Ybus_lines[b, a] -= y
        C = np.array([dg.filter.C for dg in sc.dgs])
        I_a = Ybus_lines @ V + I_load + 1j * w * C * V
        ib = pl.pu.i_base
        assert np.max(np.abs(_phasors(x[lay["i_ld"]], x[lay["i_lq"]]) - I_line)) / ib < 1e-10
        assert np.max(np.abs(_phasors(x[lay["i_ad"]], x[lay["i_aq"]]) - I_a)) / ib < 1e-10
        # the inverter voltage holds the filter drop
        Zf = np.array([dg.filter.r + 1j * w * dg.filter.L for dg in sc.dgs])
        Va = _phasors(res.u[0, :n], res.u[0, n:])
        assert np.max(np.abs(Va - (V + Zf * I_a))) / pl.pu.v_base < 1e-10
        # generation = load + losses
        assert abs(res.dg_p[0].sum() - res.load_p[0].sum() - res.line_losses[0].sum()) < 1e-12


def test_power_balance_at_every_sample() -> None:
    sc = scenario(horizon=0.2, stride=1)
    res = simulate(build_model(sc, secondary=fake_secondary()))
    gap = res.dg_p.sum(axis=1) - res.load_p.sum(axis=1) - res.line_losses.sum(axis=1)
    assert np.max(np.abs(gap)) < 1e-12


def test_energy_balance_during_a_transient() -> None:
    """With a load step: P_G = P_L + losses + d/dt (energy in C_f and line inductors)."""
    events = "[{kind: load_step, time: 2 ms, bus: B1, P: 0.9}]"
    model, res = simulated(scenario(events=events, horizon=0.02))
    pl, lay = model.plant, model.plant.layout
    xdot = res.x @ pl.net.A.T + res.u @ pl.net.B_u.T + res.i_load @ pl.net.B_L.T
    sv, sl = lay.indices("v_od", "v_oq"), lay.indices("i_ld", "i_lq")
    v, vd = res.x[:, sv], xdot[:, sv]
    il, ild = res.x[:, sl], xdot[:, sl]
    dW = 1.5 * (np.sum(np.tile(pl.C_f, 2) * v * vd, 1) + np.sum(np.tile(pl.L_l, 2) * il * ild, 1))
    gap = res.dg_p.sum(1) - res.load_p.sum(1) - res.line_losses.sum(1) - dW / pl.pu.s_base
    assert np.max(np.abs(gap)) < 1e-9
    assert np.max(np.abs(dW)) / pl.pu.s_base > 1e-3  # a real transient
