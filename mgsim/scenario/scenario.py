"""The top-level scenario model and its cross-field checks."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, ValidationInfo, model_validator

from mgsim.scenario.base import Frequency, StrictModel, Time
from mgsim.scenario.components import DG, Bus, Communication, Line, PerUnitBase
from mgsim.scenario.control import ControllerGroup, PrimaryControl, SecondaryControl
from mgsim.scenario.events import Event
from mgsim.scenario.protection import Protection
from mgsim.scenario.pwm import SwitchingSettings

SCHEMA_VERSION = 1
"""The scenario format version this mgsim reads."""


class Simulation(StrictModel):
    """Horizon, sampling and model kind of the run."""

    horizon: Annotated[Time, Field(gt=0, le=3600, description="Simulated time span [s].")]
    T_s: Annotated[
        Time,
        Field(
            ge=1e-7,
            le=1,
            description="Control sample time T_s [s] (Table I: 1e-4 s); 100 ns to 1 s, no "
            "digital inverter control samples faster. horizon / T_s is at most 1e8 control "
            "samples, of which at most 2e6 are stored (see output_stride).",
        ),
    ] = 1e-4
    output_stride: Annotated[
        int,
        Field(
            ge=1,
            le=1_000_000,
            description="Store every n-th control sample in the results; at most 2e6 stored "
            "samples (horizon / (T_s output_stride)) fit in memory.",
        ),
    ] = 1
    model: Annotated[
        Literal["averaged", "switching"],
        Field(
            description="Plant model: 'averaged' (eqs 1-6, the inverter voltage held over "
            "each sample), or 'switching': each inverter a two-level PWM bridge on an ideal DC "
            "link, the network in the stationary frame, exact between switching instants "
            "(simulation.switching; docs/switching.md)."
        ),
    ] = "averaged"
    control: Annotated[
        Literal["sampled", "continuous"],
        Field(
            description="How the primary controller acts: 'sampled' (default) evaluates it "
            "once per T_s with the inverter voltage held (zero-order hold), as Table I's T_s "
            "implies; 'continuous' applies the same law in continuous time (as a Simulink "
            "model with continuous blocks would), the engine integrating the LTI closed loop "
            "exactly. Discrete controller states become their continuous analogues: PI "
            "integrators integrate, the backward-difference memory becomes a first-order "
            "filter with time constant T_s. Not available with constant-power loads."
        ),
    ] = "sampled"
    hold: Annotated[
        Literal["rotating_frame", "stationary_frame"],
        Field(
            description="How the sampled inverter voltage is held over each sample: "
            "'rotating_frame' (default) keeps its dq value constant (the averaged model's "
            "zero-order hold in the frame turning at 2 pi f_nominal); 'stationary_frame' keeps "
            "its abc value constant, as a modulator that samples once per carrier period does, "
            "so in the dq frame it turns backwards by 2 pi f_nominal T_s over the sample. "
            "Sampled control only; not yet with constant-power loads. See docs/engine.md, "
            "'Voltage hold'."
        ),
    ] = "rotating_frame"
    hold_compensation: Annotated[
        Literal["none", "half_sample"],
        Field(
            description="Angle advance of the commanded inverter voltage under "
            "hold 'stationary_frame': 'none' (default) holds the command as computed; "
            "'half_sample' rotates it forward by 2 pi f_nominal T_s / 2 at the sample, so the "
            "held voltage's average over the sample points along the command (its magnitude "
            "is sinc(2 pi f_nominal T_s / 2) of it). Only with hold 'stationary_frame'."
        ),
    ] = "none"
    engine: Annotated[
        Literal["auto", "dense", "sparse"],
        Field(
            description="How the run is computed: 'dense' forms the exact one-sample maps "
            "(fast for small networks), 'sparse' keeps every matrix sparse and advances each "
            "sample by the action of the exact map on the state (memory and cost "
            "proportional to the network's size); 'auto' (default) takes 'sparse' from "
            "2,000 plant states up. See docs/engine.md, 'Large networks'."
        ),
    ] = "auto"
    switching: Annotated[
        SwitchingSettings,
        Field(
            description="Bridge, modulator and fine-grid output of model 'switching' (also "
            "what 'mgsim compare' runs)."
        ),
    ] = SwitchingSettings()


class Outputs(StrictModel):
    """What a run writes besides the results file."""

    figures: Annotated[
        tuple[Literal["overview", "secondary", "frequency", "protection", "switching"], ...],
        Field(
            strict=False,
            description="Figures to draw: 'overview' (like Figs 4 and 5), 'secondary' "
            "(like Fig 8), 'frequency' (like Fig 9), 'protection' (fault and line currents, "
            "relay operations and breaker actions), 'switching' (the waveforms inside the carrier "
            "periods of a switch-level run's first waveform window, with THD and ripple).",
        ),
    ] = ("overview",)
    compression: Annotated[
        Literal["gzip", "lzf", "none"], Field(description="HDF5 compression filter.")
    ] = "gzip"
    compression_level: Annotated[
        int, Field(ge=0, le=9, description="gzip level (ignored by the other filters).")
    ] = 4
    stream: Annotated[
        Literal["auto"] | bool,
        Field(
            description="Write the results file while the run advances, keeping no sample "
            "in memory after its chunk (the metrics are computed afterwards from a scratch file "
            "beside it, a chunk of samples at a time): memory then does not grow with the "
            "horizon. The file and every number are those of a run held in memory. 'auto' "
            "(default) streams when the run's samples would take more than 1 GiB of memory "
            "(large networks, long horizons). See docs/engine.md, 'Streaming output'."
        ),
    ] = "auto"


class PllSettings(StrictModel):
    """The synchronous-reference-frame PLL that measures each bus's frequency (``/bus/f``)."""

    bandwidth: Annotated[
        Frequency,
        Field(
            gt=0,
            le=1000,
            description="Natural frequency of the PLL loop [Hz] (K_i = (2 pi bw)^2). Default "
            "20 Hz: NOT from the paper, a common choice for grid-following inverters.",
        ),
    ] = 20.0
    damping: Annotated[
        float, Field(gt=0, le=10, description="Damping of the PLL loop [-] (K_p = 2 zeta wc).")
    ] = 0.707
    rocof_window: Annotated[
        Time,
        Field(
            gt=0,
            le=10,
            description="Window of the rate of change of frequency, |f(t) - f(t - w)| / w [s]. "
            "Default 0.1 s (NOT from the paper; grid codes use 0.1 to 0.5 s).",
        ),
    ] = 0.1
    settling_band: Annotated[
        Frequency,
        Field(
            gt=0,
            le=10,
            description="Band of the frequency settling time [Hz]: the time after an event's "
            "start of the last sample at which some bus's frequency lies further than this "
            "from its own frequency at the window's end. Default 0.02 Hz (NOT from the paper).",
        ),
    ] = 0.02


