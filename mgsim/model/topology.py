"""Index the scenario's components: DG, bus and line order, incidence and communication graph.

DG ``k`` sits at bus ``bus_of_dg[k]``; since the averaged model has one DG per bus, buses are
ordered like the DGs that sit on them, so DG index == bus index everywhere downstream.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.graph import incidence_matrix, weighted_adjacency
from mgsim.physics.per_unit import PerUnit, per_unit_base
from mgsim.scenario.control import ConsensusFBL
from mgsim.scenario.delays import link_delays, lossy_directions
from mgsim.scenario.events import link_name
from mgsim.scenario.scenario import Scenario


@dataclass(frozen=True)
class Topology:
    """Component order and graphs of a scenario (arrays indexed by DG = bus, and by line).

    Attributes
    ----------
    dg_ids, bus_ids, line_ids
        Names in model order; ``bus_ids[k]`` is the bus of ``dg_ids[k]``.
    line_from, line_to
        Bus index at each end of each line.
    incidence
        Bus-by-line incidence matrix (+1 at the sending bus).
    comm_adjacency
        Symmetric 0/1 adjacency of the communication graph between DGs.
    a_ij
        Symmetric matrix of primary-consensus weights a_ij on the communication links
        [1/s, before the controller's a_ij_scale]; zero off the links and on links with a DG
        that does not run ``consensus_fbl`` (the consensus term only couples DGs that run
        it; a genset runs no primary controller). A link without its own ``a_ij`` takes its
        first DG's controller's.
    comm_delay
        Symmetric matrix of link transport delays in control samples
        (:func:`mgsim.scenario.delays.link_delays`); zero off the links and where ``a_ij``
        is zero at build time (no consensus term to delay).
    comm_hold
        ``(n, n)`` directions ``i <- j`` whose lost primary messages are replaced by the last
        one received (``communication.on_loss: hold``; a state each): those with a loss
        model and a consensus term at build time.
    comm_lost
        ``(n, n)`` directions whose message is lost on the samples of this topology (set by
        the model of a network state, :meth:`mgsim.assembly.Model.in_network`).
    pu
        The per-unit base.
    """

    dg_ids: tuple[str, ...]
    bus_ids: tuple[str, ...]
    line_ids: tuple[str, ...]
    line_from: NDArray[np.intp]
    line_to: NDArray[np.intp]
    incidence: NDArray[np.float64]
    comm_adjacency: NDArray[np.float64]
    a_ij: NDArray[np.float64]
    comm_delay: NDArray[np.intp]
    pu: PerUnit
    comm_hold: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    comm_lost: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))


def build_topology(sc: Scenario) -> Topology:
    """Index a validated scenario's components and build its graphs."""
    dg_ids = tuple(dg.id for dg in sc.dgs)
    bus_ids = tuple(dg.bus for dg in sc.dgs)
    bus_index = {bus: k for k, bus in enumerate(bus_ids)}
    dg_index = {dg: k for k, dg in enumerate(dg_ids)}
    line_from = np.array([bus_index[ln.from_bus] for ln in sc.lines], dtype=np.intp)
    line_to = np.array([bus_index[ln.to] for ln in sc.lines], dtype=np.intp)
    n = len(dg_ids)

    specs = sc.dg_controllers()
    runs = np.array([isinstance(c, ConsensusFBL) and dg.source == "inverter"
                     for c, dg in zip(specs, sc.dgs, strict=True)])  # fmt: skip
    own_a = np.array([c.a_ij if isinstance(c, ConsensusFBL) else 0.0 for c in specs])
    if sc.communication.edges is None:
        ca, cb = line_from, line_to
        weights = own_a[ca]
    else:
        edges = sc.communication.edges
        ca = np.array([dg_index[e.from_dg] for e in edges], dtype=np.intp)
        cb = np.array([dg_index[e.to] for e in edges], dtype=np.intp)
        weights = np.array(
            [own_a[a] if e.a_ij is None else e.a_ij for a, e in zip(ca, edges, strict=True)]
        )
    weights = np.where(runs[ca] & runs[cb], weights, 0.0)
    delays = link_delays(sc)
    samples = np.array(
        [delays[link_name(dg_ids[a], dg_ids[b])] for a, b in zip(ca, cb, strict=True)]
    )
    delay = weighted_adjacency(n, ca, cb, np.where(weights != 0.0, samples, 0))
    return Topology(
        dg_ids=dg_ids,
        bus_ids=bus_ids,
        line_ids=tuple(ln.id for ln in sc.lines),
        line_from=line_from,
        line_to=line_to,
        incidence=incidence_matrix(n, line_from, line_to),
        comm_adjacency=weighted_adjacency(n, ca, cb, np.ones(len(ca))),
        a_ij=weighted_adjacency(n, ca, cb, weights),
        comm_delay=np.rint(delay).astype(np.intp),
        pu=per_unit_base(sc.base.s_base, sc.base.v_ll_rms, sc.base.f_nominal),
        comm_hold=_held(sc, dg_index, weighted_adjacency(n, ca, cb, weights) != 0.0),
        comm_lost=np.zeros((n, n), dtype=bool),
    )


def _held(sc: Scenario, index: dict[str, int], coupled: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The directions that hold their lost messages: lossy, with a consensus term."""
    out = np.zeros(coupled.shape, dtype=bool)
    if sc.communication.on_loss != "hold":
        return out
    for name in lossy_directions(sc):
        receiver, sender = name.split("<")
        out[index[receiver], index[sender]] = True
    return out & coupled
