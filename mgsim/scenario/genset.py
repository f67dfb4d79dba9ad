"""Scenario models of a synchronous-generator genset's data (``dgs[].machine``,
``governor``, ``exciter``, ``pss``) and their rules.

The equations are those of :mod:`mgsim.physics.machine` and
:mod:`mgsim.physics.machine_controls`. Defaults: reactances and time constants are ANDES's
GENROU defaults (CURENT/andes, ``andes/models/synchronous/genrou.py``) with ``x''_q = x''_d``;
TGOV1, SEXS and the stabilizer's are ANDES's and the roadmap's; the values marked "typical"
come from no source. :func:`network_genset` turns a genset DG's settings into the physics
model the plant runs (:mod:`mgsim.model.gensets`); :func:`genset_engine_problems` the
settings the engine's genset path does not run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Discriminator, Field, Tag

from mgsim.physics.machine import (
    MachineData,
    StatorCurrentForm,
    TwoAxisCurrentForm,
    data_problems,
)
from mgsim.physics.machine_controls import DEGOV1, SEXS, ST1A, TGOV1, LeadLagPSS
from mgsim.physics.network_genset import NetworkGenset
from mgsim.scenario.base import Power, StrictModel, Time

if TYPE_CHECKING:
    from mgsim.scenario.components import DG
    from mgsim.scenario.scenario import Scenario

Loc = tuple[str | int, ...]


class MachineSettings(StrictModel):
    """A synchronous machine's data, per unit on its own base (``S_rated``, the system's
    phase-peak voltage base)."""

    model: Annotated[
        Literal["sauer_pai_6", "two_axis"],
        Field(
            description="'sauer_pai_6': sixth order with stator fluxes (needs x_d_st = "
            "x_q_st; its stator the DG's branch behind e''); 'two_axis': e'_q, e'_d and the "
            "shaft, the lower-order option for comparison (needs x_q_t = x_d_t; its stator "
            "the DG's branch behind e')."
        ),
    ] = "sauer_pai_6"
    S_rated: Annotated[
        Power,
        Field(
            gt=0,
            le=1e9,
            description="Rated power, the machine base [VA]. Default 2.5 kVA: "
            "typical value, not from a source (P_max 0.2 pu of 10 kVA is 80 % of it).",
        ),
    ] = 2500.0
    H: Annotated[
        float,
        Field(
            gt=0,
            le=100,
            description="Inertia constant [s]. Default 1.0 s: "
            "typical of a small diesel genset, not from a source.",
        ),
    ] = 1.0
    D: Annotated[float, Field(ge=0, le=100, description="Damping [pu torque / pu speed].")] = 0.0
    r_a: Annotated[
        float,
        Field(
            ge=0,
            le=1,
            description="Stator resistance [pu]. Default 0.02: typical value, not from a source.",
        ),
    ] = 0.02
    x_l: Annotated[
        float,
        Field(
            ge=0,
            le=10,
            description="Leakage reactance [pu]. Default 0.15: typical value, not from a source.",
        ),
    ] = 0.15
    x_d: Annotated[float, Field(gt=0, le=10, description="x_d [pu] (GENROU default).")] = 1.9
    x_q: Annotated[float, Field(gt=0, le=10, description="x_q [pu] (GENROU default).")] = 1.7
    x_d_t: Annotated[float, Field(gt=0, le=10, description="x'_d [pu] (GENROU default).")] = 0.302
    x_q_t: Annotated[float, Field(gt=0, le=10, description="x'_q [pu] (GENROU default).")] = 0.5
    x_d_st: Annotated[float, Field(gt=0, le=10, description="x''_d [pu] (GENROU default).")] = 0.3
    x_q_st: Annotated[float, Field(gt=0, le=10, description="x''_q [pu] (= x''_d).")] = 0.3
    T_d0_t: Annotated[Time, Field(gt=0, le=100, description="T'_d0 [s] (GENROU default).")] = 8.0
    T_q0_t: Annotated[Time, Field(gt=0, le=100, description="T'_q0 [s] (GENROU default).")] = 0.8
    T_d0_st: Annotated[Time, Field(gt=0, le=10, description="T''_d0 [s] (GENROU default).")] = 0.04
    T_q0_st: Annotated[Time, Field(gt=0, le=10, description="T''_q0 [s] (GENROU default).")] = 0.02

    def data(self, omega_b: float) -> MachineData:
        """The per-unit data of :mod:`mgsim.physics.machine` at base frequency ``omega_b``."""
        names = (
            "H",
            "D",
            "r_a",
            "x_l",
            "x_d",
            "x_q",
            "x_d_t",
            "x_q_t",
            "x_d_st",
            "x_q_st",
            "T_d0_t",
            "T_q0_t",
            "T_d0_st",
            "T_q0_st",
        )
        return MachineData(**{n: float(getattr(self, n)) for n in names}, omega_b=omega_b)


class GovernorSettings(StrictModel):
    """TGOV1 (:class:`mgsim.physics.machine_controls.TGOV1`; ANDES defaults)."""

    model: Annotated[Literal["tgov1"], Field(description="Governor model.")] = "tgov1"
    R: Annotated[float, Field(gt=0, le=1, description="Droop [pu].")] = 0.05
    T_1: Annotated[Time, Field(gt=0, le=100, description="Valve lag [s].")] = 0.1
    T_2: Annotated[Time, Field(ge=0, le=100, description="Reheater lead [s].")] = 0.2
    T_3: Annotated[Time, Field(gt=0, le=100, description="Reheater lag [s].")] = 10.0
    V_min: Annotated[float, Field(ge=-10, le=10, description="Valve minimum [pu].")] = 0.0
    V_max: Annotated[float, Field(ge=-10, le=10, description="Valve maximum [pu].")] = 1.2
    D_t: Annotated[float, Field(ge=0, le=100, description="Turbine damping [pu].")] = 0.0


class ExciterSettings(StrictModel):
    """SEXS (:class:`mgsim.physics.machine_controls.SEXS`; ANDES defaults, limits typical)."""

    model: Annotated[Literal["sexs"], Field(description="Exciter model.")] = "sexs"
    K: Annotated[float, Field(gt=0, le=1000, description="Gain [pu].")] = 20.0
    T_a_over_T_b: Annotated[float, Field(gt=0, le=10, description="T_a / T_b [-].")] = 0.4
    T_b: Annotated[Time, Field(gt=0, le=100, description="Lead-lag lag T_b [s].")] = 5.0
    T_e: Annotated[Time, Field(gt=0, le=100, description="Exciter time constant [s].")] = 1.0
    E_min: Annotated[
        float,
        Field(
            ge=-100,
            le=100,
            description="Field minimum [pu]. Default -5: typical value, not from a source.",
        ),
    ] = -5.0
    E_max: Annotated[
        float,
        Field(
            ge=-100,
            le=100,
            description="Field maximum [pu]. Default 5: typical value, not from a source.",
        ),
    ] = 5.0


class DieselGovernorSettings(StrictModel):
    """DEGOV1 (:class:`mgsim.physics.machine_controls.DEGOV1`): a diesel governor with the
    engine's dead time. Typical values, not from a source."""

    model: Annotated[Literal["degov1"], Field(description="Governor model.")]
    R: Annotated[float, Field(ge=0, le=1, description="Droop on the throttle [pu].")] = 0.05
    T_1: Annotated[Time, Field(gt=0, le=100, description="Control box T_1 [s].")] = 0.2
    T_2: Annotated[Time, Field(gt=0, le=100, description="Control box T_2 [s].")] = 0.3
    T_3: Annotated[Time, Field(ge=0, le=100, description="Control box lead T_3 [s].")] = 0.5
    K: Annotated[float, Field(gt=0, le=1000, description="Actuator gain [pu/s].")] = 20.0
    T_4: Annotated[Time, Field(ge=0, le=100, description="Actuator lead T_4 [s].")] = 1.0
    T_5: Annotated[Time, Field(gt=0, le=100, description="Actuator lag T_5 [s].")] = 0.1
    T_6: Annotated[Time, Field(gt=0, le=100, description="Actuator lag T_6 [s].")] = 0.2
    T_D: Annotated[
        Time,
        Field(ge=0, le=1, description="Engine dead time [s] (second-order Pade approximant)."),
    ] = 0.02
    T_min: Annotated[float, Field(ge=-10, le=10, description="Throttle minimum [pu].")] = 0.0
    T_max: Annotated[float, Field(ge=-10, le=10, description="Throttle maximum [pu].")] = 1.1


