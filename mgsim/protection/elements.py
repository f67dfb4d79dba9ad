"""Relay elements of a scenario, as arrays: what each watches, its threshold, its timing.

Every element of every relay is one column: the signal it reads (a line-current magnitude
or a DG's bus-voltage magnitude, all at the control samples), the side it trips on, its
threshold, and how fast it integrates towards operation (``1 / t_op`` at the measured
value; ``inf``: at once). :func:`build_elements` expands ``line: all`` and ``dg: all``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.topology import Topology
from mgsim.protection.curves import inverse_time
from mgsim.scenario.protection import (
    FrequencyRideThrough,
    OvercurrentRelay,
    UnderVoltageLoadShedding,
    VoltageRideThrough,
)
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Element:
    """One element of one relay.

    Attributes
    ----------
    relay, device, label
        The relay's name (``OC-L12``, ``RT-DG3``), what it protects (``line L12``,
        ``DG DG3``) and the element in words (``standard_inverse``, ``instantaneous``,
        ``under 0.45 pu 0.16 s``).
    signal
        Column of the measurements (lines first, then DGs).
    over
        True: beyond when the value exceeds ``threshold``; False: when below it.
    threshold
        Pickup [pu; Hz for a frequency element].
    curve, tms
        Inverse-time curve (``""``: definite time) and its time multiplier [-].
    delay
        Operate time of a definite-time element [s].
    shed
        Share of the bus load a load-shedding stage disconnects when it acts [-] (0: not one).
    """

    relay: str
    device: str
    label: str
    signal: int
    over: bool
    threshold: float
    curve: str = ""
    tms: float = 0.0
    delay: float = 0.0
    shed: float = 0.0

    def rate(self, values: Array) -> Array:
        """``1 / t_op`` [1/s] at the measured ``values`` (``inf``: operates at once)."""
        if self.curve:
            t_op = inverse_time(self.curve, values / self.threshold, self.tms)
        else:
            t_op = np.full(values.shape, self.delay)
        with np.errstate(divide="ignore"):
            out: Array = 1.0 / t_op
        return out


def _overcurrent(relay: OvercurrentRelay, line: str, column: int) -> list[Element]:
    name, device = f"OC-{line}", f"line {line}"
    inverse = relay.curve != "definite_time"
    out = [
        Element(
            name,
            device,
            relay.curve,
            column,
            True,
            relay.pickup,
            curve=relay.curve if inverse else "",
            tms=relay.time_multiplier,
            delay=relay.delay,
        )
    ]
    if relay.instantaneous is not None:
        out.append(
            Element(
                name,
                device,
                "instantaneous",
                column,
                True,
                relay.instantaneous,
                delay=relay.instantaneous_delay,
            )
        )
    return out


def _ride_through(
    relay: VoltageRideThrough | FrequencyRideThrough, dg: str, column: int
) -> list[Element]:
    """The bands of a voltage (``RT-``, pu) or frequency (``FRT-``, Hz) ride-through relay."""
    prefix, unit = ("RT", "pu") if isinstance(relay, VoltageRideThrough) else ("FRT", "Hz")
    return [
        Element(
            f"{prefix}-{dg}",
            f"DG {dg}",
            f"{band.side} {band.threshold:g} {unit} {band.duration:g} s",
            column,
            band.side == "over",
            band.threshold,
            delay=band.duration,
        )
        for band in relay.bands
    ]


def _load_shedding(relay: UnderVoltageLoadShedding, bus: str, column: int) -> list[Element]:
    """One relay per stage (each acts once): ``UVLS-B1-1``, ``UVLS-B1-2``, ..."""
    return [
        Element(
            f"UVLS-{bus}-{k + 1}",
            f"load {bus}",
            f"under {stage.threshold:g} pu {stage.delay:g} s, shed {100 * stage.fraction:g} %",
            column,
            False,
            stage.threshold,
            delay=stage.delay,
            shed=stage.fraction,
        )
        for k, stage in enumerate(relay.stages)
    ]


def build_elements(sc: Scenario, topo: Topology) -> tuple[Element, ...]:
    """Every element of the scenario's relays, columns on ``(lines..., DGs..., DG
    frequencies...)``; a bus's voltage is the column of the DG at that bus."""
    lines = {ident: k for k, ident in enumerate(topo.line_ids)}
    dgs = {ident: len(lines) + k for k, ident in enumerate(topo.dg_ids)}
    hz = {ident: len(lines) + len(dgs) + k for k, ident in enumerate(topo.dg_ids)}
    buses = {ident: len(lines) + k for k, ident in enumerate(topo.bus_ids)}
    out: list[Element] = []
    for relay in sc.protection.relays:
        if isinstance(relay, OvercurrentRelay):
            for line in topo.line_ids if relay.line == "all" else (relay.line,):
                out += _overcurrent(relay, line, lines[line])
        elif isinstance(relay, UnderVoltageLoadShedding):
            for bus in topo.bus_ids if relay.bus == "all" else (relay.bus,):
                out += _load_shedding(relay, bus, buses[bus])
        elif isinstance(relay, FrequencyRideThrough):
            for dg in topo.dg_ids if relay.dg == "all" else (relay.dg,):
                out += _ride_through(relay, dg, hz[dg])
        else:
            for dg in topo.dg_ids if relay.dg == "all" else (relay.dg,):
                out += _ride_through(relay, dg, dgs[dg])
    return tuple(out)
