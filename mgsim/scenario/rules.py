"""Cross-field rules of the scenario format, checked once every field is valid on its own."""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

from mgsim.physics.graph import is_connected
from mgsim.scenario.base import Loc, unknown
from mgsim.scenario.consensus_timing import timing_problems
from mgsim.scenario.delays import delay_problems
from mgsim.scenario.engine_choice import constant_power_buses, sparse_limits
from mgsim.scenario.events import EventBase, LoadRamp, LoadShed, LoadStep
from mgsim.scenario.genset import genset_engine_problems, genset_problems
from mgsim.scenario.limits import limit_problems
from mgsim.scenario.protection import protection_problems
from mgsim.scenario.pwm import pwm_problems
from mgsim.scenario.switching import communication_links, switching_problems

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario


def cross_field_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Yield ``(field path, message)`` for every cross-field rule the scenario breaks.

    The rules: unique ids; references to existing buses and DGs; one DG per bus; connected
    network and communication graph; no self-loops or duplicate lines or links; reserved
    options rejected; ``T_s`` below the horizon; sample and update counts a run can hold;
    events inside the horizon, not repeated exactly and not overlapping on one bus; ramps
    ending after they start; a periodic secondary period of at least ``T_s``; total load
    never above total ``P_max``; continuous control only without constant-power loads; the
    stationary-frame hold only with sampled control and without constant-power loads, its
    compensation only with it; the sparse engine only where it runs; relays on existing
    lines and DGs, one of a kind per device; line trips and recloses in a possible order,
    never splitting the network; link delays of whole samples; consensus timing.
    """
    yield from _reserved_options(sc)
    yield from _engine_support(sc)
    yield from _unique_ids(sc)
    bus_ids = {b.id for b in sc.buses}
    dg_ids = {d.id for d in sc.dgs}
    yield from _references(sc, bus_ids, dg_ids)
    yield from _network_shape(sc, bus_ids, dg_ids)
    yield from _timing(sc)
    yield from _sample_counts(sc)
    yield from _feasibility(sc)
    yield from _controller_groups(sc, dg_ids)
    for rules in (protection_problems, switching_problems, delay_problems, timing_problems,
                  pwm_problems):  # fmt: skip
        yield from rules(sc)
    yield from limit_problems(sc)


def _reserved_options(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    problems = list(genset_problems(sc.dgs))
    yield from problems
    if not problems:
        yield from genset_engine_problems(sc)


def _engine_support(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Combinations the engine cannot run, found here rather than at run time."""
    buses = constant_power_buses(sc)
    if sc.simulation.control == "continuous" and buses:
        yield (
            ("simulation", "control"),
            "continuous control is not available with constant-power loads (at "
            f"{', '.join(buses)}): the continuous engine integrates an LTI closed loop, "
            "which a constant-power load is not; use 'sampled' or another load model",
        )
    yield from _hold_support(sc, buses)
    if sc.simulation.engine == "sparse":
        for loc, reason in sparse_limits(sc):
            yield (
                loc or ("simulation", "engine"),
                f"engine 'sparse' is not available here: {reason}; use engine 'dense' or 'auto'",
            )


def _hold_support(sc: Scenario, constant_power: list[str]) -> Iterator[tuple[Loc, str]]:
    """``simulation.hold`` and ``hold_compensation``: where the engine has the hold."""
    sim = sc.simulation
    if sim.hold == "stationary_frame":
        if sim.control == "continuous":
            yield (
                ("simulation", "hold"),
                "hold 'stationary_frame' needs simulation.control 'sampled': continuous "
                "control holds nothing; use hold 'rotating_frame' (the default)",
            )
        elif constant_power:
            yield (
                ("simulation", "hold"),
                "hold 'stationary_frame' is not available with constant-power loads yet (at "
                f"{', '.join(constant_power)}): their per-sample path holds the inverter "
                "voltage in the rotating frame only; use hold 'rotating_frame' or another "
                "load model",
            )
    if sim.hold_compensation != "none" and sim.hold != "stationary_frame":
        yield (
            ("simulation", "hold_compensation"),
            f"hold_compensation {sim.hold_compensation!r} advances a voltage held in the "
            f"stationary frame; with hold {sim.hold!r} there is nothing to compensate: set "
            "simulation.hold: stationary_frame or hold_compensation: none",
        )