class StaticExciterSettings(StrictModel):
    """IEEE ST1A (:class:`mgsim.physics.machine_controls.ST1A`) without rate feedback or
    commutation drop. Typical values, not from a source."""

    model: Annotated[Literal["st1a"], Field(description="Exciter model.")]
    T_R: Annotated[Time, Field(gt=0, le=10, description="Transducer lag [s].")] = 0.02
    T_C: Annotated[Time, Field(ge=0, le=100, description="First lead [s].")] = 1.0
    T_B: Annotated[Time, Field(gt=0, le=100, description="First lag [s].")] = 10.0
    T_C1: Annotated[Time, Field(ge=0, le=100, description="Second lead [s].")] = 1.0
    T_B1: Annotated[Time, Field(gt=0, le=100, description="Second lag [s].")] = 1.0
    K_A: Annotated[float, Field(gt=0, le=10000, description="Amplifier gain [pu].")] = 200.0
    T_A: Annotated[Time, Field(gt=0, le=10, description="Amplifier lag [s].")] = 0.02
    V_Amin: Annotated[float, Field(ge=-100, le=100, description="Amplifier minimum [pu].")] = -6.0
    V_Amax: Annotated[float, Field(ge=-100, le=100, description="Amplifier maximum [pu].")] = 6.0
    V_Rmin: Annotated[
        float, Field(ge=-100, le=100, description="Field minimum per pu terminal voltage [pu].")
    ] = -6.0
    V_Rmax: Annotated[
        float, Field(ge=-100, le=100, description="Field maximum per pu terminal voltage [pu].")
    ] = 6.4


