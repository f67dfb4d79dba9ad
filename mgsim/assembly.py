"""The assembly: a validated scenario becomes a model (components, control laws, secondary
references, schedule). This layer sits above the plant, the controllers and the secondary
control, and below the engine; nothing below imports it."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mgsim.control import ControlLaw, build_primary_law
from mgsim.model.layout import StateLayout
from mgsim.model.limits import Limits, build_limits
from mgsim.model.loads import LoadSet, build_loads
from mgsim.model.plant import Plant, build_plant
from mgsim.scenario.engine_choice import uses_sparse_engine
from mgsim.scenario.scenario import Scenario
from mgsim.schedule import (
    DgSwitch,
    FaultSwitch,
    LineSwitch,
    LoadChange,
    NetworkState,
    Schedule,
    Segment,
    StateReset,
    build_schedule,
)

Array = NDArray[np.float64]


class SecondaryRecord(Protocol):
    """What the engine reads from a secondary update (``mgsim.secondary.SecondaryUpdate``)."""

    time: float
    apply_time: float
    iterations: int
    converged: bool
    K_u: Array
    P_ref: Array
    delta: Array
    v_ref_dq: Array
    consensus_error: float


@dataclass(frozen=True)
class Model:
    """Everything the engine needs, built once from a validated scenario.

    Attributes
    ----------
    scenario
        The scenario.
    plant, loads, law
        Plant matrices, load schedule and primary control law.
    layout
        Addresses of the closed-loop state ``[x; z]`` (plant, then controller blocks).
    schedule
        Sample grid, compiled events, reference-update samples, segments.
    stride
        Output stride (store ``k = 0, stride, 2 stride, ...``).
    updates
        Secondary updates in time order; ``updates[0]`` is the one at ``t = 0``, whose
        references define the initial steady state.
    control
        ``"sampled"`` or ``"continuous"``: how the primary law acts.
    between_samples
        Whether the metrics include the continuous-time peaks between samples.
    """

    scenario: Scenario
    plant: Plant
    loads: LoadSet
    law: ControlLaw
    layout: StateLayout
    schedule: Schedule
    stride: int
    updates: tuple[SecondaryRecord, ...]
    control: str = "sampled"
    between_samples: bool = True
    limits: Limits | None = None
    """The inverter limits (None: none; the law is then linear)."""
    networks: dict[NetworkState, Model] = field(default_factory=dict, compare=False, repr=False)
    """Variants of this model with lines out (:meth:`in_network`), built once each."""

    @property
    def T_s(self) -> float:
        """Control sample time [s]."""
        return self.schedule.T_s

    @property
    def n_samples(self) -> int:
        """Number of control samples ``N``; the run covers ``t_0 = 0 ... t_N``."""
        return self.schedule.n_samples

    @property
    def apply_k(self) -> NDArray[np.int64]:
        """Sample from which each update's references apply."""
        return self.schedule.apply_k

    @property
    def size(self) -> int:
        """Closed-loop state size ``nx + nz``."""
        return self.layout.size

    @property
    def scale(self) -> Array:
        """Per-unit base of each closed-loop state [V or A (or V s, A s for integrators)]."""
        return self.layout.scale(self.plant.pu.i_base, self.plant.pu.v_base)

    def reference_index(self, k: NDArray[np.int64]) -> NDArray[np.int64]:
        """Index of the update whose references are in effect at samples ``k``."""
        idx = np.searchsorted(self.apply_k, k, side="right") - 1
        out: NDArray[np.int64] = np.maximum(idx, 0).astype(np.int64)
        return out

    def references(self, k: NDArray[np.int64]) -> Array:
        """Bus-voltage references ``[v_d*; v_q*]`` [V] at samples ``k``, shape ``(len, 2n)``."""
        v = np.stack([u.v_ref_dq for u in self.updates])[self.reference_index(k)]
        out: Array = np.concatenate([v[..., 0], v[..., 1]], axis=-1) * self.plant.pu.v_base
        return out

    def in_network(self, state: NetworkState) -> Model:
        """This (as built) model in the switched state ``state`` (itself when intact): the
        plant with its lines out and faults on (:meth:`mgsim.model.plant.Plant.with_network`),
        the primary law without the failed links' consensus terms; loads and schedule
        shared. The controllers keep their model of the whole electrical network: nothing
        tells them of a trip or a fault."""
        if state.intact:
            return self
        found = self.networks.get(state)
        if found is None:
            physical = dataclasses.replace(state, lost=frozenset())
            lossless = self.in_network(physical) if state.lost else None  # shares its plant
            plant = self.plant.with_network(state) if lossless is None else lossless.plant
            links = state.failed_links | _links_of(self, state.left_dgs)
            law = _law_without(self, links, state.lost) if links or state.lost else self.law
            found = self.networks[state] = dataclasses.replace(self, plant=plant, law=law)
        return found

    def at(self, k: int) -> Model:
        """The model in effect at sample ``k``: its network (:meth:`in_network`)."""
        return self.in_network(self.schedule.network(k))

    @property
    def switching(self) -> bool:
        """Whether the inverters are PWM bridges (``simulation.model: switching``)."""
        return self.scenario.simulation.model == "switching"

    def per_sample(self, segment: Segment) -> bool:
        """Whether a segment needs the general per-sample path (its system is nonlinear:
        constant-power loads, gensets) rather than the exact linear maps."""
        del segment  # every segment of a model with constant-power loads or gensets
        return self.loads.nonlinear or self.plant.gensets is not None

    def breakpoints(self) -> list[int]:
        """Samples where the closed-loop map changes (see :meth:`Schedule.breakpoints`)."""
        return self.schedule.breakpoints()


