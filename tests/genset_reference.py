"""An independent reference for a plant with a genset (a plain module, imported by the tests
and the benchmark): the machine in its flux form (:class:`mgsim.physics.machine.SixthOrder`,
stator fluxes as states, the stator current algebraic) with its controls
(:class:`mgsim.physics.genset.Genset`), injecting its current into the network's bus
equation, every sample integrated by ``solve_ivp`` Radau at tight tolerance with the
inverter voltages held. mgsim's plant carries the stator current in an inductor branch
(the stator-current form) and integrates it by ETD2; nothing of that is used here but the
linear network's matrices and the sampled law, verified elsewhere."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mgsim.assembly import Model
from mgsim.engine.closed_loop import load_terms, ref_angle
from mgsim.physics.genset import Genset
from mgsim.physics.machine import SixthOrder, StatorCurrentForm, TwoAxisCurrentForm

Array = NDArray[np.float64]

GENSET_THREE_DG = """
schema_version: 1
name: g3
base: {{s_base: 10 kVA, v_ll_rms: 380 V, f_nominal: 60 Hz}}
simulation: {{horizon: {horizon} s, T_s: 100 us, output_stride: 1}}
dgs:
  - {{id: DG1, bus: B1, P_max: 0.9, filter: {{r: 0.50 ohm, L: 4.21 mH, C: 20 uF}}}}
  - {{id: DG2, bus: B2, P_max: 0.8, filter: {{r: 0.51 ohm, L: 4.20 mH, C: 20 uF}}}}
  - id: DG3
    bus: B3
    P_max: 0.3
    source: synchronous_generator
    filter: {{r: 0.52 ohm, L: 4.215 mH, C: 20 uF}}
    machine: {{S_rated: 4 kVA, H: {H}}}
    governor: {{}}
    exciter: {{}}
    pss: {{}}
buses:
  - {{id: B1, load: {{P: 0.51, Q: 0.1}}}}
  - {{id: B2, load: {{P: 0.51}}}}
  - {{id: B3, load: {{P: 0.30, Q: 0.05}}}}
lines:
  - {{id: L12, from: B1, to: B2, r: 0.151 ohm, L: 0.42 mH}}
  - {{id: L23, from: B2, to: B3, r: 0.152 ohm, L: 0.41 mH}}
  - {{id: L31, from: B3, to: B1, r: 0.154 ohm, L: 0.414 mH}}
controller: {{kind: consensus_fbl, a_ij: 0.7}}
secondary: {{power_flow: {{kind: {flow}}}}}
events: {events}
"""
"""Three DGs, DG3 a genset with every control; ``{horizon}``, ``{events}``, ``{H}`` and the
power flow ``{flow}`` to fill in."""


def genset_text(horizon: float = 0.06, events: str = "[]", H: float = 1.0, flow: str = "ac") -> str:
    """:data:`GENSET_THREE_DG` filled in."""
    return GENSET_THREE_DG.format(horizon=horizon, events=events, H=H, flow=flow)


def _independent(machine: StatorCurrentForm | TwoAxisCurrentForm) -> SixthOrder:
    """The flux form of a plant's sixth-order machine (stator fluxes as states)."""
    if not isinstance(machine, StatorCurrentForm):
        raise TypeError("the flux-form reference is for the sixth-order machine")
    return SixthOrder(machine.data)


