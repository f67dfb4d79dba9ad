"""What switches on the sample grid: lines, faults, communication links.

A switch change (:data:`Switch`) happens on one sample and changes the :class:`NetworkState`
from then on; :meth:`mgsim.schedule.schedule.Schedule.network` folds the switches up to a
sample into the state in effect there, and each segment carries its state
(``Segment.network``). The model gives the plant and the law of a state
(:meth:`mgsim.assembly.Model.in_network`). A new kind of switch is one class here, with its
``apply``, and one field of :class:`NetworkState`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

Fault = tuple[str, float, float]
"""``(bus, R [ohm], X [ohm])`` of a fault that is on."""


@dataclass(frozen=True)
class NetworkState:
    """The switched parts of the system in effect over a segment.

    Attributes
    ----------
    open_lines
        Lines out of the network (``line_trip``).
    faults
        Faults on, by bus (``bus_fault``).
    failed_links
        Communication links down, ``"A-B"`` (``link_fail``).
    tripped_dgs
        DGs out of the network (``dg_trip``, ``dg_leave``).
    left_dgs
        DGs whose agent left the communication graph too (``dg_leave``).
    lost
        Primary consensus messages lost on this sample, ``"receiver<sender"``
        (``communication.loss``).
    """

    open_lines: frozenset[str] = frozenset()
    faults: tuple[Fault, ...] = ()
    failed_links: frozenset[str] = frozenset()
    tripped_dgs: frozenset[str] = frozenset()
    left_dgs: frozenset[str] = frozenset()
    lost: frozenset[str] = frozenset()

    @property
    def intact(self) -> bool:
        """Whether nothing is switched (the model as built)."""
        return not (
            self.open_lines or self.faults or self.failed_links or self.tripped_dgs or self.lost
        )


@dataclass(frozen=True)
class LineSwitch:
    """A line opens (``opens``) or closes from sample ``k`` on."""

    line: str
    k: int
    opens: bool

    @property
    def breakpoints(self) -> tuple[int, ...]:
        """The sample where the network changes."""
        return (self.k,)

    def apply(self, state: NetworkState) -> NetworkState:
        """The state with this line out (or back)."""
        lines = state.open_lines | {self.line} if self.opens else state.open_lines - {self.line}
        return dataclasses.replace(state, open_lines=frozenset(lines))


@dataclass(frozen=True)
class FaultSwitch:
    """A fault ``R + jX`` [ohm] at ``bus`` comes on (``on``) or clears from sample ``k``."""

    bus: str
    k: int
    on: bool
    R: float
    X: float

    @property
    def breakpoints(self) -> tuple[int, ...]:
        """The sample where the network changes."""
        return (self.k,)

    def apply(self, state: NetworkState) -> NetworkState:
        """The state with this fault on (or cleared)."""
        others = [f for f in state.faults if f[0] != self.bus]
        faults = [*others, (self.bus, self.R, self.X)] if self.on else others
        return dataclasses.replace(state, faults=tuple(sorted(faults)))


@dataclass(frozen=True)
class LinkSwitch:
    """A communication link (``"A-B"``) fails (``fails``) or works again from sample ``k``."""

    link: str
    k: int
    fails: bool

    @property
    def breakpoints(self) -> tuple[int, ...]:
        """The sample where the control laws change."""
        return (self.k,)

    def apply(self, state: NetworkState) -> NetworkState:
        """The state with this link down (or up)."""
        links = state.failed_links
        links = links | {self.link} if self.fails else links - {self.link}
        return dataclasses.replace(state, failed_links=frozenset(links))


@dataclass(frozen=True)
class DgSwitch:
    """A DG trips (``trips``) or reconnects from sample ``k``; ``agent``: its agent leaves
    (or joins) the communication graph with it."""

    dg: str
    k: int
    trips: bool
    agent: bool = False

    @property
    def breakpoints(self) -> tuple[int, ...]:
        """The sample where the network changes."""
        return (self.k,)

    def apply(self, state: NetworkState) -> NetworkState:
        """The state with this DG out (or back)."""
        tripped, left = set(state.tripped_dgs), set(state.left_dgs)
        if self.trips:
            tripped.add(self.dg)
            if self.agent:
                left.add(self.dg)
        else:
            tripped.discard(self.dg)
            left.discard(self.dg)
        return dataclasses.replace(state, tripped_dgs=frozenset(tripped), left_dgs=frozenset(left))


@dataclass(frozen=True)
class LossSwitch:
    """From sample ``k`` on, the primary consensus messages ``lost`` (``"receiver<sender"``)
    do not arrive (until the next loss switch: one per change of the lost set)."""

    k: int
    lost: frozenset[str]

    @property
    def breakpoints(self) -> tuple[int, ...]:
        """The sample where the control laws change."""
        return (self.k,)

    def apply(self, state: NetworkState) -> NetworkState:
        """The state with these messages lost (and no others)."""
        return dataclasses.replace(state, lost=self.lost)


Switch = LineSwitch | FaultSwitch | LinkSwitch | DgSwitch | LossSwitch
"""Every change of the switched parts."""
SWITCHES = (LineSwitch, FaultSwitch, LinkSwitch, DgSwitch, LossSwitch)
"""The switch classes (for ``isinstance``)."""
