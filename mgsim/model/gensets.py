"""The gensets' rotors and controls: the states of the synchronous-generator DGs that are not
network currents or voltages.

A genset DG's stator is its inductor branch (:class:`mgsim.model.components.FilterInductors`
with the machine's ``r_a`` and ``x'' / W_b`` in ohm and henry, :func:`stator_branch`), driven
by the sub-transient voltage ``e''`` instead of an inverter voltage. This component owns the
rest, in machine per unit (base ``"pu"``, scale 1): the rotor's six states, the governor's,
the exciter's, the stabilizer's and the two references
(:class:`mgsim.physics.network_genset.NetworkGenset`). Their equations are nonlinear, so the
component stamps nothing into the linear system: a model with a genset always takes the
engine's genset path (:mod:`mgsim.engine.genset_path`), which evaluates them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.components import Equations
from mgsim.model.layout import StateLayout
from mgsim.physics.network_genset import NetworkGenset
from mgsim.scenario.genset import network_genset
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]
Index = NDArray[np.intp]

PREFIX = "gen_"
"""Prefix of the genset state blocks in the layout (``gen_omega``, ``gen_delta``, ...)."""


def machine_current_base(s_rated: float, v_base: float) -> float:
    """The machine's current base ``2 S_rated / (3 V_base)`` [A] (amplitude-invariant
    transform, phase-peak voltage base ``v_base`` [V])."""
    return 2.0 * s_rated / (3.0 * v_base)


def stator_branch(unit: NetworkGenset, s_rated: float, v_base: float) -> tuple[float, float]:
    """``(r, L)`` [ohm, H] of the inductor branch that carries a genset's stator current:
    ``r_a`` and ``x'' / W_b`` (``x' / W_b`` for the two-axis model) on the machine's impedance
    base."""
    m = unit.machine.data
    z = v_base / machine_current_base(s_rated, v_base)
    return m.r_a * z, unit.machine.x_branch * z / m.omega_b


@dataclass(frozen=True)
class GensetRotors:
    """The rotor and control states of the gensets (module docstring).

    Attributes
    ----------
    ids
        Genset DG ids.
    at
        Their indices in the DG order.
    units
        Their models.
    s_rated
        Rated power of each machine, its base [VA].
    v_base
        The voltage base, the system's (phase peak) [V].
    """

    ids: tuple[str, ...]
    at: Index
    units: tuple[NetworkGenset, ...]
    s_rated: Array
    v_base: float
    kind: str = "genset"
    stamps_first: bool = False

    def names(self) -> list[str]:
        """Every state quantity of the gensets, in order of first appearance."""
        out: list[str] = []
        for unit in self.units:
            out += [s for s in unit.states if s not in out]
        return out

    def declare(self, layout: StateLayout) -> None:
        """One block per quantity, owned by the gensets that have it (dimensionless)."""
        for name in self.names():
            owners = tuple(d for d, u in zip(self.ids, self.units, strict=True)
                           if name in u.states)  # fmt: skip
            layout.add(PREFIX + name, self.kind, owners, base="pu")

    def stamp(self, eq: Equations) -> None:
        """Nothing: the equations are nonlinear (module docstring)."""
        del eq

    def indices(self, layout: StateLayout) -> list[Index]:
        """Each genset's state indices, in its own order (:attr:`NetworkGenset.states`)."""
        return [np.array([layout.index(PREFIX + s, d) for s in u.states], dtype=np.intp)
                for d, u in zip(self.ids, self.units, strict=True)]  # fmt: skip

    def current_base(self) -> Array:
        """Each machine's current base [A]."""
        return np.array([machine_current_base(float(s), self.v_base) for s in self.s_rated])

    def energy(self, x: Array, layout: StateLayout) -> Array:
        """The rotors' kinetic energy ``H S_rated omega^2`` [J] (``omega`` in pu), summed."""
        x = np.atleast_2d(x)
        omega = x[:, [layout.index(PREFIX + "omega", d) for d in self.ids]]
        H = np.array([u.machine.data.H for u in self.units])
        out: Array = omega**2 @ (H * self.s_rated)
        return out


def build_gensets(sc: Scenario, v_base: float, omega_b: float) -> GensetRotors | None:
    """The gensets of a validated scenario (None without one); ``omega_b`` [rad/s] the
    machines' base frequency, the system's nominal."""
    at = [k for k, dg in enumerate(sc.dgs) if dg.source == "synchronous_generator"]
    if not at:
        return None
    dgs = [sc.dgs[k] for k in at]
    return GensetRotors(
        ids=tuple(dg.id for dg in dgs),
        at=np.array(at, dtype=np.intp),
        units=tuple(network_genset(dg, omega_b) for dg in dgs),
        s_rated=np.array([float(dg.machine.S_rated) for dg in dgs if dg.machine is not None]),
        v_base=v_base,
    )