class FluxFormReference:
    """The model's network with each genset in flux form (module docstring)."""

    def __init__(self, model: Model, X0: Array) -> None:
        pl = model.plant
        rotors = pl.gensets
        assert rotors is not None
        self.model, self.nx = model, pl.nx
        lay, topo = pl.layout, pl.topology
        self.units = [Genset(_independent(u.machine), u.governor, u.exciter, u.pss)
                      for u in rotors.units]  # fmt: skip
        self.own = rotors.indices(lay)
        self.i_base = rotors.current_base()
        self.v_base = rotors.v_base
        self.cur = [[lay.index(a, topo.dg_ids[k]) for a in ("i_ad", "i_aq")] for k in rotors.at]
        self.volt = [[lay.index(a, topo.bus_ids[k]) for a in ("v_od", "v_oq")] for k in rotors.at]
        self.refs: list[tuple[float, float]] = []
        parts = [X0[: self.nx]]
        for g, unit in enumerate(self.units):
            v, i = self._terminal(X0, g)
            xg, P_ref, V_ref = unit.steady(v, i)
            self.refs.append((P_ref, V_ref))
            parts.append(xg)
        self.w0 = np.concatenate(parts)
        self.z0 = X0[self.nx :]

    def _terminal(self, x: Array, g: int) -> tuple[complex, complex]:
        v = complex(x[self.volt[g][0]], x[self.volt[g][1]]) / self.v_base
        i = complex(x[self.cur[g][0]], x[self.cur[g][1]]) / self.i_base[g]
        return v, i

    def _split(self, w: Array) -> list[Array]:
        edges = np.cumsum([0, self.nx] + [len(u.states) for u in self.units])
        return [w[a:b] for a, b in itertools.pairwise(edges)]

    def plant_state(self, w: Array) -> Array:
        """The network states with each genset's stator current from its fluxes [SI]."""
        x = w[: self.nx].copy()
        for g, (unit, xg) in enumerate(zip(self.units, self._split(w)[1:], strict=True)):
            v = complex(x[self.volt[g][0]], x[self.volt[g][1]]) / self.v_base
            _, i = unit.rates(xg, v, *self.refs[g])
            x[self.cur[g]] = np.array([i.real, i.imag]) * self.i_base[g]
        return x

    def run(self, rtol: float = 1e-11) -> tuple[Array, Array]:
        """``(plant states (N + 1, nx) [SI], each genset's rotor angle and speed (N + 1, n_g,
        2))`` at every sample."""
        m = self.model
        ks = np.arange(m.n_samples)
        P, Q = m.loads.powers(ks)
        R = m.references(ks)
        w, z = self.w0.copy(), self.z0.copy()
        xs, ms = [self.plant_state(w)], [self._machines(w)]
        index = m.reference_index(np.arange(m.n_samples + 1))
        for k in ks:
            if k > 0 and index[k] != index[k - 1]:  # the governor follows the dispatch
                self._dispatch(index[k - 1], index[k])
            Y, i0 = m.loads.linear_terms(P[k], Q[k], ref_angle(m, R[k]))
            A_cl, e, My, my = load_terms(m, Y, i0, R[k])
            y = My @ xs[-1] + my
            u = m.law.D @ y + m.law.D_z @ z
            z = m.law.F @ y + m.law.F_z @ z
            b = m.plant.net.B_u @ u + e
            sol = solve_ivp(self._field(A_cl, b), (0.0, m.T_s), w, method="Radau", rtol=rtol,
                            atol=1e-12 * np.maximum(np.abs(w), 1.0))  # fmt: skip
            w = sol.y[:, -1]
            xs.append(self.plant_state(w))
            ms.append(self._machines(w))
        return np.array(xs), np.array(ms)

    def _dispatch(self, before: int, after: int) -> None:
        """Move each genset's power reference by the change of its ``P_G*`` between two
        secondary updates, on the machine's base."""
        rotors = self.model.plant.gensets
        assert rotors is not None
        s_base = self.model.plant.pu.s_base
        for g, k in enumerate(rotors.at):
            change = self.model.updates[after].P_ref[k] - self.model.updates[before].P_ref[k]
            P_ref, V_ref = self.refs[g]
            self.refs[g] = (P_ref + change * s_base / float(rotors.s_rated[g]), V_ref)

    def _machines(self, w: Array) -> Array:
        """Each genset's ``(delta, omega)``."""
        out = []
        for unit, xg in zip(self.units, self._split(w)[1:], strict=True):
            names = unit.machine.states
            out.append((xg[names.index("delta")], xg[names.index("omega")]))
        return np.array(out)

    def _field(self, A_cl: Array, b: Array) -> Callable[[float, Array], Array]:
        return lambda t, w: self._rates(w, A_cl, b)

    def _rates(self, w: Array, A_cl: Array, b: Array) -> Array:
        x = self.plant_state(w)
        dx = A_cl @ x + b
        out = [dx]
        for g, (unit, xg) in enumerate(zip(self.units, self._split(w)[1:], strict=True)):
            dx[self.cur[g]] = 0.0  # the flux form carries the stator
            dx[self.own[g]] = 0.0  # mgsim's rotor states are not used here
            v = complex(x[self.volt[g][0]], x[self.volt[g][1]]) / self.v_base
            out.append(unit.rates(xg, v, *self.refs[g])[0])
        return np.concatenate(out)
