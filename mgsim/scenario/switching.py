"""What switches during a run, and the rules a switching sequence obeys.

Line trips and recloses, bus faults, communication link failures, DG trips and returns:
:func:`open_lines_at`, :func:`failed_links_at` and :func:`dgs_out_at` answer what is out at
a time (the secondary control asks them; the engine asks the schedule), and
:func:`switching_problems` refuses sequences that cannot happen (a trip of an open line, a
reclose of a closed one, two switchings of one device on one sample, a fault that clears
before it starts) and islands left without a DG in service (:func:`source_problems`); an
island with a DG runs, with its own secondary control.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mgsim.scenario.base import Loc
from mgsim.scenario.events import (
    BusFault,
    DgJoin,
    DgLeave,
    DgReconnect,
    DgTrip,
    LineReclose,
    LineTrip,
    LinkFail,
    LinkRestore,
    link_name,
)

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario

Switching = tuple[int, bool, str, int]
"""``(sample, opens, line id, event index)``: one line switching on the sample grid."""


def switchings(sc: Scenario) -> list[Switching]:
    """Every line switching of the scenario, in sample order (events order at a tie)."""
    T_s = sc.simulation.T_s
    out = [
        (round(e.time / T_s), isinstance(e, LineTrip), e.line, i)
        for i, e in enumerate(sc.events)
        if isinstance(e, LineTrip | LineReclose)
    ]
    return sorted(out, key=lambda s: (s[0], s[3]))


def _off_at(steps: list[Switching], k: int) -> frozenset[str]:
    """What the switchings ``steps`` leave off (open, failed) at sample ``k``."""
    state: dict[str, bool] = {}
    for sample, off, name, _ in steps:
        if sample <= k:
            state[name] = off
    return frozenset(name for name, is_off in state.items() if is_off)


def open_lines_at(sc: Scenario, time: float) -> frozenset[str]:
    """The lines open at ``time`` [s] (a switching on the sample ``time`` falls on counts)."""
    return _off_at(switchings(sc), round(time / sc.simulation.T_s))


@dataclass(frozen=True)
class _Words:
    """How the sequence rules of one kind of switching speak."""

    field: str
    noun: str
    verb: str
    first: str
    again: str
    not_off: str


LINE_WORDS = _Words(
    "line",
    "line",
    "switches",
    "a line cannot switch on the first sample: the run starts from the steady state of the "
    "whole network (move it at least one T_s later)",
    "is already open (tripped by events[{j}])",
    "is not open: a line_reclose needs an earlier line_trip",
)
LINK_WORDS = _Words(
    "from",
    "link",
    "changes",
    "a link cannot change on the first sample (move it at least one T_s later)",
    "has already failed (events[{j}])",
    "has not failed: a link_restore needs an earlier link_fail",
)


def _sequence_problems(
    steps: list[Switching], known: set[str], words: _Words
) -> Iterator[tuple[Loc, str]]:
    """Switchings that cannot happen: on the first sample, twice on one sample, off when off
    already, on when not off."""
    off: dict[str, int] = {}  # what is off -> the event that switched it off
    last: dict[str, tuple[int, int]] = {}  # name -> (sample, event) of its last switching
    for sample, turns_off, name, i in steps:
        if name not in known:
            continue  # reported as unknown
        loc: Loc = ("events", i, words.field)
        if name in last and last[name][0] == sample:
            j = last[name][1]
            yield loc, f"{words.noun} {name!r} already {words.verb} on this sample (events[{j}])"
            continue
        last[name] = (sample, i)
        if sample == 0:
            yield loc, words.first
        elif turns_off and name in off:
            yield loc, f"{words.noun} {name!r} " + words.again.format(j=off[name])
        elif not turns_off and name not in off:
            yield loc, f"{words.noun} {name!r} {words.not_off}"
        elif turns_off:
            off[name] = i
        else:
            del off[name]


def communication_links(sc: Scenario) -> set[str]:
    """The names of the communication links (:func:`mgsim.scenario.events.link_name`): the
    listed edges, or the graph of the lines when none are listed."""
    if sc.communication.edges is not None:
        return {link_name(e.from_dg, e.to) for e in sc.communication.edges}
    dg_at = {dg.bus: dg.id for dg in sc.dgs}
    return {
        link_name(dg_at[ln.from_bus], dg_at[ln.to])
        for ln in sc.lines
        if ln.from_bus in dg_at and ln.to in dg_at
    }


def link_switchings(sc: Scenario) -> list[Switching]:
    """Every link failure (``opens``) and restoration, in sample order."""
    T_s = sc.simulation.T_s
    out = [
        (round(e.time / T_s), isinstance(e, LinkFail), link_name(e.from_dg, e.to), i)
        for i, e in enumerate(sc.events)
        if isinstance(e, LinkFail | LinkRestore)
    ]
    return sorted(out, key=lambda s: (s[0], s[3]))


def link_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Failures of failed links, restorations of working ones, two changes of a link on one
    sample, changes on the first sample."""
    yield from _sequence_problems(link_switchings(sc), communication_links(sc), LINK_WORDS)


def failed_links_at(sc: Scenario, time: float) -> frozenset[str]:
    """The communication links failed at ``time`` [s] (a change on its sample counts)."""
    return _off_at(link_switchings(sc), round(time / sc.simulation.T_s))


DgSwitching = tuple[int, bool, bool, str, int]
"""``(sample, out, agent, DG id, event index)``: a DG trips / leaves or comes back."""


def dg_switchings(sc: Scenario) -> list[DgSwitching]:
    """Every DG trip, reconnection, leave and join, in sample order."""
    T_s = sc.simulation.T_s
    out = [
        (
            round(e.time / T_s),
            isinstance(e, DgTrip | DgLeave),
            isinstance(e, DgLeave | DgJoin),
            e.dg,
            i,
        )
        for i, e in enumerate(sc.events)
        if isinstance(e, DgTrip | DgReconnect | DgLeave | DgJoin)
    ]
    return sorted(out, key=lambda s: (s[0], s[4]))