def _default_secondary(sc: Scenario) -> tuple[Any, Sequence[float]]:
    from mgsim.secondary import SecondaryController, update_times

    return SecondaryController(sc), list(update_times(sc))


def inverter_groups(sc: Scenario) -> tuple[tuple[str, Any, tuple[str, ...]], ...]:
    """The controller groups with the gensets left out (a genset runs no primary
    controller: its law rows stay zero, :func:`mgsim.control.build_primary_law`)."""
    gensets = {dg.id for dg in sc.dgs if dg.source == "synchronous_generator"}
    groups = ((name, spec, tuple(d for d in dgs if d not in gensets))
              for name, spec, dgs in sc.controller_groups())  # fmt: skip
    return tuple(g for g in groups if g[2])


def control_layout(plant: Plant, law: ControlLaw) -> StateLayout:
    """The closed-loop layout: the plant's blocks, then the controller's."""
    layout = plant.layout.extended()
    owners = law.owners or tuple(plant.topology.dg_ids for _ in law.blocks)
    for name, unit, who in zip(law.blocks, law.units, owners, strict=True):
        layout.add(name, "DG", who, base=unit)
    return layout


def build_model(
    sc: Scenario,
    secondary: Callable[[Scenario], tuple[Any, Sequence[float]]] | None = None,
) -> Model:
    """Assemble the model of a validated scenario.

    Parameters
    ----------
    sc
        The scenario.
    secondary
        Optional factory returning ``(controller, update times)``; the controller's
        ``update(time, p_load)`` returns a :class:`SecondaryRecord`. Defaults to
        :mod:`mgsim.secondary`.
    """
    plant = build_plant(sc, sparse=uses_sparse_engine(sc))
    schedule = build_schedule(sc)
    changes = [c for c in schedule.changes if isinstance(c, LoadChange)]
    loads = build_loads(sc, plant.topology.bus_ids, changes)
    if plant.branches is not None:  # switch level: these loads are branches with states
        branch = np.zeros(plant.n, dtype=bool)
        branch[plant.branches.at] = True
        loads = dataclasses.replace(loads, branch=branch)
    law = build_primary_law(plant, inverter_groups(sc), sc.simulation.T_s)
    controller, times = (secondary or _default_secondary)(sc)
    updates = []
    for t in sorted(times):
        p, _ = loads.powers(np.array([schedule.sample(float(t))]))
        updates.append(controller.update(float(t), p[0]))
    if not updates or updates[0].time != 0.0:
        raise ValueError("the secondary control must provide an update at t = 0")
    apply_k = np.array([schedule.sample(u.apply_time) for u in updates], dtype=np.int64)
    order = np.argsort(apply_k, kind="stable")
    layout = control_layout(plant, law)
    schedule = dataclasses.replace(schedule, resets=line_resets(plant, schedule, layout))
    return Model(
        scenario=sc,
        plant=plant,
        loads=loads,
        law=law,
        layout=layout,
        schedule=schedule.with_updates([updates[i].apply_time for i in order]),
        stride=sc.simulation.output_stride,
        updates=tuple(updates[i] for i in order),
        control=sc.simulation.control,
        between_samples=not plant.sparse
        and plant.gensets is None  # nonlinear: no exact continuous solution to take peaks of
        and sc.simulation.model == "averaged"
        and _between_samples(sc.metrics.between_samples, layout.size),
        limits=build_limits(sc, plant.pu),
    )


