"""The switch-level model's settings (``simulation.switching``) and their rules.

``simulation.model: switching`` replaces each inverter's averaged voltage by a three-phase
two-level bridge on an ideal DC link, modulated by carrier-based PWM with regular sampling
(:mod:`mgsim.physics.pwm`); the network runs in the stationary frame
(:mod:`mgsim.engine.switching`). These settings are read by that model only (and by
``mgsim compare``, which runs it beside the averaged one).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field

from mgsim.scenario.base import Frequency, Loc, StrictModel, Time, Voltage
from mgsim.scenario.engine_choice import uses_sparse_engine

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario

LINEAR_RANGE = {"min_max": 2.0 / math.sqrt(3.0), "sine_triangle": 1.0}
"""Largest modulation index ``2 |v*| / V_dc`` [-] without over-modulation, per modulation."""

MAX_WAVEFORM_POINTS = 2_000_000
"""Most fine-grid points all waveform windows together may ask for."""


class WaveformWindow(StrictModel):
    """A stretch of the run whose waveforms are kept inside the carrier periods."""

    start: Annotated[Time, Field(ge=0, description="Window start [s].")]
    end: Annotated[Time, Field(gt=0, description="Window end [s] (after start).")]
    points_per_carrier: Annotated[
        int,
        Field(
            ge=4,
            le=1000,
            description="Points per carrier period [-] (uniform; default 40). The THD and "
            "ripple of the window are computed on them.",
        ),
    ] = 40


class SwitchingSettings(StrictModel):
    """The bridge, the modulator and the fine-grid output of ``simulation.model: switching``."""

    V_dc: Annotated[
        Voltage,
        Field(
            gt=0,
            le=1e6,
            description="DC-link voltage of every inverter [V], an ideal source. Default 700 "
            "V: NOT from the paper (which gives none); it leaves min-max modulation in its "
            "linear range at a 380 V line-to-line grid.",
        ),
    ] = 700.0
    carriers_per_sample: Annotated[
        int | None,
        Field(
            ge=1,
            le=1000,
            description="Carrier periods per control sample [-] (the carrier frequency is "
            "carriers_per_sample / T_s). Default 1 (10 kHz at Table I's T_s; NOT from the "
            "paper). Give this or carrier_frequency, not both.",
        ),
    ] = None
    carrier_frequency: Annotated[
        Frequency | None,
        Field(
            gt=0,
            le=1e8,
            description="Carrier frequency [Hz]; regular sampling needs a whole number of "
            "carrier periods per control sample (f_c T_s an integer).",
        ),
    ] = None
    modulation: Annotated[
        Literal["min_max", "sine_triangle"],
        Field(
            description="'min_max' (default): sine-triangle with min-max zero-sequence "
            "injection, equivalent to space-vector PWM (linear up to a modulation index "
            "2/sqrt(3)); 'sine_triangle': plain sine-triangle (linear up to 1)."
        ),
    ] = "min_max"
    angle: Annotated[
        Literal["mid_carrier", "carrier_start"],
        Field(
            description="Angle at which each carrier period turns the dq command into its "
            "abc references: 'mid_carrier' (default), the centre of the period, where the "
            "symmetric pulses are centred; 'carrier_start', its start (no angle "
            "compensation)."
        ),
    ] = "mid_carrier"
    dead_time: Annotated[
        Time,
        Field(
            ge=0,
            le=1e-3,
            description="Dead time of every leg [s] (default 0: ideal switches). Each "
            "commanded edge that the phase current opposes is delayed by it (a rising edge "
            "when the current leaves the leg, a falling one when it enters), the current's "
            "sign taken from the exact solution at the commanded instant. Must be shorter "
            "than half a carrier period. 1-3 us is typical (NOT from the paper).",
        ),
    ] = 0.0
    load_substeps: Annotated[
        int,
        Field(
            ge=1,
            le=64,
            description="Constant-power loads only: sub-intervals of each control sample, "
            "each with its own collocation polynomial of the load currents [-]. Default 8 "
            "(about 5e-7 pu against Radau at 10 kHz; 4: 7e-6, 16: 2e-8; the cost grows "
            "with it). See docs/switching.md.",
        ),
    ] = 8
    start: Annotated[
        Literal["averaged", "periodic"],
        Field(
            description="Initial state: 'averaged' (default), the averaged model's steady "
            "state (the ripple and the averaging error then settle at the start); "
            "'periodic', the switch-level loop's own periodic steady state over the common "
            "period of carrier and fundamental (found by a chord iteration; a few seconds "
            "for six_dg). The run reports how far the averaged one is from it."
        ),
    ] = "averaged"
    waveforms: Annotated[
        tuple[WaveformWindow, ...],
        Field(
            strict=False,
            description="Windows whose waveforms are stored inside the carrier periods "
            "(/switching/waveform in the results; THD and ripple). Default none.",
        ),
    ] = ()

    def carriers(self, T_s: float) -> int:
        """Carrier periods per control sample [-] (after the rules passed)."""
        if self.carrier_frequency is not None:
            return round(self.carrier_frequency * T_s)
        return self.carriers_per_sample or 1


def reactive_settings(sc: Scenario) -> dict[str, list[tuple[float, float]]]:
    """Per bus with a constant-impedance load whose reactive power is not zero at some
    time, its ``(P, Q)`` [pu] initially and after each load step that sets ``Q``."""
    out: dict[str, list[tuple[float, float]]] = {}
    for b in sc.buses:
        if b.load is None or b.load.model != "constant_impedance":
            continue
        settings = [(b.load.P, b.load.Q)]
        q = b.load.Q
        for e in sorted(sc.events, key=lambda e: e.span()[0]):
            if getattr(e, "bus", None) == b.id and hasattr(e, "P") and hasattr(e, "Q"):
                q = e.Q if e.Q is not None else q
                settings.append((e.P, q))
        if any(qq != 0 for _, qq in settings):
            out[b.id] = settings
    return out


def _reactive_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """A reactive load's branch (RL or RC) must keep its kind, and an RC branch needs a
    resistance."""
    index = {b.id: i for i, b in enumerate(sc.buses)}
    for bus, settings in reactive_settings(sc).items():
        loc: Loc = ("buses", index[bus], "load", "Q")
        signs = {q > 0 for _, q in settings if q != 0}
        if len(signs) > 1:
            yield (
                loc,
                (
                    f"at switch level the reactive load at {bus} is a series RL or RC branch, "
                    "so its Q must keep its sign over the run"
                ),
            )
        elif signs == {False} and any(p == 0 for p, q in settings if q != 0):
            yield (
                loc,
                (
                    f"a purely capacitive load (P = 0, Q < 0) at {bus} has no series resistance "
                    "at switch level: give it some active power"
                ),
            )


def pwm_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Rules of the switch-level model: what it runs with, a whole number of carriers per
    sample, a DC link high enough for the references, windows inside the horizon."""
    sim = sc.simulation
    if sim.model != "switching":
        return
    here: Loc = ("simulation", "model")
    unsupported = [
        (sim.control == "continuous", "continuous control (a modulator samples: use 'sampled')"),
        (uses_sparse_engine(sc), "the sparse engine (use simulation.engine 'dense')"),
        (sim.hold != "rotating_frame", "simulation.hold (the modulator is the hold here)"),
        (sc.outputs.stream is True, "outputs.stream (a switching run is held in memory)"),
    ]
    for applies, what in unsupported:
        if applies:
            yield here, f"the switching model is not available with {what} yet"
    yield from _carrier_problems(sc)
    yield from _reactive_problems(sc)
    yield from _link_problems(sc)
    yield from _window_problems(sc)


