"""Scenario models of the physical network: per-unit base, DGs, buses with loads, lines."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from mgsim.scenario.base import (
    Capacitance,
    Frequency,
    Identifier,
    Inductance,
    Power,
    Resistance,
    StrictModel,
    Time,
    Voltage,
)
from mgsim.scenario.genset import ExciterChoice, GovernorChoice, MachineSettings, PssSettings
from mgsim.scenario.impairments import LossModel


class PerUnitBase(StrictModel):
    """The per-unit base of the scenario (docs/conventions.md section 3).

    ``V_base`` is the phase peak voltage ``sqrt(2/3) * v_ll``, ``I_base = 2 S / (3 V_base)``.
    """

    s_base: Annotated[
        Power,
        Field(
            ge=1,
            le=1e9,
            description="Three-phase apparent power base [VA]; 1 VA to 1 GVA, from a "
            "laboratory inverter to far beyond any microgrid (a larger base is a unit mistake).",
        ),
    ]
    v_ll_rms: Annotated[
        Voltage,
        Field(
            ge=1,
            le=1e6,
            description="Line-to-line RMS voltage base [V]; 1 V to 1 MV, above any "
            "transmission voltage.",
        ),
    ]
    f_nominal: Annotated[
        Frequency,
        Field(
            ge=1,
            le=1000,
            description="Nominal frequency [Hz]; the common dq frame turns at 2 pi f_nominal "
            "(1 Hz to 1 kHz: power systems run at 50, 60 or 400 Hz).",
        ),
    ] = 60.0


class LCFilter(StrictModel):
    """The LC output filter of a DG (eqs 1-4)."""

    r: Annotated[
        Resistance,
        Field(
            gt=0,
            le=1e6,
            description="Filter inductor resistance r_f [ohm]; at most 1 Mohm, beyond which "
            "the inductor is an open circuit, not a filter.",
        ),
    ]
    L: Annotated[
        Inductance,
        Field(
            ge=1e-6,
            le=10,
            description="Filter inductance L_f [H]; 1 uH to 10 H, from a high-frequency "
            "converter's choke to beyond any grid inverter's filter.",
        ),
    ]
    C: Annotated[
        Capacitance,
        Field(
            ge=1e-9,
            le=0.1,
            description="Filter capacitance C_f [F]; 1 nF to 0.1 F, beyond any AC filter "
            "capacitor bank.",
        ),
    ]


class InverterLimits(StrictModel):
    """Limits of an inverter DG's control: a magnitude limiter on its current reference and
    one on its output voltage (dq magnitudes, phase peak). While a limiter is active the
    engine takes the per-sample path (docs/limits.md)."""

    current: Annotated[
        float | None,
        Field(
            gt=0,
            le=100,
            description="Largest current reference |i_a*| [pu of I_base]; the reference is "
            "scaled down to it (direction kept). None: no limit.",
        ),
    ] = None
    voltage: Annotated[
        float | None,
        Field(
            gt=0,
            le=100,
            description="Largest inverter voltage |v_a| [pu of V_base]; the command is scaled "
            "down to it. None: no limit.",
        ),
    ] = None


class DG(StrictModel):
    """A distributed generator: a source behind an LC filter, connected at one bus."""

    id: Annotated[
        Identifier,
        Field(
            description="Unique DG identifier, used by the "
            "communication graph and the slack choice."
        ),
    ]
    bus: Annotated[Identifier, Field(description="Id of the bus the filter capacitor sits on.")]
    source: Annotated[
        Literal["inverter", "synchronous_generator"],
        Field(
            description="Source kind. 'inverter': averaged voltage-source inverter. "
            "'synchronous_generator': a genset ('machine', 'governor', 'exciter', 'pss'); "
            "its stator replaces the filter inductor (filter r and L are not used), the "
            "filter capacitor stays its terminal capacitance; it runs no primary controller."
        ),
    ] = "inverter"
    filter: Annotated[LCFilter, Field(description="LC output filter.")]
    P_max: Annotated[
        float,
        Field(gt=0, le=100, description="Maximum generation P_max [pu of s_base]."),
    ]
    V_set: Annotated[
        float,
        Field(
            gt=0.5,
            lt=1.5,
            description="Bus voltage magnitude setpoint V* [pu of the phase peak base].",
        ),
    ] = 1.0
    limits: Annotated[
        InverterLimits | None,
        Field(description="Current and voltage limiters (none by default: the paper's DGs)."),
    ] = None
    machine: Annotated[
        MachineSettings | None,
        Field(description="A synchronous generator's machine data (source "
              "'synchronous_generator' only)."),
    ] = None  # fmt: skip
    governor: Annotated[
        GovernorChoice | None,
        Field(
            description="A genset's governor: 'tgov1' or 'degov1' (none: constant mechanical "
            "torque)."
        ),
    ] = None
    exciter: Annotated[
        ExciterChoice | None,
        Field(
            description="A genset's exciter and voltage regulator: 'sexs' or 'st1a' (none: "
            "constant field)."
        ),
    ] = None
    pss: Annotated[
        PssSettings | None,
        Field(description="A genset's power system stabilizer (needs an exciter)."),
    ] = None


class Load(StrictModel):
    """A load at a bus, sized by its power at rated (1 pu) voltage."""

    model: Annotated[
        Literal["constant_impedance", "constant_current", "constant_power"],
        Field(
            description="Load model: constant_impedance (the paper's 'constant load'), "
            "constant_current, or constant_power."
        ),
    ] = "constant_impedance"
    P: Annotated[
        float,
        Field(ge=0, le=100, description="Active power at 1 pu voltage [pu of s_base]."),
    ]
    Q: Annotated[
        float,
        Field(
            ge=-100,
            le=100,
            description="Reactive power at 1 pu voltage [pu of s_base]; positive is inductive.",
        ),
    ] = 0.0


class Bus(StrictModel):
    """A bus of the network; in the averaged model every bus carries one DG's filter capacitor."""

    id: Annotated[Identifier, Field(description="Unique bus identifier.")]
    load: Annotated[Load | None, Field(description="The load at this bus; none if omitted.")] = None


