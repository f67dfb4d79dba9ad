"""A genset: a synchronous machine with its governor, exciter and stabilizer, seen from the
common frame.

:class:`Genset` stacks the states of its parts (machine, then governor, exciter, stabilizer)
and gives their rates for a terminal voltage in the common frame, returning the stator current
in the same frame (:func:`mgsim.physics.machine.to_common`), so a network can take it as an
injection at the machine's bus. Without a governor the mechanical torque is the power
reference ``P_ref`` itself; without an exciter the field voltage is ``V_ref`` itself.

:meth:`Genset.steady` initializes backwards from a terminal voltage and current (a power
flow's): the machine's rest state gives the field voltage and the torque, the governor's rest
state the power reference, the stabilizer's output at rest (whatever it is) enters the
exciter's voltage reference, so that every rate is zero there (PowerSimulationsDynamics.jl
issue #386 is a stabilizer output left out of that reference).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.machine import SixthOrder, TwoAxis, to_common, to_machine
from mgsim.physics.machine_controls import DEGOV1, SEXS, ST1A, TGOV1, LeadLagPSS

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Genset:
    """A machine and its controls (any of them may be absent)."""

    machine: SixthOrder | TwoAxis
    governor: TGOV1 | DEGOV1 | None = None
    exciter: SEXS | ST1A | None = None
    pss: LeadLagPSS | None = None

    @property
    def states(self) -> tuple[str, ...]:
        """State names, in order."""
        return stacked_states(self.machine, self.governor, self.exciter, self.pss)

    def _slices(self) -> tuple[slice, ...]:
        """Where the machine's, governor's, exciter's and stabilizer's states are."""
        return stacked_slices(self.machine, self.governor, self.exciter, self.pss)

    def rates(self, x: Array, v: complex, P_ref: float, V_ref: float) -> tuple[Array, complex]:
        """``(dx/dt [pu/s], stator current [pu, common frame])`` at the states ``x`` with the
        terminal voltage ``v`` [pu, common frame] and the references."""
        sm, sg, se, sp = self._slices()
        xm = x[sm]
        delta, omega = xm[-2], xm[-1]
        vm = complex(to_machine(v, delta))
        v_d, v_q = np.array(vm.real), np.array(vm.imag)
        out = np.empty(len(x))
        v_f, tau_m = control_rates(self, x, out, (sg, se, sp), omega, abs(v), P_ref, V_ref)
        out[sm] = self.machine.rates(xm, v_d, v_q, v_f, tau_m)
        if isinstance(self.machine, SixthOrder):
            i_d, i_q = self.machine.currents(xm)
        else:
            i_d, i_q = self.machine.currents_at(xm, v_d, v_q)
        return out, complex(to_common(complex(float(i_d), float(i_q)), delta))

    def steady(self, v: complex, i: complex) -> tuple[Array, float, float]:
        """``(x, P_ref, V_ref)`` at rest for the terminal voltage ``v`` and the stator current
        ``i`` [pu, common frame] (module docstring)."""
        xm, v_f, tau_m = self.machine.steady(v, i)
        controls, P_ref, V_ref = control_steady(self, v_f, tau_m, abs(v))
        return np.concatenate([xm, controls]), P_ref, V_ref


class _Part(Protocol):
    @property
    def states(self) -> tuple[str, ...]:
        """State names."""


def stacked_states(*parts: _Part | None) -> tuple[str, ...]:
    """The state names of a genset's parts, those present, in order."""
    return tuple(name for p in parts if p is not None for name in p.states)


def stacked_slices(*parts: _Part | None) -> tuple[slice, ...]:
    """Where each part's states lie in :func:`stacked_states` (empty for an absent part)."""
    sizes = [len(p.states) if p is not None else 0 for p in parts]
    edges = np.cumsum([0, *sizes])
    return tuple(slice(int(a), int(b)) for a, b in itertools.pairwise(edges))


class _Controls(Protocol):
    """A genset's controls (any may be absent)."""

    @property
    def governor(self) -> TGOV1 | DEGOV1 | None:
        """The governor."""

    @property
    def exciter(self) -> SEXS | ST1A | None:
        """The exciter."""

    @property
    def pss(self) -> LeadLagPSS | None:
        """The stabilizer."""


def control_rates(
    g: _Controls,
    x: Array,
    out: Array,
    at: tuple[slice, slice, slice],
    omega: Array,
    V_t: float,
    P_ref: float,
    V_ref: float,
) -> tuple[Array, Array]:
    """Write the rates of the governor's, exciter's and stabilizer's states ``x[at]`` into
    ``out[at]`` [pu/s] at the speed ``omega`` and terminal voltage magnitude ``V_t`` [pu];
    return the field voltage and the mechanical torque [pu] they give the machine."""
    sg, se, sp = at
    V_s = g.pss.output(x[sp], omega) if g.pss is not None else np.array(0.0)
    if g.pss is not None:
        out[sp] = g.pss.rates(x[sp], omega)
    v_f = np.array(V_ref)
    if g.exciter is not None:
        out[se] = g.exciter.rates(x[se], np.array(V_t), np.array(V_ref), V_s)
        v_f = g.exciter.field(x[se], np.array(V_t))
    tau_m = np.array(P_ref)
    if g.governor is not None:
        out[sg] = g.governor.rates(x[sg], omega, np.array(P_ref))
        tau_m = g.governor.torque(x[sg], omega)
    return v_f, tau_m


def control_steady(
    g: _Controls, v_f: float, tau_m: float, V_t: float
) -> tuple[Array, float, float]:
    """The governor's, exciter's and stabilizer's states at rest (in that order) and the
    references ``(P_ref, V_ref)`` [pu] giving the field voltage ``v_f`` and the torque
    ``tau_m`` at the terminal voltage magnitude ``V_t`` (the stabilizer's output at rest
    enters ``V_ref``)."""
    parts = []
    P_ref = tau_m
    if g.governor is not None:
        xg, P_ref = g.governor.steady(tau_m)
        parts.append(xg)
    V_ref = v_f
    if g.exciter is not None:
        V_s = 0.0
        if g.pss is not None:
            V_s = float(g.pss.output(g.pss.steady(), np.array(1.0)))
        xe, V_ref = g.exciter.steady(v_f, V_t, V_s)
        parts.append(xe)
    if g.pss is not None:
        parts.append(g.pss.steady())
    return (np.concatenate(parts) if parts else np.zeros(0)), P_ref, V_ref