class PssSettings(StrictModel):
    """The two-lead-lag stabilizer on the speed deviation
    (:class:`mgsim.physics.machine_controls.LeadLagPSS`; typical values, not from a source)."""

    model: Annotated[Literal["lead_lag"], Field(description="Stabilizer model.")] = "lead_lag"
    K_s: Annotated[float, Field(ge=0, le=1000, description="Gain [pu / pu speed].")] = 10.0
    T_w: Annotated[Time, Field(gt=0, le=100, description="Washout [s].")] = 10.0
    T_1: Annotated[Time, Field(ge=0, le=100, description="First lead [s].")] = 0.05
    T_2: Annotated[Time, Field(gt=0, le=100, description="First lag [s].")] = 0.02
    T_3: Annotated[Time, Field(ge=0, le=100, description="Second lead [s].")] = 3.0
    T_4: Annotated[Time, Field(gt=0, le=100, description="Second lag [s].")] = 5.4
    L_min: Annotated[float, Field(ge=-10, le=0, description="Output minimum [pu].")] = -0.1
    L_max: Annotated[float, Field(ge=0, le=10, description="Output maximum [pu].")] = 0.1


LIMITS = {
    "tgov1": (("V_min", "V_max"),),
    "degov1": (("T_min", "T_max"),),
    "sexs": (("E_min", "E_max"),),
    "st1a": (("V_Amin", "V_Amax"), ("V_Rmin", "V_Rmax")),
}
"""Each control model's bounds, ``(lower, upper)`` pairs."""

GENSET_PARTS = ("machine", "governor", "exciter", "pss")
"""The DG fields of a genset's data."""


def genset_problems(dgs: tuple[object, ...]) -> Iterator[tuple[Loc, str]]:
    """Located problems of the genset data of ``dgs`` (the scenario's DGs): genset fields on
    an inverter, a genset without machine data, inconsistent machine data, limits the wrong
    way round, a stabilizer without an exciter, a sixth-order machine with x''_d != x''_q."""
    for i, dg in enumerate(dgs):
        source = getattr(dg, "source", "inverter")
        given = [p for p in GENSET_PARTS if getattr(dg, p, None) is not None]
        if source != "synchronous_generator":
            for part in given:
                yield (("dgs", i, part), f"'{part}' is for source 'synchronous_generator' only")
            continue
        machine: MachineSettings | None = getattr(dg, "machine", None)
        if machine is None:
            yield (("dgs", i, "source"), "a synchronous generator needs its 'machine' data")
            continue
        for field, message in data_problems(machine.data(1.0)):
            yield (("dgs", i, "machine", field), message)
        if machine.model == "sauer_pai_6" and machine.x_d_st != machine.x_q_st:
            yield (
                ("dgs", i, "machine", "x_q_st"),
                f"the sixth-order model needs x_q_st = x_d_st ({machine.x_d_st}): its stator "
                "is an inductor of the network behind the sub-transient voltage",
            )
        yield from _limits(i, dg)


def _limits(i: int, dg: object) -> Iterator[tuple[Loc, str]]:
    """Bounds the wrong way round, and a stabilizer with no exciter to act through."""
    for part in ("governor", "exciter"):
        spec = getattr(dg, part, None)
        for low, high in LIMITS.get(getattr(spec, "model", ""), ()):
            if not getattr(spec, low) < getattr(spec, high):
                yield (("dgs", i, part, low), f"{low} must be below {high}")
    if getattr(dg, "pss", None) is not None and getattr(dg, "exciter", None) is None:
        yield (("dgs", i, "pss"), "a stabilizer acts through the exciter: give 'exciter' too")


