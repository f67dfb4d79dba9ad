"""Physical components of the averaged network, eqs (1)-(6), behind one small interface.

A component is a group of like devices (as ANDES groups the devices of one model): it
declares its state blocks in the :class:`~mgsim.model.layout.StateLayout`, stamps its
equations into the linear system ``dx/dt = A x + B_u u + B_L i_L`` being assembled
(:class:`Equations`), and gives the energy it stores. The network is the sum of its
components (:func:`assemble`); a new device kind is one new class here.

In the common dq frame rotating at ``omega`` (amplitude-invariant transform) each state pair
``(d, q)`` obeys ``d/dt a_d = ... + omega a_q`` and ``d/dt a_q = ... - omega a_d``. Inputs:
the inverter voltages ``u = [v_ad; v_aq]`` [V] per DG and the load currents
``i_L = [i_Ld; i_Lq]`` [A] per bus.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mgsim.model.layout import StateLayout
from mgsim.physics.backend import DENSE, Backend, Matrix

Array = NDArray[np.float64]
Index = NDArray[np.intp]


@dataclass
class Equations:
    """The linear system being assembled, ``dx/dt = A x + B_u u + B_L i_L`` [SI].

    Components add their terms as entries (:meth:`add`); :func:`assemble` builds the
    matrices, dense or sparse (:class:`mgsim.physics.backend.Backend`), from them.

    Attributes
    ----------
    layout
        The state layout (complete before stamping starts).
    node_gain
        ``1 / C`` of each bus node [1/F], set by the node component: branches inject their
        currents into a node's voltage equation through it.
    entries
        Per matrix (``"A"`` [1/s], ``"B_u"`` [A/(V s)], ``"B_L"`` [V/(A s)]), the
        ``(rows, cols, values)`` added so far, in order. ``B_u`` has one column per DG and
        axis, ``B_L`` one per bus and axis.
    """

    layout: StateLayout
    node_gain: Array
    entries: dict[str, list[tuple[Index, Index, Array]]] = field(
        default_factory=lambda: {"A": [], "B_u": [], "B_L": []}
    )

    def add(self, matrix: str, rows: Index, cols: Index, values: Array | float) -> None:
        """Add ``values`` at ``(rows, cols)`` of ``matrix`` (summed with earlier entries)."""
        r = np.asarray(rows, dtype=np.intp)
        c = np.asarray(cols, dtype=np.intp)
        v = np.broadcast_to(np.asarray(values, dtype=np.float64), r.shape)
        self.entries[matrix].append((r, c, v))

    def rotate(self, d: str, q: str, omega: float) -> None:
        """The frame terms ``+omega a_q`` on the d rows and ``-omega a_d`` on the q rows."""
        rd, rq = self.layout.indices(d), self.layout.indices(q)
        self.add("A", rd, rq, omega)
        self.add("A", rq, rd, -omega)

    def matrix(self, name: str, shape: tuple[int, int], backend: Backend) -> Matrix:
        """The assembled matrix ``name`` of ``shape``."""
        parts = self.entries[name]
        if not parts:
            return backend.zeros(*shape)
        rows = np.concatenate([p[0] for p in parts])
        cols = np.concatenate([p[1] for p in parts])
        vals = np.concatenate([p[2] for p in parts])
        return backend.from_entries(rows, cols, vals, shape)


class Component(Protocol):
    """One kind of physical device, for all its instances.

    ``stamps_first`` marks the node component: it stamps before the others, whatever the
    order of the state blocks, because it sets the gains they inject through.
    """

    @property
    def kind(self) -> str:
        """Component kind used in state names and messages."""

    @property
    def stamps_first(self) -> bool:
        """Whether this component stamps before the others."""

    def declare(self, layout: StateLayout) -> None:
        """Add the component's state blocks to ``layout``."""

    def stamp(self, eq: Equations) -> None:
        """Add the component's terms to the equations."""

    def energy(self, x: Array, layout: StateLayout) -> Array:
        """Energy stored at states ``x`` ``(k, size)`` [J], shape ``(k,)``."""


@dataclass(frozen=True)
class BusNodes:
    """The filter capacitors at the buses, eqs (3)-(4): ``C dv_o/dt = sum of injections``.

    The load current of each bus leaves its node (the ``B_L`` columns).
    """

    ids: tuple[str, ...]
    C: Array
    omega: float
    kind: str = "bus"
    stamps_first: bool = True

    def declare(self, layout: StateLayout) -> None:
        """States ``v_od``, ``v_oq`` per bus [V]."""
        for name in ("v_od", "v_oq"):
            layout.add(name, self.kind, self.ids, base="v")

    def stamp(self, eq: Equations) -> None:
        """Frame rotation and the load currents (the branches stamp their own currents)."""
        eq.node_gain = 1.0 / self.C
        eq.rotate("v_od", "v_oq", self.omega)
        n = len(self.ids)
        for axis, name in enumerate(("v_od", "v_oq")):
            eq.add("B_L", eq.layout.indices(name), axis * n + np.arange(n), -eq.node_gain)

    def energy(self, x: Array, layout: StateLayout) -> Array:
        """``3/4 C |v_o|^2`` per bus, summed [J]."""
        return dq_energy(x, layout, "v_od", "v_oq", self.C)


