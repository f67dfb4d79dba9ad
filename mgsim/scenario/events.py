"""Scenario models of events, tagged by ``kind``, and the registry of event kinds.

An event kind is one class here (its fields, and the times it spans), one compile function
in :mod:`mgsim.schedule.compile` (what it changes on the sample grid), and one entry in the
:data:`Event` union (which :data:`EVENT_KINDS` is read from). Everything that needs an
event's times asks the event (:meth:`EventBase.span`, :meth:`EventBase.truncated`) or the
schedule, never its fields.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, Self, get_args

from pydantic import Field

from mgsim.scenario.base import Identifier, Resistance, StrictModel, Time


class EventBase(StrictModel):
    """What every event kind answers: when it starts and ends, and where it acts."""

    kind: str
    target_field: ClassVar[str] = "bus"
    """The field that names the event's target (for located messages)."""
    changes_load: ClassVar[bool] = False
    """Whether the event changes the load of its bus (which must then have one)."""

    def span(self) -> tuple[float, float]:
        """``(start, end)`` [s]; equal for an instantaneous event."""
        raise NotImplementedError

    @property
    def start_time(self) -> float:
        """When the event starts [s] (a metrics window opens here)."""
        return self.span()[0]

    def truncated(self, t_end: float) -> Self | None:
        """The event as seen by a run that ends at ``t_end`` [s]: None if it starts at or
        after ``t_end``; an event still in progress then is cut there."""
        return self if self.span()[0] < t_end else None

    def target(self) -> tuple[str, str]:
        """``(component kind, id)`` the event acts on, ``kind`` "bus", "DG" or "line", e.g.
        ``("bus", "B1")``: two events on one target must not overlap in time."""
        raise NotImplementedError


class LoadStep(EventBase):
    """A load changes at once to a new active (and optionally reactive) power."""

    kind: Literal["load_step"]
    changes_load: ClassVar[bool] = True
    time: Annotated[Time, Field(ge=0, description="When the step happens [s].")]
    bus: Annotated[Identifier, Field(description="Bus whose load changes.")]
    P: Annotated[float, Field(ge=0, le=100, description="New active power [pu].")]
    Q: Annotated[
        float | None,
        Field(
            ge=-100,
            le=100,
            description="New reactive power [pu]; unchanged if omitted.",
        ),
    ] = None

    def span(self) -> tuple[float, float]:
        """``(time, time)`` [s]."""
        return self.time, self.time

    def target(self) -> tuple[str, str]:
        """The bus whose load steps."""
        return "bus", self.bus


class LoadRamp(EventBase):
    """A load's active power changes linearly from ``P_from`` to ``P_to``."""

    kind: Literal["load_ramp"]
    changes_load: ClassVar[bool] = True
    start: Annotated[Time, Field(ge=0, description="When the ramp starts [s].")]
    end: Annotated[Time, Field(ge=0, description="When the ramp ends [s].")]
    bus: Annotated[Identifier, Field(description="Bus whose load ramps.")]
    P_from: Annotated[float, Field(ge=0, le=100, description="Active power at the start [pu].")]
    P_to: Annotated[float, Field(ge=0, le=100, description="Active power at the end [pu].")]

    def span(self) -> tuple[float, float]:
        """``(start, end)`` [s]."""
        return self.start, self.end

    def target(self) -> tuple[str, str]:
        """The bus whose load ramps."""
        return "bus", self.bus

    def truncated(self, t_end: float) -> Self | None:
        """A ramp still running at ``t_end`` ends there, at the power it has reached."""
        if self.start >= t_end:
            return None
        if self.end <= t_end:
            return self
        frac = (t_end - self.start) / (self.end - self.start)
        p_to = self.P_from + frac * (self.P_to - self.P_from)
        return self.model_copy(update={"end": t_end, "P_to": p_to})


class LoadShed(EventBase):
    """A share of a bus load is disconnected at once: its active and reactive power are
    multiplied by ``1 - fraction`` (whatever they are then)."""

    kind: Literal["load_shed"]
    changes_load: ClassVar[bool] = True
    time: Annotated[Time, Field(gt=0, description="When the load is shed [s].")]
    bus: Annotated[Identifier, Field(description="Bus whose load is shed.")]
    fraction: Annotated[
        float, Field(gt=0, le=1, description="Share of the load disconnected [-] (1: all).")
    ]

    def span(self) -> tuple[float, float]:
        """``(time, time)`` [s]."""
        return self.time, self.time

    def target(self) -> tuple[str, str]:
        """The bus whose load is shed."""
        return "bus", self.bus