class MetricsSettings(StrictModel):
    """Settings of the transient metrics (Table III and beyond)."""

    overcurrent_pickup: Annotated[
        float,
        Field(
            gt=0,
            le=1000,
            description="Instantaneous overcurrent pickup of every line [pu of I_base]: the "
            "protection check reports when each line current first reaches it. Default 1.0: "
            "a line carrying one DG's rated (base) current.",
        ),
    ] = 1.0
    settling_band: Annotated[
        float,
        Field(
            gt=0,
            lt=1,
            description="Settling band, a fraction of each signal's change across its window "
            "[-] (0.02: the 2 % settling time).",
        ),
    ] = 0.02
    between_samples: Annotated[
        Literal["auto"] | bool,
        Field(
            description="Also report the continuous-time peaks of line current and bus-voltage "
            "deviation between control samples, from the exact solution inside each sample "
            "interval (the at-sample metrics always read every control sample). 'auto' "
            "(default): on for closed loops of at most 300 states, off above (their cost grows "
            "with the square of the state size); true / false force it.",
        ),
    ] = "auto"
    pll: Annotated[PllSettings, Field(description="The PLL that measures the bus frequencies.")] = (
        PllSettings()
    )


class Scenario(StrictModel):
    """A complete mgsim scenario: network, controllers, events and outputs."""

    schema_version: Annotated[
        Literal[1], Field(description="Version of this scenario format; must be 1.")
    ]
    name: Annotated[
        str,
        Field(
            pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$",
            max_length=100,
            description="Scenario name; names the results file (letters, digits, _ . -).",
        ),
    ]
    description: Annotated[str, Field(max_length=10_000, description="Free text.")] = ""
    base: Annotated[PerUnitBase, Field(description="Per-unit base.")]
    simulation: Annotated[Simulation, Field(description="Horizon, sampling and model.")]
    dgs: Annotated[
        tuple[DG, ...],
        Field(strict=False, min_length=1, description="Distributed generators."),
    ]
    buses: Annotated[
        tuple[Bus, ...],
        Field(strict=False, min_length=1, description="Buses and their loads."),
    ]
    lines: Annotated[tuple[Line, ...], Field(strict=False, description="Power lines.")] = ()
    communication: Annotated[
        Communication, Field(description="Communication graph of the control agents.")
    ] = Communication()
    controller: Annotated[
        PrimaryControl,
        Field(description="Primary controller of every DG that no group in 'controllers' names."),
    ]
    controllers: Annotated[
        tuple[ControllerGroup, ...],
        Field(
            strict=False,
            description="Optional groups of DGs with their own primary controller, e.g. "
            "DG1-DG5 consensus_fbl (the 'controller') and DG6 in a group running pi.",
        ),
    ] = ()
    secondary: Annotated[SecondaryControl, Field(description="Secondary control.")] = (
        SecondaryControl()
    )
    events: Annotated[
        tuple[Event, ...],
        Field(strict=False, description="Load steps, ramps and sheds, line trips and recloses."),
    ] = ()
    outputs: Annotated[Outputs, Field(description="Figures and file settings.")] = Outputs()
    metrics: Annotated[MetricsSettings, Field(description="Settings of the transient metrics.")] = (
        MetricsSettings()
    )
    protection: Annotated[
        Protection, Field(description="Relays that report when they would operate.")
    ] = Protection()

    def controller_groups(self) -> tuple[tuple[str, PrimaryControl, tuple[str, ...]], ...]:
        """``(group name, controller, DG ids)`` of every group that has DGs, in DG order of
        the first member; ``"default"`` is the group of the DGs that run ``controller``."""
        grouped = {d for g in self.controllers for d in g.dgs}
        default = tuple(d.id for d in self.dgs if d.id not in grouped)
        order = {d.id: k for k, d in enumerate(self.dgs)}
        groups = [
            (g.name, g.controller, tuple(sorted(g.dgs, key=order.__getitem__)))
            for g in self.controllers
        ]
        if default:
            groups.insert(0, ("default", self.controller, default))
        return tuple(groups)

    def controller_summary(self) -> str:
        """The primary controllers in words: ``"pi"``, or ``"consensus_fbl (DG1, DG2); pi
        (DG3)"`` when groups run their own."""
        groups = self.controller_groups()
        if len(groups) == 1:
            return groups[0][1].kind
        return "; ".join(f"{spec.kind} ({', '.join(dgs)})" for _, spec, dgs in groups)

    def dg_controllers(self) -> tuple[PrimaryControl, ...]:
        """The primary controller of each DG, in DG order."""
        spec = {d: c for _, c, dgs in self.controller_groups() for d in dgs}
        return tuple(spec[d.id] for d in self.dgs)

    @model_validator(mode="after")
    def _cross_field_checks(self, info: ValidationInfo) -> Scenario:
        if info.context and info.context.get("defer_cross_checks"):
            return self
        from mgsim.scenario.errors import format_path
        from mgsim.scenario.rules import cross_field_problems

        problems = list(cross_field_problems(self))
        if problems:
            raise ValueError("; ".join(f"{format_path(loc)}: {msg}" for loc, msg in problems))
        return self
