"""A genset whose stator is a network branch: the machine in stator-current form
(:class:`mgsim.physics.machine.StatorCurrentForm`) with its governor, exciter and stabilizer,
and its two references as states.

The network carries the stator current in the genset DG's inductor branch (an inductor
``x'' / W_b`` with resistance ``r_a``, machine per unit) and drives it with the sub-transient
voltage ``e''`` this class gives. Its own states are the rotor's six, then the governor's,
the exciter's and the stabilizer's (those present), then ``P_ref`` and ``V_ref`` [pu], which
do not move (zero rates): the initialization sets them (:meth:`NetworkGenset.steady`, the
backward initialization of :mod:`mgsim.physics.genset`), and a secondary update or an event
can reset them like any other state.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.genset import control_rates, control_steady, stacked_slices, stacked_states
from mgsim.physics.machine import StatorCurrentForm, TwoAxisCurrentForm
from mgsim.physics.machine_controls import DEGOV1, SEXS, ST1A, TGOV1, LeadLagPSS

Array = NDArray[np.float64]

REFERENCES = ("P_ref", "V_ref")
"""The names of the two reference states, last in :attr:`NetworkGenset.states`."""


@dataclass(frozen=True)
class NetworkGenset:
    """A machine in stator-current form and its controls (any control may be absent)."""

    machine: StatorCurrentForm | TwoAxisCurrentForm
    governor: TGOV1 | DEGOV1 | None = None
    exciter: SEXS | ST1A | None = None
    pss: LeadLagPSS | None = None

    @property
    def states(self) -> tuple[str, ...]:
        """State names, in order (the rotor's, the controls', then :data:`REFERENCES`)."""
        return stacked_states(self.machine, self.governor, self.exciter, self.pss) + REFERENCES

    @functools.cached_property
    def _control_slices(self) -> tuple[slice, slice, slice]:
        """Where the governor's, exciter's and stabilizer's states are (computed once)."""
        _, a, b, c = stacked_slices(self.machine, self.governor, self.exciter, self.pss)
        return a, b, c

    def rates(self, x: Array, i: complex, v: complex) -> tuple[Array, complex]:
        """``(dx/dt [pu/s], e'' [pu, common frame])`` at the states ``x``, the stator current
        ``i`` (out of the machine) and the terminal voltage ``v`` [pu, common frame]."""
        out = np.zeros(len(x))
        n = len(self.machine.states)
        omega = x[n - 1]
        at = self._control_slices
        v_f, tau_m = control_rates(self, x, out, at, omega, abs(v), float(x[-2]), float(x[-1]))
        rotor, e_st = self.machine.rates(x[:n], i, v_f, tau_m)  # type: ignore[arg-type]
        out[:n] = rotor
        return out, e_st

    def drive(self, x: Array, V_t: float) -> tuple[float, float]:
        """``(tau_m, v_f)`` [pu]: the mechanical torque and the field voltage at ``x`` and
        the terminal voltage magnitude ``V_t`` [pu] (the references themselves where a
        governor or an exciter is absent)."""
        sg, se, _ = self._control_slices
        omega = np.array(x[len(self.machine.states) - 1])
        tau_m = float(x[-2]) if self.governor is None else float(self.governor.torque(x[sg], omega))
        v_f = float(x[-1]) if self.exciter is None else float(self.exciter.field(x[se], V_t))
        return tau_m, v_f

    def steady(self, v: complex, i: complex) -> Array:
        """The states at rest for the terminal voltage ``v`` and the stator current ``i``
        [pu, common frame]: the machine's, then the controls' and the references that hold
        them there (:func:`mgsim.physics.genset.control_steady`)."""
        rotor, v_f, tau_m = self.machine.steady(v, i)
        controls, P_ref, V_ref = control_steady(self, v_f, tau_m, abs(v))
        return np.concatenate([rotor, controls, [P_ref, V_ref]])
