"""Compile events to changes on the control-sample grid: one function per event kind.

A compile function takes an event and the sample rounding of the schedule and returns the
changes it makes; :func:`compiles` registers it for its event class (the class is listed in
:data:`mgsim.scenario.events.EVENT_KINDS`). A kind without a compile function is refused
when the schedule is built, with its name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from mgsim.scenario.events import (
    BusFault,
    DgJoin,
    DgLeave,
    DgReconnect,
    DgTrip,
    EventBase,
    LineReclose,
    LineTrip,
    LinkFail,
    LinkRestore,
    LoadRamp,
    LoadShed,
    LoadStep,
    link_name,
)
from mgsim.schedule.network import DgSwitch, FaultSwitch, LineSwitch, LinkSwitch, Switch


def sample_index(t: float, T_s: float) -> int:
    """The control sample on which a time [s] falls (nearest sample)."""
    return round(t / T_s)


@dataclass(frozen=True)
class LoadChange:
    """The load of a bus moves on the sample grid.

    From sample ``k0`` its active power is ``P0`` (None: a step, the value before holds until
    ``k0 - 1``) and reaches ``P1`` at sample ``k1`` linearly (``k1 == k0``: at once); the
    reactive power becomes ``Q`` at ``k0`` (None: unchanged). With ``keep`` (a shed), both
    powers are instead multiplied by ``keep`` at ``k0`` (``P1`` unused).
    """

    bus: str
    k0: int
    k1: int
    P0: float | None
    P1: float
    Q: float | None = None
    keep: float | None = None

    @property
    def breakpoints(self) -> tuple[int, ...]:
        """Samples where the closed-loop map changes because of this change."""
        return (self.k0,) if self.k1 == self.k0 else (self.k0, self.k1)


Change = LoadChange | Switch
"""Every kind of change an event can compile to."""

Sampler = Callable[[float], int]
"""The schedule's rounding of a time [s] to a sample index."""
E = TypeVar("E", bound=EventBase)
Compiler = Callable[[Any, Sampler], list[Change]]
_COMPILERS: dict[type[EventBase], Compiler] = {}


def compiles(kind: type[E]) -> Callable[[Callable[[E, Sampler], list[Change]]], Compiler]:
    """Register the compile function of an event class."""

    def deco(fn: Callable[[E, Sampler], list[Change]]) -> Compiler:
        _COMPILERS[kind] = fn
        return fn

    return deco


def compile_event(event: EventBase, sample: Sampler) -> list[Change]:
    """The changes of one event on the sample grid.

    Raises
    ------
    ValueError
        If no compile function is registered for the event's class.
    """
    try:
        fn = _COMPILERS[type(event)]
    except KeyError:
        raise ValueError(f"event kind {event.kind!r} has no compile function") from None
    return fn(event, sample)


@compiles(LoadStep)
def compile_load_step(event: LoadStep, sample: Sampler) -> list[Change]:
    """A step takes effect from the sample its time falls on."""
    k = sample(event.time)
    return [LoadChange(event.bus, k, k, None, event.P, event.Q)]


@compiles(LoadRamp)
def compile_load_ramp(event: LoadRamp, sample: Sampler) -> list[Change]:
    """A ramp is a staircase on the grid: its value at sample ``k`` is the ramp at ``t_k``,
    held over ``[t_k, t_k+1)``."""
    k0, k1 = sample(event.start), sample(event.end)
    return [LoadChange(event.bus, k0, k1, event.P_from, event.P_to)]


@compiles(LoadShed)
def compile_load_shed(event: LoadShed, sample: Sampler) -> list[Change]:
    """The load keeps ``1 - fraction`` of its powers from the sample its time falls on."""
    k = sample(event.time)
    return [LoadChange(event.bus, k, k, None, 0.0, None, keep=1.0 - event.fraction)]


@compiles(BusFault)
def compile_bus_fault(event: BusFault, sample: Sampler) -> list[Change]:
    """The fault branch is on from the sample ``time`` falls on to the one ``clear`` does."""
    on, off = sample(event.time), sample(event.clear)
    return [
        FaultSwitch(event.bus, on, True, event.R, event.X),
        FaultSwitch(event.bus, off, False, event.R, event.X),
    ]


@compiles(LinkFail)
def compile_link_fail(event: LinkFail, sample: Sampler) -> list[Change]:
    """The link is down from the sample its time falls on."""
    return [LinkSwitch(link_name(event.from_dg, event.to), sample(event.time), True)]


@compiles(LinkRestore)
def compile_link_restore(event: LinkRestore, sample: Sampler) -> list[Change]:
    """The link is up again from the sample its time falls on."""
    return [LinkSwitch(link_name(event.from_dg, event.to), sample(event.time), False)]


def _dg_switch(event: DgTrip | DgReconnect | DgLeave | DgJoin, sample: Sampler) -> list[Change]:
    """The DG out (trip, leave) or back (reconnect, join) from the sample its time falls on."""
    trips = isinstance(event, DgTrip | DgLeave)
    agent = isinstance(event, DgLeave | DgJoin)
    return [DgSwitch(event.dg, sample(event.time), trips, agent)]


compiles(DgTrip)(_dg_switch)
compiles(DgReconnect)(_dg_switch)
compiles(DgLeave)(_dg_switch)
compiles(DgJoin)(_dg_switch)


@compiles(LineTrip)
def compile_line_trip(event: LineTrip, sample: Sampler) -> list[Change]:
    """The line is out of the network from the sample its time falls on."""
    return [LineSwitch(event.line, sample(event.time), True)]


@compiles(LineReclose)
def compile_line_reclose(event: LineReclose, sample: Sampler) -> list[Change]:
    """The line is back in the network from the sample its time falls on."""
    return [LineSwitch(event.line, sample(event.time), False)]
