"""Bus faults: an RL branch from a bus to ground, for each bus a ``bus_fault`` event names.

The branch ``L di_f/dt = v_bus - R i_f`` (``L = X / omega``, with the frame rotation) injects
``-i_f`` into its bus node while the fault is on. Off, it is decoupled from its bus and its
current, reset to zero when the fault clears, stays zero (it keeps ``di_f/dt = -omega i_f``:
a decoupled mode at ``-omega`` that ``mgsim eig`` shows, with the branch's states alone).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.components import Equations, dq_energy
from mgsim.model.layout import StateLayout

Array = NDArray[np.float64]
Index = NDArray[np.intp]


@dataclass(frozen=True)
class FaultBranches:
    """The fault branches of a network.

    Attributes
    ----------
    ids
        The faulted bus ids (one branch each).
    bus
        Bus index of each branch.
    omega
        Frame frequency [rad/s].
    active
        ``{bus id: (R [ohm], X [ohm])}`` of the faults on now.
    """

    ids: tuple[str, ...]
    bus: Index
    omega: float
    active: tuple[tuple[str, float, float], ...] = ()
    kind: str = "fault"
    stamps_first: bool = False

    def declare(self, layout: StateLayout) -> None:
        """States ``i_fd``, ``i_fq`` per faulted bus [A]."""
        for name in ("i_fd", "i_fq"):
            layout.add(name, self.kind, self.ids, base="i")

    def inductance(self) -> Array:
        """``L = X / omega`` of each branch on now, 0 for those off [H]."""
        on = {b: x for b, _, x in self.active}
        return np.array([on.get(b, 0.0) / self.omega for b in self.ids])

    def stamp(self, eq: Equations) -> None:
        """The branch equations, and the fault currents leaving their buses while on."""
        on = {b: (r, x) for b, r, x in self.active}
        lay = eq.layout
        live = np.array([b in on for b in self.ids], dtype=bool)
        L = np.array([on[b][1] / self.omega if b in on else 1.0 for b in self.ids])
        R = np.array([on[b][0] if b in on else 0.0 for b in self.ids])
        decay = np.where(live, -R / L, -self.omega)
        eq.rotate("i_fd", "i_fq", self.omega)
        for own, node in (("i_fd", "v_od"), ("i_fq", "v_oq")):
            rows, nodes = lay.indices(own), lay.indices(node)
            eq.add("A", rows, rows, decay)
            on_rows, buses = rows[live], self.bus[live]
            eq.add("A", on_rows, nodes[buses], 1.0 / L[live])
            eq.add("A", nodes[buses], on_rows, -eq.node_gain[buses])

    def energy(self, x: Array, layout: StateLayout) -> Array:
        """``3/4 L |i_f|^2`` per branch on now, summed [J]."""
        return dq_energy(x, layout, "i_fd", "i_fq", self.inductance())