def dgs_out_at(sc: Scenario, time: float) -> tuple[frozenset[str], frozenset[str]]:
    """``(out of the network, out of the communication graph too)`` at ``time`` [s]."""
    k = round(time / sc.simulation.T_s)
    state: dict[str, tuple[bool, bool]] = {}
    for sample, out, agent, dg, _ in dg_switchings(sc):
        if sample <= k:
            state[dg] = (out, agent and out)
    return (
        frozenset(d for d, (out, _) in state.items() if out),
        frozenset(d for d, (_, left) in state.items() if left),
    )


def dg_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """A trip of a DG that is out, a return of one that is in (or by the other kind: a
    reconnect after a leave), two changes of a DG on one sample, a change on the first
    sample, and every DG out at once (no source left)."""
    known = {d.id for d in sc.dgs}
    out: dict[str, tuple[bool, int]] = {}  # DG -> (left the graph too, event index)
    last: dict[str, int] = {}
    for sample, leaving, agent, dg, i in dg_switchings(sc):
        if dg not in known:
            continue  # reported as an unknown DG
        loc: Loc = ("events", i, "dg")
        if sample == 0 or last.get(dg) == sample:
            yield (
                loc,
                (
                    f"DG {dg!r} already changes on this sample"
                    if sample
                    else "a DG cannot switch on the first sample (move it at least one T_s later)"
                ),
            )
            continue
        last[dg] = sample
        kind = "dg_leave" if agent else "dg_trip"
        if leaving and dg in out:
            yield loc, f"DG {dg!r} is already out (events[{out[dg][1]}])"
        elif not leaving and dg not in out:
            yield loc, f"DG {dg!r} is not out: a {sc.events[i].kind} needs an earlier {kind}"
        elif not leaving and out[dg][0] != agent:
            how, back = ("dg_leave", "dg_join") if out[dg][0] else ("dg_trip", "dg_reconnect")
            yield loc, f"DG {dg!r} went out by {how}: use {back}"
        elif leaving:
            out[dg] = (agent, i)
        else:
            del out[dg]


def fault_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Faults that clear before they start (on the sample grid), clear past the horizon, or
    start on the first sample."""
    T_s, horizon = sc.simulation.T_s, sc.simulation.horizon
    for i, e in enumerate(sc.events):
        if not isinstance(e, BusFault):
            continue
        if round(e.clear / T_s) <= round(e.time / T_s):
            yield (
                ("events", i, "clear"),
                f"the fault clears at {e.clear:g} s, not at least one T_s after it starts "
                f"({e.time:g} s)",
            )
        elif e.clear > horizon:
            yield ("events", i, "clear"), f"clear {e.clear:g} s is past the horizon ({horizon:g} s)"
        if round(e.time / T_s) == 0:
            yield (
                ("events", i, "time"),
                "a fault cannot start on the first sample: the run starts from the steady "
                "state without it (move it at least one T_s later)",
            )


def switching_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Switchings out of order: faults (:func:`fault_problems`), links
    (:func:`link_problems`), DGs (:func:`dg_problems`) and lines (a trip of an open line, a
    reclose of a closed one, two switchings of a line on one sample, one on the first
    sample), then islands left without a source (:func:`source_problems`)."""
    yield from fault_problems(sc)
    yield from link_problems(sc)
    yield from dg_problems(sc)
    yield from _sequence_problems(switchings(sc), {ln.id for ln in sc.lines}, LINE_WORDS)
    yield from source_problems(sc)


def source_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Islands left without a DG in service: after every line or DG switching, each part of
    the network that the closed lines join needs a DG that is in (mgsim runs every island,
    but an island with no source has no voltage to hold)."""
    T_s = sc.simulation.T_s
    dg_at = {dg.bus: dg.id for dg in sc.dgs}
    edges = {ln.id: (ln.from_bus, ln.to) for ln in sc.lines}
    steps = [(s, i, ("line", line, opens)) for s, opens, line, i in switchings(sc)]
    steps += [(s, i, ("dg", dg, out)) for s, out, _, dg, i in dg_switchings(sc)]
    open_lines: set[str] = set()
    out_dgs: set[str] = set()
    for _, i, (kind, name, off) in sorted(steps, key=lambda s: (s[0], s[1])):
        group = open_lines if kind == "line" else out_dgs
        if off:
            group.add(name)
        else:
            group.discard(name)
        closed = [edges[k] for k in edges if k not in open_lines]
        for part in _parts({b.id for b in sc.buses}, closed):
            if all(dg_at.get(b) in out_dgs or b not in dg_at for b in part):
                where = ", ".join(sorted(part))
                field = "line" if kind == "line" else "dg"
                t = round(sc.events[i].start_time / T_s) * T_s
                yield (
                    ("events", i, field),
                    f"after t = {t:g} s the island {where} has no DG in service: mgsim cannot "
                    "run an island without a source",
                )
                return


def _parts(nodes: set[str], edges: list[tuple[str, str]]) -> list[set[str]]:
    """The connected parts of a graph."""
    neighbours: dict[str, set[str]] = {n: set() for n in nodes}
    for a, b in edges:
        neighbours[a].add(b)
        neighbours[b].add(a)
    parts, seen = [], set()
    for start in sorted(nodes):
        if start in seen:
            continue
        part, todo = set(), [start]
        while todo:
            n = todo.pop()
            if n not in part:
                part.add(n)
                todo.extend(neighbours[n] - part)
        seen |= part
        parts.append(part)
    return parts
