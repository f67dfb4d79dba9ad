"""Scenario models of events, tagged by ``kind``."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from mgsim.scenario.base import Identifier, StrictModel, Time


class LoadStep(StrictModel):
    """A load changes at once to a new active (and optionally reactive) power."""

    kind: Literal["load_step"]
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


class LoadRamp(StrictModel):
    """A load's active power changes linearly from ``P_from`` to ``P_to``."""

    kind: Literal["load_ramp"]
    start: Annotated[Time, Field(ge=0, description="When the ramp starts [s].")]
    end: Annotated[Time, Field(ge=0, description="When the ramp ends [s].")]
    bus: Annotated[Identifier, Field(description="Bus whose load ramps.")]
    P_from: Annotated[float, Field(ge=0, le=100, description="Active power at the start [pu].")]
    P_to: Annotated[float, Field(ge=0, le=100, description="Active power at the end [pu].")]


Event = Annotated[LoadStep | LoadRamp, Field(discriminator="kind")]
"""An event, chosen by ``kind``."""