@dataclass(frozen=True)
class FilterInductors:
    """The inverters' filter inductors, eqs (1)-(2): ``L_f di_a/dt = v_a - r_f i_a - v_o``.

    Attributes
    ----------
    ids
        DG ids.
    bus
        Index of each DG's bus in the bus order.
    r, L
        Filter resistance [ohm] and inductance [H] per DG.
    omega
        Frame frequency [rad/s].
    open
        DGs whose breaker is open (tripped): the inductor keeps its own ``L di/dt = -r i``
        (and the rotation), decoupled from its bus and its inverter voltage, so a current
        reset to zero stays zero.
    """

    ids: tuple[str, ...]
    bus: Index
    r: Array
    L: Array
    omega: float
    open: frozenset[str] = frozenset()
    kind: str = "DG"
    stamps_first: bool = False

    def declare(self, layout: StateLayout) -> None:
        """States ``i_ad``, ``i_aq`` per DG [A]."""
        for name in ("i_ad", "i_aq"):
            layout.add(name, self.kind, self.ids, base="i")

    def stamp(self, eq: Equations) -> None:
        """The inductor equations, the inverter-voltage inputs and the injection at the bus."""
        lay, n = eq.layout, len(self.ids)
        on = np.array([ident not in self.open for ident in self.ids], dtype=bool)
        eq.rotate("i_ad", "i_aq", self.omega)
        for axis, (own, node) in enumerate((("i_ad", "v_od"), ("i_aq", "v_oq"))):
            rows, nodes = lay.indices(own), lay.indices(node)[self.bus]
            eq.add("A", rows, rows, -(self.r / self.L))
            eq.add("A", rows[on], nodes[on], -(1.0 / self.L[on]))
            eq.add("B_u", rows[on], axis * n + np.arange(n)[on], 1.0 / self.L[on])
            eq.add("A", nodes[on], rows[on], eq.node_gain[self.bus[on]])

    def energy(self, x: Array, layout: StateLayout) -> Array:
        """``3/4 L_f |i_a|^2`` per DG, summed [J]."""
        return dq_energy(x, layout, "i_ad", "i_aq", self.L)


@dataclass(frozen=True)
class RLLines:
    """The dynamic RL lines, eqs (5)-(6): ``L di_l/dt = v_from - v_to - r i_l``.

    Attributes
    ----------
    ids
        Line ids.
    line_from, line_to
        Bus index at the sending and at the receiving end of each line.
    r, L
        Line resistance [ohm] and inductance [H].
    omega
        Frame frequency [rad/s].
    open
        Lines out of the network (tripped): each keeps its own ``L di/dt = -r i`` (and the
        frame rotation), decoupled from its buses, so a current reset to zero stays zero.
    """

    ids: tuple[str, ...]
    line_from: Index
    line_to: Index
    r: Array
    L: Array
    omega: float
    open: frozenset[str] = frozenset()
    kind: str = "line"
    stamps_first: bool = False

    def declare(self, layout: StateLayout) -> None:
        """States ``i_ld``, ``i_lq`` per line [A]."""
        for name in ("i_ld", "i_lq"):
            layout.add(name, self.kind, self.ids, base="i")

    def stamp(self, eq: Equations) -> None:
        """The line equations and the line currents leaving their end buses."""
        lay = eq.layout
        closed = np.array([ident not in self.open for ident in self.ids], dtype=bool)
        a, b = self.line_from[closed], self.line_to[closed]
        eq.rotate("i_ld", "i_lq", self.omega)
        for own, node in (("i_ld", "v_od"), ("i_lq", "v_oq")):
            rows, nodes = lay.indices(own), lay.indices(node)
            eq.add("A", rows, rows, -(self.r / self.L))
            on = rows[closed]
            eq.add("A", on, nodes[a], 1.0 / self.L[closed])
            eq.add("A", on, nodes[b], -(1.0 / self.L[closed]))
            eq.add("A", nodes[a], on, -eq.node_gain[a])
            eq.add("A", nodes[b], on, eq.node_gain[b])

    def energy(self, x: Array, layout: StateLayout) -> Array:
        """``3/4 L |i_l|^2`` per line, summed [J]."""
        return dq_energy(x, layout, "i_ld", "i_lq", self.L)


def dq_energy(x: Array, layout: StateLayout, d: str, q: str, inertia: Array) -> Array:
    """``3/4 sum_k c_k (a_d,k^2 + a_q,k^2)``: the 3/2 power factor of the amplitude-invariant
    transform times ``c a^2 / 2``."""
    x = np.atleast_2d(x)
    sq = x[:, layout[d]] ** 2 + x[:, layout[q]] ** 2
    out: Array = 0.75 * (sq @ inertia)
    return out


@dataclass(frozen=True)
class NetworkMatrices:
    """``dx/dt = A x + B_u u + B_L i_L`` of the assembled network [SI]: numpy arrays, or
    scipy CSR arrays for a sparse plant (``sparse``)."""

    A: Matrix
    B_u: Matrix
    B_L: Matrix
    sparse: bool = False


def assemble(
    components: Sequence[Component], n_dg: int, n_bus: int, backend: Backend = DENSE
) -> tuple[StateLayout, NetworkMatrices]:
    """Declare every component's states, then stamp every component's equations.

    States are declared in the order of ``components``; the node component stamps first
    (it sets the node gains the branches inject through).

    Returns
    -------
    tuple
        The layout and the matrices: ``A`` ``(nx, nx)``, ``B_u`` ``(nx, 2 n_dg)``,
        ``B_L`` ``(nx, 2 n_bus)``, dense or sparse as ``backend``.
    """
    layout = StateLayout()
    for c in components:
        c.declare(layout)
    nx = layout.size
    eq = Equations(layout, np.zeros(0))
    for c in sorted(components, key=lambda c: not c.stamps_first):
        c.stamp(eq)
    return layout, NetworkMatrices(
        eq.matrix("A", (nx, nx), backend),
        eq.matrix("B_u", (nx, 2 * n_dg), backend),
        eq.matrix("B_L", (nx, 2 * n_bus), backend),
        backend.sparse,
    )
