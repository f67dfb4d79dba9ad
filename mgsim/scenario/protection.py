"""Scenario models of the protection: overcurrent relays on lines, voltage ride-through of DGs,
under-voltage load shedding at buses.

The relays watch the sampled measurements of a run (every control sample) and report when
they would operate (:mod:`mgsim.protection`); with ``act`` the overcurrent relays open their
lines (:mod:`mgsim.acting`). The settings and the curves are in ``docs/protection.md``.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field

from mgsim.scenario.base import Identifier, Loc, StrictModel, Time, unknown

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario

Curve = Literal[
    "standard_inverse", "very_inverse", "extremely_inverse", "long_time_inverse", "definite_time"
]
"""IEC 60255-151 inverse-time curves, or a definite-time element."""


class OvercurrentRelay(StrictModel):
    """A phase overcurrent relay on a line: a time-delayed element and an optional
    instantaneous (high-set) element, both on the line-current magnitude."""

    kind: Literal["overcurrent"]
    line: Annotated[
        Identifier,
        Field(description="The protected line, or 'all': one relay on every line."),
    ]
    curve: Annotated[
        Curve,
        Field(
            description="Time-delayed element: an IEC 60255-151 curve "
            "t = TMS k / ((I/I_s)^alpha - 1) (standard_inverse k 0.14 alpha 0.02, "
            "very_inverse 13.5 / 1, extremely_inverse 80 / 2, long_time_inverse 120 / 1), "
            "or definite_time (operates after `delay`)."
        ),
    ] = "standard_inverse"
    pickup: Annotated[
        float,
        Field(gt=0, le=1000, description="Pickup I_s of the time-delayed element [pu of I_base]."),
    ]
    time_multiplier: Annotated[
        float, Field(gt=0, le=100, description="Time multiplier TMS of an inverse curve [-].")
    ] = 0.1
    delay: Annotated[
        Time, Field(ge=0, le=3600, description="Operate time of a definite_time element [s].")
    ] = 0.0
    instantaneous: Annotated[
        float | None,
        Field(
            gt=0,
            le=1000,
            description="Pickup of the instantaneous element [pu of I_base]; none if omitted.",
        ),
    ] = None
    instantaneous_delay: Annotated[
        Time,
        Field(ge=0, le=10, description="Intentional delay of the instantaneous element [s]."),
    ] = 0.0

    def target(self) -> tuple[str, str]:
        """``("line", id)``."""
        return "line", self.line


class RideThroughBand(StrictModel):
    """One must-trip band: outside ``threshold`` for longer than ``duration``."""

    side: Annotated[
        Literal["under", "over"],
        Field(description="under: trips below the threshold; over: above it."),
    ]
    threshold: Annotated[
        float, Field(gt=0, le=10, description="Voltage magnitude threshold [pu of V_base].")
    ]
    duration: Annotated[
        Time,
        Field(ge=0, le=3600, description="Time beyond the threshold before it trips [s]."),
    ]


IEEE_1547_CATEGORY_II: tuple[RideThroughBand, ...] = (
    RideThroughBand(side="over", threshold=1.20, duration=0.16),
    RideThroughBand(side="over", threshold=1.10, duration=2.0),
    RideThroughBand(side="under", threshold=0.70, duration=10.0),
    RideThroughBand(side="under", threshold=0.45, duration=0.16),
)
"""The default voltage trip settings of IEEE Std 1547-2018 for abnormal operating performance
Category II (OV2, OV1, UV1, UV2)."""


class VoltageRideThrough(StrictModel):
    """Voltage ride-through of a DG: trips when its bus voltage magnitude stays outside a
    band for longer than the band's duration (latched)."""

    kind: Literal["voltage_ride_through"]
    dg: Annotated[Identifier, Field(description="The DG, or 'all': one on every DG.")]
    bands: Annotated[
        tuple[RideThroughBand, ...],
        Field(
            strict=False,
            min_length=1,
            max_length=16,
            description="Must-trip bands; default: IEEE Std 1547-2018 Category II "
            "(over 1.20 pu 0.16 s, over 1.10 pu 2 s, under 0.70 pu 10 s, under 0.45 pu 0.16 s).",
        ),
    ] = IEEE_1547_CATEGORY_II

    def target(self) -> tuple[str, str]:
        """``("DG", id)``."""
        return "DG", self.dg


class FrequencyBand(StrictModel):
    """One must-trip frequency band: beyond ``threshold`` for longer than ``duration``."""

    side: Annotated[
        Literal["under", "over"],
        Field(description="under: trips below the threshold; over: above it."),
    ]
    threshold: Annotated[float, Field(gt=0, le=1000, description="Frequency threshold [Hz].")]
    duration: Annotated[
        Time,
        Field(ge=0, le=3600, description="Time beyond the threshold before it trips [s]."),
    ]


IEEE_1547_FREQUENCY_II: tuple[FrequencyBand, ...] = (
    FrequencyBand(side="over", threshold=62.0, duration=0.16),
    FrequencyBand(side="over", threshold=61.2, duration=300.0),
    FrequencyBand(side="under", threshold=58.5, duration=300.0),
    FrequencyBand(side="under", threshold=56.5, duration=0.16),
)
"""The default frequency trip settings of IEEE Std 1547-2018 (OF2, OF1, UF1, UF2), for a
60 Hz system."""