def _carrier_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    sw, T_s = sc.simulation.switching, sc.simulation.T_s
    loc: Loc = ("simulation", "switching", "carrier_frequency")
    if sw.carrier_frequency is not None and sw.carriers_per_sample is not None:
        yield loc, "give carrier_frequency or carriers_per_sample, not both"
    elif sw.carrier_frequency is not None:
        per = sw.carrier_frequency * T_s
        if abs(per - round(per)) > 1e-9 * max(per, 1.0) or round(per) < 1:
            low, high = max(1, math.floor(per)), max(1, math.ceil(per))
            yield (
                loc,
                (
                    f"{sw.carrier_frequency:g} Hz is {per:.6g} carrier periods per control "
                    f"sample (T_s = {T_s:g} s); regular sampling needs a whole number: use "
                    f"{low / T_s:g} Hz or {high / T_s:g} Hz (carriers_per_sample {low} or {high})"
                ),
            )


def _link_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """The DC link against the largest bus-voltage reference (the inverter needs at least
    that; the filter drop and transients come on top and are reported as over-modulation)."""
    sw = sc.simulation.switching
    v_base = math.sqrt(2.0 / 3.0) * sc.base.v_ll_rms
    v_peak = max(float(dg.V_set) for dg in sc.dgs) * v_base
    index = 2.0 * v_peak / sw.V_dc
    top = LINEAR_RANGE[sw.modulation]
    if index > top:
        yield (
            ("simulation", "switching", "V_dc"),
            (
                f"V_dc {sw.V_dc:g} V is too low: the bus-voltage references need a phase peak of "
                f"{v_peak:.4g} V, a modulation index of {index:.3f}, beyond {top:.3f} "
                f"({sw.modulation}); raise V_dc to at least {2.0 * v_peak / top:.4g} V"
            ),
        )


def _window_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    sim = sc.simulation
    sw = sim.switching
    T_c = sim.T_s / sw.carriers(sim.T_s)
    if sw.dead_time >= T_c / 2:
        yield (
            ("simulation", "switching", "dead_time"),
            (
                f"a dead time of {sw.dead_time:g} s is not shorter than half a carrier period "
                f"({T_c / 2:g} s): lower it or the carrier frequency"
            ),
        )
    total = 0.0
    for i, w in enumerate(sw.waveforms):
        loc: Loc = ("simulation", "switching", "waveforms", i)
        if w.end <= w.start:
            yield (*loc, "end"), f"the window ends ({w.end:g} s) before it starts ({w.start:g} s)"
        elif w.end > sim.horizon:
            yield (*loc, "end"), f"the window ends after the horizon ({sim.horizon:g} s)"
        total += max(w.end - w.start, 0.0) / T_c * w.points_per_carrier
    if total > MAX_WAVEFORM_POINTS:
        yield (
            ("simulation", "switching", "waveforms"),
            (
                f"the windows ask for {total:.3g} points; at most {MAX_WAVEFORM_POINTS:.0e} fit: "
                "shorten them or lower points_per_carrier"
            ),
        )
