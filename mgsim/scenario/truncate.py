"""Shorten (or lengthen) a scenario's run: ``mgsim run --t-end``."""

from __future__ import annotations

from mgsim.scenario.events import LoadRamp, LoadStep
from mgsim.scenario.scenario import Scenario


def with_horizon(sc: Scenario, t_end: float) -> Scenario:
    """The same experiment ended at ``t_end`` [s].

    Events at or after ``t_end`` are dropped; a ramp still running at ``t_end`` is cut there,
    at the power it has reached, so the run is identical to the full one on ``[0, t_end]``.
    The result is validated like a file.
    """
    events: list[LoadStep | LoadRamp] = []
    for event in sc.events:
        if isinstance(event, LoadStep):
            if event.time < t_end:
                events.append(event)
        elif event.start < t_end:
            if event.end > t_end:
                frac = (t_end - event.start) / (event.end - event.start)
                p_to = event.P_from + frac * (event.P_to - event.P_from)
                event = event.model_copy(update={"end": t_end, "P_to": p_to})
            events.append(event)
    data = sc.model_dump(by_alias=True)
    data["simulation"]["horizon"] = t_end
    data["events"] = [e.model_dump(by_alias=True) for e in events]
    return Scenario.model_validate(data)
