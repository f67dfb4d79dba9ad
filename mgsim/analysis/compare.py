"""``mgsim compare``: one scenario on the averaged and on the switch-level model, side by side.

Both runs start from the same averaged steady state and see the same events, references and
controllers; they differ only in the inverter (a held dq voltage against a PWM bridge) and
the frame the network is integrated in. Per signal group the comparison reports the largest
difference at the control samples, the fundamental of each model over the waveform window,
and the switch-level ripple and THD there; then the Table III metrics of both.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import build_model
from mgsim.divergence import check_run
from mgsim.engine.run import SimulationError, simulate
from mgsim.results import Results, results_metrics
from mgsim.scenario.pwm import WaveformWindow
from mgsim.scenario.scenario import Scenario
from mgsim.switching_report import fundamental_fit

Array = NDArray[np.float64]

GROUPS = (("i_a", "i_ad", "i_aq", "dg", "A"), ("v_o", "v_od", "v_oq", "bus", "V"),
          ("i_l", "i_ld", "i_lq", "line", "A"))  # fmt: skip
"""``(signal, d block, q block, element kind, unit)`` of the compared plant quantities."""

DEFAULT_WINDOW_S = 0.05
"""Without a waveform window in the scenario, the last this many seconds of the run [s]."""


@dataclass(frozen=True)
class ModelRun:
    """One model's run: its results, or why it stopped."""

    model: str
    results: Results | None
    failure: str
    seconds: float
    diverging: bool = False


@dataclass(frozen=True)
class SignalRow:
    """One signal group's comparison (the worst element of the group)."""

    signal: str
    unit: str
    max_difference: float
    """Largest ``|x_switching - x_averaged|`` of a dq vector at the samples [pu]."""
    element: str
    time: float
    fundamental_averaged: float
    """Mean magnitude over the window [pu] (the averaged model's phase amplitude)."""
    fundamental_switching: float
    """Fitted fundamental amplitude of phase a over the window [pu]."""
    thd: float
    ripple: float
    """Switch-level ripple, peak to peak within a carrier period [pu]."""


@dataclass(frozen=True)
class Comparison:
    """Both runs and their comparison."""

    scenario: Scenario
    """The switch-level scenario that ran (with the window used)."""
    averaged: ModelRun
    switching: ModelRun
    rows: tuple[SignalRow, ...] = ()
    metrics: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Headline metric -> (averaged, switching)."""


def as_model(sc: Scenario, model: str) -> Scenario:
    """``sc`` on the given plant model; the switch-level one gets a waveform window (the
    last :data:`DEFAULT_WINDOW_S` of the run) when the scenario has none."""
    sim = sc.simulation
    sw = sim.switching
    if model == "switching" and not sw.waveforms:
        start = max(0.0, sim.horizon - DEFAULT_WINDOW_S)
        sw = sw.model_copy(update={"waveforms": (WaveformWindow(start=start, end=sim.horizon),)})
    updated = sim.model_copy(update={"model": model, "switching": sw})
    return sc.model_copy(update={"simulation": updated})


def run_model(sc: Scenario, model: str, text: str | None = None) -> ModelRun:
    """Run ``sc`` on ``model`` (``"averaged"`` or ``"switching"``)."""
    t0 = time.perf_counter()
    try:
        res = simulate(build_model(as_model(sc, model)), scenario_text=text)
    except SimulationError as exc:
        return ModelRun(model, None, str(exc), time.perf_counter() - t0)
    return ModelRun(model, res, "", time.perf_counter() - t0, check_run(res).diverging)


def _group_rows(avg: Results, sw: Results) -> tuple[SignalRow, ...]:
    model = avg.model
    lay, pu, topo = model.plant.layout, model.plant.pu, model.plant.topology
    names = {"dg": topo.dg_ids, "bus": topo.bus_ids, "line": topo.line_ids}
    assert sw.switching is not None
    wave = sw.switching.waveforms[0] if sw.switching.waveforms else None
    rows = []
    for signal, d, q, kind, unit in GROUPS:
        if d not in lay or not names[kind]:
            continue
        base = pu.v_base if unit == "V" else pu.i_base
        diff = np.hypot(avg.x[:, lay[d]] - sw.x[:, lay[d]], avg.x[:, lay[q]] - sw.x[:, lay[q]])
        k, j = np.unravel_index(int(np.argmax(diff)), diff.shape)
        fund_avg = fund_sw = thd = ripple = float("nan")
        if wave is not None and len(wave.time):
            inside = (avg.time >= wave.start) & (avg.time <= wave.end)
            magnitude = np.hypot(avg.x[inside][:, lay[d]], avg.x[inside][:, lay[q]])
            fund_avg = float(magnitude.mean(axis=0)[j] / base) if inside.any() else fund_avg
            _, amplitude = fundamental_fit(wave.time, wave.signals[signal][:, :, 0], pu.omega)
            fund_sw = float(amplitude[j] / base)
            thd = float(wave.thd[signal][j])
            ripple = float(wave.ripple[signal][j] / base)
        rows.append(SignalRow(signal, unit, float(diff[k, j] / base), names[kind][j],
                              float(avg.time[k]), fund_avg, fund_sw, thd, ripple))  # fmt: skip
    return tuple(rows)


def compare(sc: Scenario, text: str | None = None) -> Comparison:
    """Run ``sc`` on both models and compare them (the rows and metrics are empty when
    either run stopped)."""
    averaged = run_model(sc, "averaged", text)
    switching = run_model(sc, "switching", text)
    out = Comparison(as_model(sc, "switching"), averaged, switching)
    if averaged.results is None or switching.results is None:
        return out
    theirs = results_metrics(switching.results).headline()
    headline = {
        name: (value, theirs[name])
        for name, value in results_metrics(averaged.results).headline().items()
    }
    rows = _group_rows(averaged.results, switching.results)
    return Comparison(out.scenario, averaged, switching, rows, headline)


def summary(c: Comparison) -> dict[str, Any]:
    """The comparison as plain data (the JSON file of ``mgsim compare``)."""
    sw = c.scenario.simulation.switching
    runs = {
        r.model: {"seconds": r.seconds, "failure": r.failure, "diverging": r.diverging}
        for r in (c.averaged, c.switching)
    }
    return {
        "scenario": c.scenario.name,
        "carriers_per_sample": sw.carriers(c.scenario.simulation.T_s),
        "V_dc": sw.V_dc,
        "modulation": sw.modulation,
        "window": [sw.waveforms[0].start, sw.waveforms[0].end] if sw.waveforms else None,
        "runs": runs,
        "signals": [vars(r) for r in c.rows],
        "metrics": {k: {"averaged": a, "switching": s} for k, (a, s) in c.metrics.items()},
    }