def network_genset(dg: DG, omega_b: float) -> NetworkGenset:
    """The physics model of a genset DG (validated data) at base frequency ``omega_b``
    [rad/s]: its machine in stator-current form and its controls."""
    assert dg.machine is not None
    pss = dg.pss
    data = dg.machine.data(omega_b)
    return NetworkGenset(
        StatorCurrentForm(data) if dg.machine.model == "sauer_pai_6" else TwoAxisCurrentForm(data),
        _governor(dg.governor),
        _exciter(dg.exciter),
        None
        if pss is None
        else LeadLagPSS(pss.K_s, pss.T_w, pss.T_1, pss.T_2, pss.T_3, pss.T_4, pss.L_min, pss.L_max),
    )


def _governor(g: GovernorSettings | DieselGovernorSettings | None) -> TGOV1 | DEGOV1 | None:
    """The physics model of a governor's settings."""
    if g is None:
        return None
    if isinstance(g, DieselGovernorSettings):
        return DEGOV1(g.R, g.T_1, g.T_2, g.T_3, g.K, g.T_4, g.T_5, g.T_6, g.T_D, g.T_min, g.T_max)
    return TGOV1(g.R, g.T_1, g.T_2, g.T_3, g.V_min, g.V_max, g.D_t)


def _exciter(e: ExciterSettings | StaticExciterSettings | None) -> SEXS | ST1A | None:
    """The physics model of an exciter's settings."""
    if e is None:
        return None
    if isinstance(e, StaticExciterSettings):
        return ST1A(e.T_R, e.T_C, e.T_B, e.T_C1, e.T_B1, e.K_A, e.T_A, e.V_Amin, e.V_Amax,
                    e.V_Rmin, e.V_Rmax)  # fmt: skip
    return SEXS(e.K, e.T_a_over_T_b, e.T_b, e.T_e, e.E_min, e.E_max)


def genset_engine_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """What the engine's genset path does not run, located: a two-axis machine with
    x'_q != x'_d, inverter limits or a primary controller on a genset, a plant of gensets
    only, and the simulation settings the path does not take (switch level, continuous
    control, the stationary-frame hold, constant-power loads)."""
    dgs = sc.dgs
    at = [i for i, dg in enumerate(dgs) if dg.source == "synchronous_generator"]
    if not at:
        return
    for i in at:
        dg = dgs[i]
        machine = dg.machine
        if machine is not None and machine.model == "two_axis" and machine.x_q_t != machine.x_d_t:
            yield (
                ("dgs", i, "machine", "x_q_t"),
                f"the two-axis model needs x_q_t = x_d_t ({machine.x_d_t}) in the plant: its "
                "stator is a network branch behind the transient voltage",
            )
        if dg.limits is not None:
            yield (("dgs", i, "limits"), "inverter limits are for inverters, not a genset")
    ids = {dgs[i].id for i in at}
    for g, group in enumerate(sc.controllers):
        for j, d in enumerate(group.dgs):
            if d in ids:
                yield (("controllers", g, "dgs", j),
                       f"{d} is a genset: it runs no primary controller (its governor and "
                       "exciter are its controls)")  # fmt: skip
    if len(at) == len(dgs):
        yield (("dgs",), "a plant of gensets only has no inverter to run the primary control")
    yield from _genset_simulation(sc)


def _genset_simulation(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """The simulation settings the genset path does not take."""
    sim = sc.simulation
    why = "with a genset"
    if sim.model != "averaged":
        yield (
            ("simulation", "model"),
            f"the switch-level model does not run {why}: use 'averaged'",
        )
    if sim.control != "sampled":
        yield (("simulation", "control"), f"continuous control does not run {why}: use 'sampled'")
    if sim.hold != "rotating_frame":
        yield (("simulation", "hold"), f"the stationary-frame hold does not run {why}")
    for b, bus in enumerate(sc.buses):
        if bus.load is not None and bus.load.model == "constant_power":
            yield (("buses", b, "load", "model"),
                   f"constant-power loads do not run {why} yet: use constant_impedance or "
                   "constant_current")  # fmt: skip


def _tag(default: str) -> Callable[[object], str]:
    """The ``model`` of a control's settings (a mapping or a model), ``default`` if absent."""

    def model(value: object) -> str:  # the name error paths show: "...governor.model"
        if isinstance(value, dict):
            return str(value.get("model", default))
        return str(getattr(value, "model", default))

    return model


GovernorChoice = Annotated[
    Annotated[GovernorSettings, Tag("tgov1")] | Annotated[DieselGovernorSettings, Tag("degov1")],
    Discriminator(_tag("tgov1")),
]
"""A governor's settings by its ``model`` (``tgov1`` when not given)."""

ExciterChoice = Annotated[
    Annotated[ExciterSettings, Tag("sexs")] | Annotated[StaticExciterSettings, Tag("st1a")],
    Discriminator(_tag("sexs")),
]
"""An exciter's settings by its ``model`` (``sexs`` when not given)."""
