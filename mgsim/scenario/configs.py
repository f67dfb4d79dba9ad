"""Models of the reusable files under ``configs/``: sweep definitions and controller presets.

A file under ``configs/`` names its kind in a top-level ``kind`` key; a scenario has none.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from mgsim.scenario.base import StrictModel
from mgsim.scenario.control import PrimaryControl


class SweepConfig(StrictModel):
    """A parameter sweep over one scenario (run by ``mgsim sweep``)."""

    kind: Literal["sweep"]
    name: Annotated[
        str,
        Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$", description="Sweep name."),
    ]
    description: Annotated[str, Field(description="Free text.")] = ""
    scenario: Annotated[
        str, Field(min_length=1, description="Scenario file, relative to this file.")
    ]
    aij: Annotated[
        str | None,
        Field(
            description="Consensus weights to sweep on every communication link: "
            "'start:stop:step' (stop included) or 'a,b,c'."
        ),
    ] = None
    params: Annotated[
        dict[str, str],
        Field(
            strict=False,
            default_factory=dict,
            description="Other fields to sweep: field path -> 'start:stop:step' or 'a,b,c'. "
            "The sweep is the cartesian product of all lists.",
        ),
    ]
    stride: Annotated[
        int | None,
        Field(
            ge=1,
            description="Store every n-th control sample of each point's time series in the "
            "sweep file (a multiple of the scenario's simulation.output_stride). Default: about "
            "250 samples per point.",
        ),
    ] = None


class ControllerPreset(StrictModel):
    """A named primary controller, to paste into or override a scenario's ``controller``."""

    kind: Literal["controller_preset"]
    name: Annotated[
        str,
        Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$", description="Preset name."),
    ]
    description: Annotated[str, Field(description="Free text; cite the source of the gains.")] = ""
    controller: Annotated[PrimaryControl, Field(description="The primary controller.")]