def _duplicates(ids: list[str]) -> Iterator[tuple[int, str]]:
    seen: set[str] = set()
    for i, ident in enumerate(ids):
        if ident in seen:
            yield i, ident
        seen.add(ident)


def _unique_ids(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    for group, items in (("dgs", sc.dgs), ("buses", sc.buses), ("lines", sc.lines)):
        for i, ident in _duplicates([item.id for item in items]):
            yield ((group, i, "id"), f"duplicate id {ident!r}")


def _references(sc: Scenario, bus_ids: set[str], dg_ids: set[str]) -> Iterator[tuple[Loc, str]]:
    for i, dg in enumerate(sc.dgs):
        if dg.bus not in bus_ids:
            yield (("dgs", i, "bus"), unknown("bus", dg.bus, bus_ids))
    for i, line in enumerate(sc.lines):
        for key, ident in (("from", line.from_bus), ("to", line.to)):
            if ident not in bus_ids:
                yield (("lines", i, key), unknown("bus", ident, bus_ids))
    for i, edge in enumerate(sc.communication.edges or ()):
        for key, ident in (("from", edge.from_dg), ("to", edge.to)):
            if ident not in dg_ids:
                yield (("communication", "edges", i, key), unknown("DG", ident, dg_ids))
    lines = {ln.id for ln in sc.lines}
    links = communication_links(sc)
    known = {"bus": bus_ids, "DG": dg_ids, "line": lines, "fault": bus_ids, "link": links}
    has_load = {b.id: b.load is not None for b in sc.buses}
    for i, event in enumerate(sc.events):
        kind, ident = event.target()
        field = event.target_field
        if ident not in known[kind]:
            label = "bus" if kind == "fault" else kind
            yield (("events", i, field), unknown(label, ident, known[kind]))
        elif event.changes_load and not has_load[ident]:
            yield (("events", i, field), f"bus {ident!r} has no load to change")
    slack = sc.secondary.slack
    if slack != "auto" and slack not in dg_ids:
        yield (("secondary", "slack"), unknown("DG", slack, dg_ids))


def _network_shape(sc: Scenario, bus_ids: set[str], dg_ids: set[str]) -> Iterator[tuple[Loc, str]]:
    dgs_at: dict[str, list[str]] = {b: [] for b in bus_ids}
    for i, dg in enumerate(sc.dgs):
        if dg.bus in dgs_at:
            if dgs_at[dg.bus]:
                yield (
                    ("dgs", i, "bus"),
                    f"bus {dg.bus!r} already has DG {dgs_at[dg.bus][0]!r}; the averaged model "
                    "allows one DG per bus",
                )
            dgs_at[dg.bus].append(dg.id)
    for j, bus in enumerate(sc.buses):
        if bus.id in dgs_at and not dgs_at[bus.id] and bus.id not in {b.id for b in sc.buses[:j]}:
            yield (
                ("buses", j, "id"),
                f"bus {bus.id!r} has no DG; the averaged model (eqs 1-6) needs a DG filter "
                "capacitor at every bus",
            )

    pairs: dict[frozenset[str], int] = {}
    for i, line in enumerate(sc.lines):
        if line.from_bus == line.to:
            yield (
                ("lines", i, "to"),
                f"line {line.id!r} joins bus {line.to!r} to itself",
            )
            continue
        pair = frozenset((line.from_bus, line.to))
        if pair in pairs:
            yield (
                ("lines", i),
                f"line {line.id!r} duplicates line {sc.lines[pairs[pair]].id!r} between "
                f"{line.from_bus!r} and {line.to!r}; merge them into one equivalent line",
            )
        pairs.setdefault(pair, i)
    line_edges = [(ln.from_bus, ln.to) for ln in sc.lines]
    if bus_ids and not is_connected(bus_ids, line_edges):
        yield (
            ("lines",),
            "the electrical network is not connected: every bus must be reachable "
            "from every other through lines",
        )

    yield from _communication_shape(sc, dg_ids)


def _communication_shape(sc: Scenario, dg_ids: set[str]) -> Iterator[tuple[Loc, str]]:
    if sc.communication.edges is None:
        # The default graph is the line graph between the DGs' buses: connected whenever the
        # network is and every bus has its DG, which _network_shape already checks.
        return
    comm_edges = []
    links: dict[frozenset[str], int] = {}
    for i, edge in enumerate(sc.communication.edges):
        if edge.from_dg == edge.to:
            yield (
                ("communication", "edges", i, "to"),
                f"communication link joins DG {edge.to!r} to itself",
            )
            continue
        pair = frozenset((edge.from_dg, edge.to))
        if pair in links:
            yield (
                ("communication", "edges", i),
                f"duplicate communication link between {edge.from_dg!r} and {edge.to!r}",
            )
        links.setdefault(pair, i)
        comm_edges.append((edge.from_dg, edge.to))
    if len(dg_ids) > 1 and not is_connected(dg_ids, comm_edges):
        yield (
            ("communication", "edges"),
            "the communication graph is not connected: every DG must be reachable "
            "from every other through links",
        )


def _timing(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    horizon = sc.simulation.horizon
    if sc.simulation.T_s >= horizon:
        yield (
            ("simulation", "T_s"),
            f"T_s = {sc.simulation.T_s:g} s must be shorter than the horizon ({horizon:g} s)",
        )
    update = sc.secondary.update
    if update.policy == "periodic" and update.period < sc.simulation.T_s:
        yield (
            ("secondary", "update", "period"),
            f"period {update.period:g} s is shorter than T_s ({sc.simulation.T_s:g} s)",
        )
    for i, event in enumerate(sc.events):
        if not isinstance(event, LoadRamp):
            if event.start_time >= horizon:
                yield (
                    ("events", i, "time"),
                    f"time {event.start_time:g} s is not inside the horizon (0 to {horizon:g} s)",
                )
        else:
            if event.end <= event.start:
                yield (
                    ("events", i, "end"),
                    f"ramp ends at {event.end:g} s, not after its start ({event.start:g} s)",
                )
            if event.end > horizon:
                yield (
                    ("events", i, "end"),
                    f"ramp end {event.end:g} s is past the horizon ({horizon:g} s)",
                )
    yield from _overlaps(sc)


def _overlaps(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Exact duplicates, and events on one target whose spans meet (two instantaneous events
    at one time excepted): one sort per target, O(n log n) in the number of events.

    Each event is reported at most once, at the later of the two entries, naming the
    earlier (a ramp over a thousand steps is one message, not a thousand).
    """
    reported: set[int] = set()
    first: dict[EventBase, int] = {}
    by_target: dict[tuple[str, str], list[tuple[float, float, int]]] = {}
    for i, event in enumerate(sc.events):
        j = first.setdefault(event, i)
        if j != i:
            yield (("events", i), f"repeats events[{j}] exactly: remove one of the two")
            continue
        t0, t1 = event.span()
        by_target.setdefault(event.target(), []).append((t0, t1, i))
    for (kind, ident), spans in by_target.items():
        spans.sort()
        reach: tuple[float, bool, int] | None = None  # (end, instantaneous, index): furthest
        for t0, t1, i in spans:
            overlap = reach is not None and t0 <= reach[0] and (t0 < t1 or not reach[1])
            j, k = sorted((i, reach[2])) if reach is not None else (i, i)
            if overlap and k not in reported:
                reported.add(k)
                on, why = kind, "one load cannot step and ramp at the same time"
                if kind == "fault":
                    on, why = "bus", "two faults on one bus cannot overlap"
                yield (("events", k), f"overlaps event {j} on {on} {ident!r}: {why}")
            # Furthest end first; at a tie a ramp (which overlaps a step there) wins.
            if reach is None or (t1, t0 < t1) > (reach[0], not reach[1]):
                reach = (t1, t0 == t1, i)


MAX_CONTROL_SAMPLES = 100_000_000
"""Most control samples (``horizon / T_s``) a run may take: 1e8 samples are hours of run time."""
MAX_STORED_SAMPLES = 2_000_000
"""Most stored samples (``horizon / (T_s output_stride)``): each holds every state, in memory."""
MAX_SECONDARY_UPDATES = 100_000
"""Most periodic secondary updates (``horizon / period``), each a consensus and a power flow."""


def _sample_counts(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Sample and update counts that no run can hold in time or memory."""
    sim = sc.simulation
    samples = sim.horizon / sim.T_s
    if samples > MAX_CONTROL_SAMPLES:
        yield (
            ("simulation", "T_s"),
            f"horizon {sim.horizon:g} s / T_s {sim.T_s:g} s = {samples:.3g} control samples, "
            f"more than {MAX_CONTROL_SAMPLES:.0e}: raise T_s or shorten the horizon",
        )
    elif samples / sim.output_stride > MAX_STORED_SAMPLES:
        stride = int(-(-samples // MAX_STORED_SAMPLES))
        yield (
            ("simulation", "output_stride"),
            f"{samples / sim.output_stride:.3g} stored samples (horizon / (T_s output_stride)),"
            f" more than {MAX_STORED_SAMPLES:.0e}: use output_stride >= {stride}",
        )
    update = sc.secondary.update
    if update.policy == "periodic" and sim.horizon / update.period > MAX_SECONDARY_UPDATES:
        yield (
            ("secondary", "update", "period"),
            f"period {update.period:g} s gives {sim.horizon / update.period:.3g} secondary "
            f"updates over the horizon, more than {MAX_SECONDARY_UPDATES:.0e}: lengthen it",
        )


def load_totals(sc: Scenario) -> Iterator[tuple[float, float, dict[str, float]]]:
    """Yield ``(time [s], total load P [pu], {bus id: P [pu]})`` at t = 0 and after each
    event boundary.

    Loads are piecewise linear in time between these points, so the total load is largest at
    one of them. The total is a running sum (O(n log n) in the number of events, rounding
    errors of order 1e-16 per event); the mapping is the live one, not a copy.
    """
    loads = {b.id: b.load.P for b in sc.buses if b.load is not None}
    total = sum(loads.values())
    yield 0.0, total, loads
    changes: list[tuple[float, str, float, bool]] = []  # (time, bus, value, value is a share)
    for event in sc.events:
        if isinstance(event, LoadShed):  # the share kept of whatever the load is then
            changes.append((event.time, event.bus, 1.0 - event.fraction, True))
        elif isinstance(event, LoadStep):
            changes.append((event.time, event.bus, event.P, False))
        elif isinstance(event, LoadRamp):
            changes.append((event.start, event.bus, event.P_from, False))
            changes.append((event.end, event.bus, event.P_to, False))
    for time, bus, value, share in sorted(changes, key=lambda c: c[0]):
        power = value * loads.get(bus, 0.0) if share else value
        if bus in loads:
            total += power - loads[bus]
            loads[bus] = power
        yield time, total, loads


def _feasibility(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    total_max = sum(dg.P_max for dg in sc.dgs)
    limit = total_max * (1 + 1e-12)
    for time, running, loads in load_totals(sc):
        total = running + sc.secondary.loss_estimate
        if total > limit * (1 - 1e-9):  # near the limit: the exact sum decides
            total = sum(loads.values()) + sc.secondary.loss_estimate
        if total > limit:
            where: Loc = ("buses",) if time == 0.0 else ("events",)
            yield (
                where,
                f"total load {total:.4g} pu at t = {time:g} s exceeds the total P_max "
                f"{total_max:.4g} pu (utilization above 1 is infeasible)",
            )
            return


def _controller_groups(sc: Scenario, dg_ids: set[str]) -> Iterator[tuple[Loc, str]]:
    """Groups of ``controllers``: unique names, existing DGs, each DG in one group at most."""
    seen: dict[str, str] = {}
    for i, ident in _duplicates([g.name for g in sc.controllers]):
        yield (("controllers", i, "name"), f"duplicate group name {ident!r}")
    for i, group in enumerate(sc.controllers):
        if group.name == "default":
            yield (("controllers", i, "name"), "'default' names the DGs of 'controller'")
        for j, dg in enumerate(group.dgs):
            if dg not in dg_ids:
                yield (("controllers", i, "dgs", j), unknown("DG", dg, dg_ids))
            elif dg in seen:
                yield (
                    ("controllers", i, "dgs", j),
                    f"DG {dg!r} is already in group {seen[dg]!r}; a DG runs one controller",
                )
            else:
                seen[dg] = group.name