class Line(StrictModel):
    """A power line between two buses, modelled as a series RL branch (eqs 5-6)."""

    id: Annotated[Identifier, Field(description="Unique line identifier.")]
    from_bus: Annotated[
        Identifier,
        Field(
            alias="from",
            description="Bus at the sending end; positive current leaves it.",
        ),
    ]
    to: Annotated[Identifier, Field(description="Bus at the receiving end.")]
    r: Annotated[
        Resistance,
        Field(
            gt=0,
            le=1e6,
            description="Line resistance r_l [ohm]; at most 1 Mohm, beyond which the line is "
            "open (and the power flow's branch weights underflow).",
        ),
    ]
    L: Annotated[
        Inductance,
        Field(
            ge=1e-9,
            le=10,
            description="Line inductance L_l [H]; 1 nH (a few millimetres of conductor) to "
            "10 H, far beyond any line or reactor.",
        ),
    ]


class CommEdge(StrictModel):
    """An undirected communication link between two DG agents."""

    from_dg: Annotated[Identifier, Field(alias="from", description="One end (a DG id).")]
    to: Annotated[Identifier, Field(description="The other end (a DG id).")]
    a_ij: Annotated[
        float | None,
        Field(
            ge=0,
            le=1e6,
            description="Consensus weight a_ij of this link in the primary controller "
            "[1/s]; when omitted, the controller's a_ij applies.",
        ),
    ] = None
    delay: Annotated[
        Time | None,
        Field(
            ge=0,
            le=1,
            description="Transport delay of this link [s], both directions, a whole number "
            "of control samples: the primary consensus term of eq (14) uses the neighbour's "
            "voltage error this late (modelled exactly, as shift registers). When omitted, "
            "`communication.delay` applies.",
        ),
    ] = None
    loss: Annotated[
        LossModel | None,
        Field(
            description="Packet loss of this link's primary consensus messages (each "
            "direction its own draws); when omitted, `communication.loss` applies.",
        ),
    ] = None


class Communication(StrictModel):
    """The communication graph of the control agents (one agent per DG)."""

    edges: Annotated[
        tuple[CommEdge, ...] | None,
        Field(
            strict=False,
            description="Undirected links between DGs. When omitted, the graph of the physical "
            "lines is used (DGs linked when their buses are joined by a line).",
        ),
    ] = None
    delay: Annotated[
        Time,
        Field(
            ge=0,
            le=1,
            description="Transport delay of every link that does not set its own [s], a whole "
            "number of control samples (see `edges[].delay`). 0: the neighbours' errors "
            "arrive in the sample they are measured, as in the paper.",
        ),
    ] = 0.0
    loss: Annotated[
        LossModel | None,
        Field(
            description="Packet loss of the primary consensus messages (one per control "
            "sample and direction) on every link that does not set its own; draws from "
            "`seed`.",
        ),
    ] = None
    on_loss: Annotated[
        Literal["hold", "drop"],
        Field(
            description="A lost primary message: 'hold' uses the last one received (a "
            "state per direction), 'drop' leaves the neighbour's term out of that sample.",
        ),
    ] = "hold"
    seed: Annotated[
        int,
        Field(
            ge=0,
            le=2**63 - 1,
            description="Seed of every random impairment (packet loss) [-]; stored with the "
            "results. The draws of a secondary update at t come from the seed and t.",
        ),
    ] = 0