class BusFault(EventBase):
    """A fault from a bus to ground through ``R + jX`` (at the nominal frequency: an RL
    branch, ``L = X / omega``) from ``time`` until ``clear``, when the fault current is
    interrupted."""

    kind: Literal["bus_fault"]
    time: Annotated[Time, Field(gt=0, description="When the fault starts [s].")]
    clear: Annotated[Time, Field(gt=0, description="When it is cleared [s].")]
    bus: Annotated[Identifier, Field(description="The faulted bus.")]
    R: Annotated[Resistance, Field(ge=0, le=1e6, description="Fault resistance [ohm].")]
    X: Annotated[
        Resistance,
        Field(gt=0, le=1e6, description="Fault reactance at the nominal frequency [ohm]."),
    ]

    def span(self) -> tuple[float, float]:
        """``(time, clear)`` [s]."""
        return self.time, self.clear

    def target(self) -> tuple[str, str]:
        """``("fault", bus)``: faults on one bus must not overlap; a load step may come
        during a fault."""
        return "fault", self.bus

    def truncated(self, t_end: float) -> Self | None:
        """A fault still on at ``t_end`` is cleared there."""
        if self.time >= t_end:
            return None
        return self if self.clear <= t_end else self.model_copy(update={"clear": t_end})


class _LinkEvent(EventBase):
    """A communication link between two DGs changes (both control layers use it)."""

    target_field: ClassVar[str] = "from"
    time: Annotated[Time, Field(gt=0, description="When it happens [s].")]
    from_dg: Annotated[Identifier, Field(alias="from", description="One end (a DG id).")]
    to: Annotated[Identifier, Field(description="The other end (a DG id).")]

    def span(self) -> tuple[float, float]:
        """``(time, time)`` [s]."""
        return self.time, self.time

    def target(self) -> tuple[str, str]:
        """``("link", "A-B")`` with the two DG ids in sorted order."""
        return "link", link_name(self.from_dg, self.to)


def link_name(a: str, b: str) -> str:
    """The name of the undirected link between DGs ``a`` and ``b``: ``"A-B"``, sorted."""
    return "-".join(sorted((a, b)))


class LinkFail(_LinkEvent):
    """A communication link fails: from ``time`` its two DGs no longer exchange their
    consensus values (the primary consensus term and the secondary consensus lose it)."""

    kind: Literal["link_fail"]


class LinkRestore(_LinkEvent):
    """A failed communication link works again from ``time``."""

    kind: Literal["link_restore"]


class _DgEvent(EventBase):
    """A DG's breaker (and, for leave/join, its agent) switches."""

    target_field: ClassVar[str] = "dg"
    time: Annotated[Time, Field(gt=0, description="When it happens [s].")]
    dg: Annotated[Identifier, Field(description="The DG.")]

    def span(self) -> tuple[float, float]:
        """``(time, time)`` [s]."""
        return self.time, self.time

    def target(self) -> tuple[str, str]:
        """The DG."""
        return "DG", self.dg


class DgTrip(_DgEvent):
    """The DG's breaker opens: its inverter leaves the network (its filter current
    interrupted); its agent stays in the communication graph, with no capacity."""

    kind: Literal["dg_trip"]


class DgReconnect(_DgEvent):
    """A tripped DG's breaker closes: its filter current starts from zero and its
    controller states are re-initialized (to zero)."""

    kind: Literal["dg_reconnect"]


class DgLeave(_DgEvent):
    """Plug-and-play: the DG leaves the network and the communication graph (as a trip,
    and every link of its agent down)."""

    kind: Literal["dg_leave"]


class DgJoin(_DgEvent):
    """Plug-and-play: a DG that left joins the network and the communication graph again
    (as a reconnection, its links back)."""

    kind: Literal["dg_join"]


class LineTrip(EventBase):
    """A line's breakers open: the line leaves the network (an ideal breaker: its current is
    interrupted at once and its magnetic energy discarded, reported with the run)."""

    kind: Literal["line_trip"]
    target_field: ClassVar[str] = "line"
    time: Annotated[Time, Field(gt=0, description="When the breakers open [s].")]
    line: Annotated[Identifier, Field(description="The line that trips.")]

    def span(self) -> tuple[float, float]:
        """``(time, time)`` [s]."""
        return self.time, self.time

    def target(self) -> tuple[str, str]:
        """The line that trips."""
        return "line", self.line


class LineReclose(EventBase):
    """A tripped line's breakers close again: the line rejoins the network, its current
    starting from zero."""

    kind: Literal["line_reclose"]
    target_field: ClassVar[str] = "line"
    time: Annotated[Time, Field(gt=0, description="When the breakers close [s].")]
    line: Annotated[Identifier, Field(description="The line that recloses.")]

    def span(self) -> tuple[float, float]:
        """``(time, time)`` [s]."""
        return self.time, self.time

    def target(self) -> tuple[str, str]:
        """The line that recloses."""
        return "line", self.line


Event = Annotated[
    LoadStep
    | LoadRamp
    | LoadShed
    | BusFault
    | LineTrip
    | LineReclose
    | LinkFail
    | LinkRestore
    | DgTrip
    | DgReconnect
    | DgLeave
    | DgJoin,
    Field(discriminator="kind"),
]
"""An event, chosen by ``kind``: the registry of event kinds (a new kind is added to this
union, and compiled in :mod:`mgsim.schedule.compile`)."""

EVENT_KINDS: tuple[type[EventBase], ...] = get_args(get_args(Event)[0])
"""The registered event classes, read from :data:`Event`."""
