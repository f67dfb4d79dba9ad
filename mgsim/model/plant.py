"""Assemble the averaged plant, eqs (1)-(6), from a validated scenario (SI internally)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.components import (
    BusNodes,
    Component,
    FilterInductors,
    NetworkMatrices,
    RLLines,
    assemble,
)
from mgsim.model.faults import FaultBranches
from mgsim.model.gensets import GensetRotors, build_gensets, stator_branch
from mgsim.model.layout import StateLayout
from mgsim.model.load_branches import LoadBranches, build_branches
from mgsim.model.topology import Topology, build_topology
from mgsim.physics.backend import Backend
from mgsim.physics.per_unit import PerUnit
from mgsim.scenario.events import BusFault
from mgsim.scenario.scenario import Scenario
from mgsim.schedule.network import NetworkState

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Plant:
    """The averaged network of a scenario.

    Attributes
    ----------
    topology
        Component order and graphs (DG index == bus index).
    components
        The physical components, in state order (filters, bus nodes, lines).
    layout
        Addresses of the plant states, declared by the components.
    r_f, L_f, C_f
        Filter parameters per DG [ohm, H, F].
    r_l, L_l
        Line parameters [ohm, H].
    net
        Continuous-time matrices ``dx/dt = A x + B_u u + B_L i_L`` [SI].
    pu
        The per-unit base.
    scale
        Per-unit base of each state [A or V], shape ``(nx,)``: ``x_pu = x / scale``.
    """

    topology: Topology
    components: tuple[Component, ...]
    layout: StateLayout
    r_f: Array
    L_f: Array
    C_f: Array
    r_l: Array
    L_l: Array
    net: NetworkMatrices
    pu: PerUnit
    scale: Array

    @property
    def n(self) -> int:
        """Number of DGs (= buses)."""
        return len(self.topology.dg_ids)

    @property
    def m(self) -> int:
        """Number of lines."""
        return len(self.topology.line_ids)

    @property
    def sparse(self) -> bool:
        """Whether the matrices are sparse (the sparse engine's plant)."""
        return self.net.sparse

    @property
    def nx(self) -> int:
        """Number of plant states."""
        return self.layout.size

    def with_network(self, state: NetworkState) -> Plant:
        """This plant in the switched ``state``: the same states; tripped lines and DGs
        decoupled from their buses (:class:`RLLines`, :class:`FilterInductors`), the fault
        branches of the faults on coupled (:class:`FaultBranches`)."""

        def variant(c: Component) -> Component:
            if isinstance(c, RLLines):
                return dataclasses.replace(c, open=state.open_lines)
            if isinstance(c, FilterInductors):
                return dataclasses.replace(c, open=state.tripped_dgs)
            if isinstance(c, FaultBranches):
                return dataclasses.replace(c, active=state.faults)
            return c

        components = tuple(variant(c) for c in self.components)
        n = len(self.topology.dg_ids)
        layout, net = assemble(components, n, len(self.topology.bus_ids), Backend(self.sparse))
        return dataclasses.replace(self, components=components, layout=layout, net=net)

    @property
    def branches(self) -> LoadBranches | None:
        """The reactive loads' series branches (switch level), if any."""
        found = [c for c in self.components if isinstance(c, LoadBranches)]
        return found[0] if found else None

    @property
    def gensets(self) -> GensetRotors | None:
        """The gensets' rotor and control states, if the plant has gensets."""
        found = [c for c in self.components if isinstance(c, GensetRotors)]
        return found[0] if found else None

    @property
    def C_bus(self) -> Array:
        """Node capacitance of each bus [F] (bus order)."""
        nodes = [c for c in self.components if isinstance(c, BusNodes)]
        return nodes[0].C

    def energy(self, x: Array) -> Array:
        """Energy stored in the network at states ``x`` ``(k, nx)`` [J], shape ``(k,)``."""
        out: Array = np.sum([c.energy(x, self.layout) for c in self.components], axis=0)
        return out


def build_plant(sc: Scenario, topology: Topology | None = None, sparse: bool = False) -> Plant:
    """Assemble the plant of a validated scenario from its components (sparse matrices if
    ``sparse``)."""
    topo = topology or build_topology(sc)
    w = topo.pu.omega
    r_f = np.array([dg.filter.r for dg in sc.dgs])
    L_f = np.array([dg.filter.L for dg in sc.dgs])
    C_f = np.array([dg.filter.C for dg in sc.dgs])
    r_l = np.array([ln.r for ln in sc.lines])
    L_l = np.array([ln.L for ln in sc.lines])
    bus_index = {b: k for k, b in enumerate(topo.bus_ids)}
    dg_bus = np.array([bus_index[dg.bus] for dg in sc.dgs], dtype=np.intp)
    rotors = build_gensets(sc, topo.pu.v_base, w)
    if rotors is not None:  # a genset's inductor branch is its stator
        for k, unit, s_rated in zip(rotors.at, rotors.units, rotors.s_rated, strict=True):
            r_f[k], L_f[k] = stator_branch(unit, float(s_rated), topo.pu.v_base)
    components: tuple[Component, ...] = (
        FilterInductors(topo.dg_ids, dg_bus, r_f, L_f, w),
        BusNodes(topo.bus_ids, C_f[np.argsort(dg_bus)], w),
        RLLines(topo.line_ids, topo.line_from, topo.line_to, r_l, L_l, w),
    )
    if rotors is not None:
        components += (rotors,)
    branches = build_branches(sc, topo.bus_ids, w)
    if branches is not None:  # switch level: reactive loads as series branches with states
        components += (branches,)
    faulted = sorted({e.bus for e in sc.events if isinstance(e, BusFault)})
    if faulted:  # one fault branch per faulted bus, off at the start
        at = np.array([bus_index[b] for b in faulted], dtype=np.intp)
        components += (FaultBranches(tuple(faulted), at, w),)
    layout, net = assemble(components, len(topo.dg_ids), len(topo.bus_ids), Backend(sparse))
    scale = layout.scale(topo.pu.i_base, topo.pu.v_base)
    return Plant(topo, components, layout, r_f, L_f, C_f, r_l, L_l, net, topo.pu, scale)