def _links_of(model: Model, dgs: frozenset[str]) -> frozenset[str]:
    """The communication links (``"A-B"``) of the agents ``dgs``."""
    topo = model.plant.topology
    adjacency, ids = topo.comm_adjacency, topo.dg_ids
    return frozenset(
        "-".join(sorted((ids[i], ids[j])))
        for i in range(len(ids))
        for j in range(i + 1, len(ids))
        if adjacency[i, j] and (ids[i] in dgs or ids[j] in dgs)
    )


def _law_without(
    model: Model, links: frozenset[str], lost: frozenset[str] = frozenset()
) -> ControlLaw:
    """The primary law of ``model`` with the consensus terms of ``links`` (``"A-B"``) gone
    and the messages ``lost`` (``"receiver<sender"``) replaced by the held ones (``hold``)
    or their terms left out (``drop``): the same law, built on a topology that says so."""
    topo = model.plant.topology
    index = {d: k for k, d in enumerate(topo.dg_ids)}
    a_ij, adjacency = topo.a_ij.copy(), topo.comm_adjacency.copy()
    for link in links:
        i, j = (index[d] for d in link.split("-"))
        a_ij[i, j] = a_ij[j, i] = adjacency[i, j] = adjacency[j, i] = 0.0
    missing = np.zeros_like(topo.comm_hold)
    for message in lost:
        i, j = (index[d] for d in message.split("<"))
        if topo.comm_hold[i, j]:
            missing[i, j] = True
        else:  # dropped: no term from this neighbour on this sample
            a_ij[i, j] = 0.0
    cut = dataclasses.replace(topo, a_ij=a_ij, comm_adjacency=adjacency, comm_lost=missing)
    plant = dataclasses.replace(model.plant, topology=cut)
    sc = model.scenario
    return build_primary_law(plant, inverter_groups(sc), sc.simulation.T_s)


def line_resets(
    plant: Plant, schedule: Schedule, layout: StateLayout
) -> tuple[tuple[int, StateReset], ...]:
    """The state resets of the switches (one per sample). An ideal breaker interrupts the
    current at once: a tripped line's ``i_ld, i_lq``, a cleared fault's ``i_fd, i_fq``, a
    tripped DG's ``i_ad, i_aq`` become 0 on their sample; a reconnected DG's controller
    states are re-initialized to zero (its integrators do not carry what they wound up while
    it was out)."""
    cut = [(c.k, f"line {c.line} tripped", "i_ld", c.line)
           for c in schedule.switches(LineSwitch) if c.opens]  # fmt: skip
    cut += [(c.k, f"fault at {c.bus} cleared", "i_fd", c.bus)
            for c in schedule.switches(FaultSwitch) if not c.on]  # fmt: skip
    dgs = schedule.switches(DgSwitch)
    cut += [(c.k, f"DG {c.dg} tripped", "i_ad", c.dg) for c in dgs if c.trips]
    by_sample: dict[int, list[tuple[str, str, str]]] = {}
    for k, what, state, owner in cut:
        by_sample.setdefault(k, []).append((what, state, owner))
    resets: dict[int, tuple[list[int], str]] = {}
    for k, items in by_sample.items():
        idx = [plant.layout.index(d[:-1] + ax, who) for _, d, who in items for ax in "dq"]
        resets[k] = (idx, "; ".join(what for what, _, _ in items) + ": current interrupted")
    controller = layout.blocks[len(plant.layout.blocks) :]
    for back in (c for c in dgs if not c.trips):
        idx = [layout.index(b.name, back.dg) for b in controller if back.dg in b.owners]
        old, why = resets.get(back.k, ([], ""))
        what = f"DG {back.dg} reconnected: its controller states re-initialized to zero"
        resets[back.k] = (old + idx, f"{why}; {what}" if why else what)
    return tuple(
        (k, StateReset(np.array(idx, dtype=np.intp), np.zeros(len(idx)), reason))
        for k, (idx, reason) in sorted(resets.items())
        if k < schedule.n_samples  # at the end of the run (a fault cut by --t-end): none
    )


BETWEEN_SAMPLES_AUTO_MAX_STATES = 300
"""``metrics.between_samples: auto`` computes the peaks between samples up to this size."""


def _between_samples(setting: str | bool, size: int) -> bool:
    """Whether to compute the peaks between samples for a closed loop of ``size`` states."""
    if setting == "auto":
        return size <= BETWEEN_SAMPLES_AUTO_MAX_STATES
    return bool(setting)
