"""Assemble the averaged plant, eqs (1)-(6), from a validated scenario (SI internally)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.layout import StateLayout
from mgsim.model.topology import Topology, build_topology
from mgsim.physics.network import NetworkMatrices, network_matrices
from mgsim.physics.per_unit import PerUnit
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Plant:
    """The averaged network of a scenario.

    Attributes
    ----------
    topology
        Component order and graphs (DG index == bus index).
    layout
        Addresses of the plant states (blocks ``i_ad, i_aq, v_od, v_oq, i_ld, i_lq``).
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
    def nx(self) -> int:
        """Number of plant states."""
        return self.layout.size


def build_plant(sc: Scenario, topology: Topology | None = None) -> Plant:
    """Build the plant matrices and state layout of a validated scenario."""
    topo = topology or build_topology(sc)
    layout = StateLayout()
    for name in ("i_ad", "i_aq"):
        layout.add(name, "DG", topo.dg_ids)
    for name in ("v_od", "v_oq"):
        layout.add(name, "bus", topo.bus_ids)
    for name in ("i_ld", "i_lq"):
        layout.add(name, "line", topo.line_ids)
    r_f = np.array([dg.filter.r for dg in sc.dgs])
    L_f = np.array([dg.filter.L for dg in sc.dgs])
    C_f = np.array([dg.filter.C for dg in sc.dgs])
    r_l = np.array([ln.r for ln in sc.lines])
    L_l = np.array([ln.L for ln in sc.lines])
    net = network_matrices(r_f, L_f, C_f, r_l, L_l, topo.incidence, topo.pu.omega)
    n, m = len(topo.dg_ids), len(topo.line_ids)
    scale = np.concatenate(
        [
            np.full(2 * n, topo.pu.i_base),
            np.full(2 * n, topo.pu.v_base),
            np.full(2 * m, topo.pu.i_base),
        ]
    )
    return Plant(topo, layout, r_f, L_f, C_f, r_l, L_l, net, topo.pu, scale)