class FrequencyRideThrough(StrictModel):
    """Frequency ride-through of a DG: trips when the frequency of its bus, as the bus PLL
    measures it (``metrics.pll``), stays outside a band for longer than the band's duration
    (latched)."""

    kind: Literal["frequency_ride_through"]
    dg: Annotated[Identifier, Field(description="The DG, or 'all': one on every DG.")]
    bands: Annotated[
        tuple[FrequencyBand, ...],
        Field(
            strict=False,
            min_length=1,
            max_length=16,
            description="Must-trip bands; default: IEEE Std 1547-2018 for 60 Hz (over 62.0 Hz "
            "0.16 s, over 61.2 Hz 300 s, under 58.5 Hz 300 s, under 56.5 Hz 0.16 s).",
        ),
    ] = IEEE_1547_FREQUENCY_II

    def target(self) -> tuple[str, str]:
        """``("DG", id)``."""
        return "DG", self.dg


class SheddingStage(StrictModel):
    """One stage of under-voltage load shedding: below ``threshold`` for ``delay``, shed
    ``fraction`` of the load the bus has then."""

    threshold: Annotated[
        float, Field(gt=0, le=2, description="Voltage magnitude threshold [pu of V_base].")
    ]
    delay: Annotated[
        Time, Field(ge=0, le=3600, description="Time below the threshold before it sheds [s].")
    ]
    fraction: Annotated[
        float,
        Field(gt=0, le=1, description="Share of the bus load it disconnects (P and Q) [-]."),
    ]


class UnderVoltageLoadShedding(StrictModel):
    """Under-voltage load shedding at a bus: each stage watches the bus voltage magnitude and
    operates when it stays below the stage's threshold for the stage's delay (latched); with
    ``protection.act`` it sheds its fraction of the load (a ``load_shed``). No default
    stages: shedding settings are a design choice of each system."""

    kind: Literal["under_voltage_load_shedding"]
    bus: Annotated[Identifier, Field(description="The bus, or 'all': one on every bus.")]
    stages: Annotated[
        tuple[SheddingStage, ...],
        Field(strict=False, min_length=1, max_length=8, description="The shedding stages."),
    ]

    def target(self) -> tuple[str, str]:
        """``("bus", id)``."""
        return "bus", self.bus


Relay = Annotated[
    OvercurrentRelay | VoltageRideThrough | FrequencyRideThrough | UnderVoltageLoadShedding,
    Field(discriminator="kind"),
]
"""A relay, chosen by ``kind``."""


class Protection(StrictModel):
    """The relays of the run (none by default)."""

    relays: Annotated[
        tuple[Relay, ...],
        Field(
            strict=False,
            max_length=10_000,
            description="Overcurrent relays on lines, voltage ride-through of DGs and "
            "under-voltage load shedding at buses; they report when they would operate (and "
            "act, with `act`).",
        ),
    ] = ()
    act: Annotated[
        bool,
        Field(
            description="Relays act: an overcurrent relay opens its line (a line_trip), a "
            "ride-through relay trips its DG (a dg_trip), a load-shedding stage sheds its "
            "fraction of the bus load (a load_shed), `breaker_time` after it operates, "
            "added to the run (run again from the start with it, until no relay operates "
            "that has not acted). A trip that would leave islands, or no DG in, is reported, "
            "not acted. Default false: the relays watch and report."
        ),
    ] = False
    breaker_time: Annotated[
        Time,
        Field(
            ge=0,
            le=10,
            description="From a relay's operation to its breaker opening [s]. Default 0.05 s "
            "(3 cycles at 60 Hz; NOT from the paper).",
        ),
    ] = 0.05
    reclose_after: Annotated[
        Time | None,
        Field(
            gt=0,
            le=3600,
            description="With `act`: an auto-recloser closes each line an acting relay opened "
            "this long after it opened (one shot) [s]; none if omitted.",
        ),
    ] = None


def protection_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Relays on missing lines or DGs, and two relays of one kind on one device."""
    known = {
        "line": {ln.id for ln in sc.lines},
        "DG": {d.id for d in sc.dgs},
        "bus": {b.id for b in sc.buses},
    }
    seen: dict[tuple[str, str], int] = {}
    for i, relay in enumerate(sc.protection.relays):
        kind, ident = relay.target()
        field = {"line": "line", "DG": "dg", "bus": "bus"}[kind]
        loc: Loc = ("protection", "relays", i, field)
        if ident != "all" and ident not in known[kind]:
            yield loc, unknown(kind, ident, known[kind])
            continue
        for device in sorted(known[kind]) if ident == "all" else [ident]:
            first = seen.setdefault((relay.kind, device), i)
            if first != i:
                yield loc, f"{kind} {device!r} already has a {relay.kind} relay (relay {first})"
                break
    for i, relay in enumerate(sc.protection.relays):
        high = relay.instantaneous if isinstance(relay, OvercurrentRelay) else None
        if isinstance(relay, OvercurrentRelay) and high is not None and high <= relay.pickup:
            yield (
                ("protection", "relays", i, "instantaneous"),
                f"the instantaneous pickup ({high:g} pu) must be above the time-delayed "
                f"pickup ({relay.pickup:g} pu)",
            )
