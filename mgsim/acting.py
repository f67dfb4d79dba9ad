"""Relays that act (``protection.act``): an operating overcurrent relay opens its line, an
operating ride-through relay trips its DG.

A relay's operation depends on the run, and the run after it on the open line. The run is
therefore replayed: run (scanning the relays only, nothing stored), take the first operating relay
that has not acted yet, add its ``line_trip`` (``dg_trip``) at the operation time plus
``protection.breaker_time``, run again from the start; until no relay operates that has not
acted. Up to the added trip a replay is the same run (the same events before it), so each
pass moves the first unexplained operation later, and there are at most as many passes as
relays. A trip that cannot happen (it would leave islands, or opens after the horizon) is
reported and not acted on. The scenario that comes out, with the added trips among its
events, is the one that runs and is stored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model, build_model
from mgsim.engine.run import BOUND_PU, propagate_into
from mgsim.protection import ProtectionScan, Trip, protection_scan
from mgsim.scenario.scenario import Scenario
from mgsim.scenario.switching import switching_problems
from mgsim.series import metric_series

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Action:
    """What one operating relay did.

    Attributes
    ----------
    relay, device
        The relay and what it protects (``line L12``, ``DG DG3``).
    operated
        When the relay operated [s].
    opens
        When its breaker opened the line [s]; None when it did not.
    note
        Why it did not (empty when it did).
    closes
        When the auto-recloser closed the line again [s] (None: it did not).
    shed
        Share of the bus load a load-shedding stage disconnected [-] (0: not one).
    """

    relay: str
    device: str
    operated: float
    opens: float | None
    note: str = ""
    closes: float | None = None
    shed: float = 0.0

    def describe(self) -> str:
        """One line of the printed log."""
        if self.opens is None:
            return f"{self.relay} operated at {self.operated:.4f} s; not acted: {self.note}"
        again = "" if self.closes is None else f", reclosed at {self.closes:.4f} s"
        if self.device.startswith("load"):
            what = f"shed {100 * self.shed:g} % of the {self.device}"
        else:
            verb = "opened" if self.device.startswith("line") else "tripped"
            what = f"{verb} {self.device}"
        return (
            f"{self.relay} operated at {self.operated:.4f} s and {what} at "
            f"{self.opens:.4f} s{again}"
        )


class _ScanOnly:
    """A sink that feeds the relays and keeps nothing."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.scan: ProtectionScan = protection_scan(model.scenario, model.plant.topology, model.T_s)

    def __call__(self, k: int, rows: Array) -> None:
        samples = np.arange(k, k + len(rows), dtype=np.int64)
        s = metric_series(self.model, samples, rows * self.model.scale)
        self.scan.advance(s.line_i_mag, s.bus_v_dq)


def relay_trips(sc: Scenario, bound_pu: float = BOUND_PU) -> tuple[Trip, ...]:
    """The relay operations of a run of ``sc`` (memory bounded: nothing is stored).

    Raises
    ------
    mgsim.engine.run.SimulationError
        When the run fails (as :func:`mgsim.engine.run.simulate` would).
    """
    model = build_model(sc)
    sink = _ScanOnly(model)
    propagate_into(model, sink, bound_pu)
    return sink.scan.trips()


def _with_trip(
    sc: Scenario, device: str, time: float, closes: float | None, shed: float = 0.0
) -> Scenario:
    """``sc`` with the trip of ``device`` (``line L12``, ``DG DG3``, or ``load B1``: a shed
    of ``shed`` of it) at ``time`` [s] added, and the line's reclose at ``closes`` [s]
    (None: none)."""
    data = sc.model_dump(by_alias=True)
    kind, name = device.split(" ", 1)
    if kind == "load":
        added = [{"kind": "load_shed", "time": time, "bus": name, "fraction": shed}]
    elif kind == "DG":
        added = [{"kind": "dg_trip", "time": time, "dg": name}]
    else:
        added = [{"kind": "line_trip", "time": time, "line": name}]
        if closes is not None:
            added.append({"kind": "line_reclose", "time": closes, "line": name})
    data["events"] = [*data["events"], *added]
    return Scenario.model_validate(data, context={"defer_cross_checks": True})


def acted_scenario(sc: Scenario, bound_pu: float = BOUND_PU) -> tuple[Scenario, tuple[Action, ...]]:
    """``sc`` with the line and DG trips its acting relays make, and what each relay did (no
    change unless ``protection.act``)."""
    if not sc.protection.act:
        return sc, ()
    horizon, delay = sc.simulation.horizon, sc.protection.breaker_time
    actions: list[Action] = []
    done: set[str] = set()
    for _ in range(len(sc.lines) + len(sc.dgs) + 1):
        pending = [t for t in relay_trips(sc, bound_pu) if t.relay not in done]
        if not pending:
            break
        trip = pending[0]
        done.add(trip.relay)
        device, opens = trip.device, trip.time + delay
        if opens >= horizon:
            actions.append(
                Action(trip.relay, device, trip.time, None, "it opens after the horizon")
            )
            continue
        again = sc.protection.reclose_after
        line = device.startswith("line")
        closes = opens + again if line and again is not None and opens + again < horizon else None
        candidate = _with_trip(sc, device, opens, closes, trip.shed)
        problems = [message for _, message in switching_problems(candidate)]
        if problems:
            actions.append(Action(trip.relay, device, trip.time, None, problems[0]))
            continue
        sc = candidate
        actions.append(Action(trip.relay, device, trip.time, opens, closes=closes, shed=trip.shed))
    return sc, tuple(actions)
