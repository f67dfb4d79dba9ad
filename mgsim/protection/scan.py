"""When each relay would operate: the elements integrated over the sampled measurements.

A relay acts on its sampled measurement, held over the sample interval. While an element's
measured value is beyond its threshold it integrates ``T_s / t_op(value_k)`` per sample (the
"disc" of an electromechanical relay, as IEC 60255-151 digital relays emulate it); it
operates at the first sample ``k`` where the integral over ``[t_start, t_k)`` reaches 1
(:data:`REACHED`), or
at once on an element with ``t_op = 0``. A sample back inside the threshold resets the
integral (instantaneous reset). For a constant value from ``t_0``, an element with operate
time ``t_op`` therefore operates in ``[t_0 + t_op, t_0 + t_op + T_s)``.

The relays watch and report; they do not open anything (the run goes on as if every trip had
been blocked). :class:`ProtectionScan` takes the samples chunk by chunk (a streamed run) or
all at once; its state carries from chunk to chunk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.pll import Pll
from mgsim.physics.power import magnitude
from mgsim.protection.elements import Element

Array = NDArray[np.float64]

REACHED = 1e-9
"""The integral counts as 1 from ``1 - REACHED``: a definite time of a whole number of
samples operates on its sample, not one later by the round-off of the sum [-]."""


@dataclass(frozen=True)
class Trip:
    """One relay's operation (the first of its elements to operate).

    Attributes
    ----------
    relay, device, element
        As :class:`mgsim.protection.elements.Element`.
    time
        When it operates [s] (a control sample).
    pickup_time
        When its measured value went beyond the threshold for the last time before [s].
    value
        Measured value at ``time`` [pu].
    threshold
        The element's threshold [pu].
    shed
        Share of the bus load a load-shedding stage sheds when it acts [-] (0: not one).
    """

    relay: str
    device: str
    element: str
    time: float
    pickup_time: float
    value: float
    threshold: float
    shed: float = 0.0

    def describe(self) -> str:
        """One line of the trip log."""
        unit = "Hz" if self.relay.startswith("FRT-") else "pu"
        return (
            f"{self.relay} ({self.device}) would trip at {self.time:.4f} s: {self.element} "
            f"element (threshold {self.threshold:g} {unit}, picked up at "
            f"{self.pickup_time:.4f} s, {self.value:.3f} {unit} at the trip)"
        )


@dataclass(frozen=True)
class Margin:
    """How close one element came to operating over the run.

    Attributes
    ----------
    relay, element
        As :class:`mgsim.protection.elements.Element`.
    threshold
        The element's threshold [pu].
    extreme
        The largest measured value (an over element) or the smallest (under) [pu].
    progress
        The largest fraction of its operate integral it reached (1: it operated) [-].
    """

    relay: str
    element: str
    threshold: float
    extreme: float
    progress: float

    @property
    def nearness(self) -> float:
        """The measured extreme against the threshold, as a ratio (1: at the threshold;
        above 1: beyond it), for an under band the threshold over the extreme."""
        if self.element.startswith("under"):
            return self.threshold / self.extreme if self.extreme > 0 else math.inf
        return self.extreme / self.threshold


def nearest_margin(margins: tuple[Margin, ...], prefix: str) -> Margin | None:
    """The element nearest to operating among the relays named ``prefix...`` (``OC-``,
    ``RT-``): the largest share of its operate integral, then the nearest threshold; None
    when there is no such relay."""
    mine = [m for m in margins if m.relay.startswith(prefix)]
    return max(mine, key=lambda m: (m.progress, m.nearness)) if mine else None


class ProtectionScan:
    """The elements of a run's relays, advanced over its samples in order.

    Parameters
    ----------
    elements
        The elements (:func:`mgsim.protection.elements.build_elements`).
    T_s
        Control sample time [s].
    dg_bus
        Bus index of each DG (its voltage is the ride-through's measurement).
    """

    def __init__(
        self,
        elements: tuple[Element, ...],
        T_s: float,
        dg_bus: NDArray[np.intp],
        pll: Pll | None = None,
    ):
        self.elements = elements
        self.T_s = T_s
        self.dg_bus = dg_bus
        self.pll = pll  # the bus PLLs of the frequency elements (None: no such element)
        self.columns = np.array([e.signal for e in elements], dtype=np.intp)
        self.threshold = np.array([e.threshold for e in elements])
        self.over = np.array([e.over for e in elements], dtype=bool)
        count = len(elements)
        self.total = np.zeros(count)  # the integral, never reset
        self.reset = np.zeros(count)  # its value at the last sample inside the threshold
        self.start = np.full(count, -1, dtype=np.int64)
        self.operated = np.full(count, -1, dtype=np.int64)
        self.trip_value = np.zeros(count)
        self.start_of_trip = np.zeros(count, dtype=np.int64)
        self.next_k = 0
        self.progress = np.zeros(count)  # the largest integral reached (1: operated) [-]
        self.extreme = np.full(count, np.nan)  # the largest (over) or smallest (under) value

    def measurements(self, line_i_mag: Array, bus_v_dq: Array) -> Array:
        """``(K, lines + DGs [+ DGs])``: line-current magnitudes, each DG's bus-voltage
        magnitude [pu], then (with frequency elements) each DG's bus frequency [Hz] from
        the bus PLLs, which keep their state from chunk to chunk."""
        v = magnitude(bus_v_dq[:, self.dg_bus, 0], bus_v_dq[:, self.dg_bus, 1])
        if self.pll is None:
            return np.concatenate([line_i_mag, v], axis=1)
        f = self.pll.advance(bus_v_dq[:, self.dg_bus])
        return np.concatenate([line_i_mag, v, f], axis=1)

    def advance(self, line_i_mag: Array, bus_v_dq: Array) -> None:
        """Take the next samples: line-current magnitudes ``(K, line)`` and bus voltages
        ``(K, bus, 2)`` [pu]."""
        if not self.elements or len(line_i_mag) == 0:
            self.next_k += len(line_i_mag)
            return
        values = self.measurements(line_i_mag, bus_v_dq)[:, self.columns]
        beyond = np.where(self.over, values > self.threshold, values < self.threshold)
        rate = np.column_stack([e.rate(values[:, j]) for j, e in enumerate(self.elements)]).reshape(
            values.shape
        )
        at_once = beyond & np.isinf(rate)
        step = np.where(beyond, np.where(at_once, 2.0, rate * self.T_s), 0.0)
        # a running sum never reset, less its value at the last sample inside: each sample's
        # numbers are those of one pass over the whole run, however the samples are chunked
        total = np.cumsum(np.vstack([self.total[None, :], step]), axis=0)[1:]
        inside = np.vstack([self.reset[None, :], np.where(beyond, 0.0, total)])
        reset = np.maximum.accumulate(inside, axis=0)[1:]
        through = total - reset  # the integral through each sample's interval
        before = np.vstack([(self.total - self.reset)[None, :], through[:-1]])  # [t_start, t_k)
        operates = (before >= 1.0 - REACHED) | at_once
        self._record(operates, at_once, beyond, values)
        self.total, self.reset = total[-1], reset[-1]
        self.progress = np.maximum(self.progress, np.where(at_once, 1.0, through).max(axis=0))
        extreme = np.where(self.over, values.max(axis=0), values.min(axis=0))
        self.extreme = np.where(
            self.over, np.fmax(self.extreme, extreme), np.fmin(self.extreme, extreme)
        )
        self.next_k += len(values)

    def _record(
        self,
        operates: NDArray[np.bool_],
        at_once: NDArray[np.bool_],
        beyond: NDArray[np.bool_],
        values: Array,
    ) -> None:
        """Note the first operation of each element in these samples, when it picked up,
        and carry the pickup sample of the runs still beyond at the end."""
        rows = np.arange(len(values))
        last_inside = np.maximum.accumulate(np.where(beyond, -1, rows[:, None]), axis=0)
        carried = np.where(self.start >= 0, self.start, self.next_k)
        started = np.where(last_inside >= 0, self.next_k + last_inside + 1, carried)
        for j in np.flatnonzero(operates.any(axis=0) & (self.operated < 0)):
            k = int(np.argmax(operates[:, j]))
            origin = k if at_once[k, j] else k - 1  # the run of samples that made it operate
            self.operated[j] = self.next_k + k
            self.trip_value[j] = values[k, j]
            self.start_of_trip[j] = started[origin, j] if origin >= 0 else self.start[j]
        self.start = np.where(beyond[-1], started[-1], -1)

    def margins(self) -> tuple[Margin, ...]:
        """How close every element came to operating, in element order."""
        return tuple(
            Margin(
                e.relay,
                e.label,
                e.threshold,
                float(self.extreme[j]),
                float(min(self.progress[j], 1.0)),
            )
            for j, e in enumerate(self.elements)
        )

    def trips(self) -> tuple[Trip, ...]:
        """The first operation of each relay, in time order (ties: element order)."""
        first: dict[str, int] = {}
        for j in np.flatnonzero(self.operated >= 0):
            relay = self.elements[j].relay
            if relay not in first or self.operated[j] < self.operated[first[relay]]:
                first[relay] = int(j)
        out = [
            Trip(
                e.relay,
                e.device,
                e.label,
                float(np.float64(self.operated[j]) * self.T_s),
                float(np.float64(self.start_of_trip[j]) * self.T_s),
                float(self.trip_value[j]),
                e.threshold,
                e.shed,
            )
            for j, e in ((j, self.elements[j]) for j in first.values())
        ]
        return tuple(sorted(out, key=lambda t: t.time))
