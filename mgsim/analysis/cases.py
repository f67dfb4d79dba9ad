"""One reproduction case: a shipped scenario, field overrides and an optional analysis-local
ablation of the controller, run to plain numbers (:class:`Record`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mgsim.analysis.eigen import Spectrum, spectrum
from mgsim.analysis.variant import with_split_derivative
from mgsim.api import build_model, load_scenario, simulate
from mgsim.assembly import Model
from mgsim.bundled import scenarios_dir
from mgsim.engine.run import SimulationError
from mgsim.engine.steady import SteadyStateError
from mgsim.physics.power import magnitude
from mgsim.results import Results, results_metrics
from mgsim.scenario.loader import parse_override
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]

SCENARIOS = scenarios_dir()
"""The shipped scenarios folder (the repository's in a checkout, the wheel's when installed)."""

TWO_SAMPLE = "controller.di_ref_dt=two_sample_difference"
"""The override of the report's variant (section 7): a scenario option, not an ablation."""

VARIANTS = {
    "split": with_split_derivative,
}
"""Analysis-local ablations of the controller (see :mod:`mgsim.analysis.variant`); each needs
the scenario's ``di_ref_dt: backward_difference``, which the case adds."""


@dataclass(frozen=True)
class Case:
    """A scenario file, overrides (``PATH=VALUE``) and an optional ablation name
    (a key of :data:`VARIANTS`)."""

    label: str
    scenario: str
    overrides: tuple[str, ...] = ()
    variant: str | None = None

    def with_overrides(self, *extra: str, label: str | None = None) -> Case:
        """A copy with more overrides (applied after the existing ones)."""
        return Case(label or self.label, self.scenario, self.overrides + extra, self.variant)


@dataclass(frozen=True)
class Record:
    """Plain numbers of one case (pu of the scenario base unless stated).

    ``peak_line`` and ``peak_v_dev`` are Table III's quantities: the largest line-current
    magnitude and the largest ``|v - v*|`` in the first event's window. ``steady_line`` is
    the largest line current at the final operating point (the fixed point of the last
    segment), so ``peak_line - steady_line`` is the surge above where the currents go.
    ``peak_line_between`` and ``peak_v_dev_between`` are the same peaks of the exact solution
    between the control samples (continuous time; nan where not computed), at least the
    at-sample ones. ``error`` is set (and the numbers are nan) when the run failed numerically.
    """

    label: str
    overrides: tuple[str, ...]
    variant: str | None
    peak_line: float
    peak_v_dev: float
    initial_line: float
    steady_line: float
    sharing_error: float
    radius: float
    slowest: float
    stable: bool
    error: str | None = None
    extra: dict[str, float] = field(default_factory=dict)
    peak_line_between: float = float("nan")
    peak_v_dev_between: float = float("nan")


def load_case(case: Case) -> Scenario:
    """A case's scenario, with its overrides (and the reading its ablation starts from)."""
    ov = list(case.overrides)
    if case.variant is not None:
        ov.append("controller.di_ref_dt=backward_difference")
    return load_scenario(SCENARIOS / case.scenario, overrides=tuple(parse_override(o) for o in ov))


def build_case(case: Case, horizon: float | None = None) -> Model:
    """Load, override and assemble a case's model (``horizon`` [s] shortens the run)."""
    sc = load_case(case)
    if horizon is not None:
        sc = _shortened(sc, horizon)
    model = build_model(sc)
    if case.variant is not None:
        model = VARIANTS[case.variant](model)
    return model


def _shortened(sc: Scenario, horizon: float) -> Scenario:
    """The scenario cut at ``horizon`` [s]: events starting later dropped (a ramp still
    running keeps its schedule, of which the run sees the part before the horizon)."""
    events = tuple(e for e in sc.events if e.start_time < horizon)
    sim = sc.simulation.model_copy(update={"horizon": float(horizon)})
    return sc.model_copy(update={"simulation": sim, "events": events})


def steady_line_current(model: Model) -> float:
    """Largest line flow that any operating point of the first event's window asks for [pu].

    For every breakpoint in the window (from the first event to the next one, or to the end)
    the fixed point of the closed loop with that sample's loads and references; the largest
    line-current magnitude over them. ``peak_line`` above it is a surge.
    """
    from mgsim.engine.continuous import continuous_scaled_map
    from mgsim.engine.linear import scaled_map

    if model.loads.nonlinear or model.plant.gensets is not None or not model.plant.m:
        return float("nan")  # no linear map's fixed point to take
    sched = model.schedule
    starts = sorted(sched.sample(t) for t in sched.event_starts)
    k0 = starts[0] if starts else 0
    k1 = next((k for k in starts if k > k0), model.n_samples)
    ks = [k for k in model.breakpoints() if k0 <= k < k1] + [k1 - 1]
    cont = model.control == "continuous"
    lay = model.plant.layout
    best = 0.0
    for k in ks:
        ref = model.references(np.array([k]))[0]
        phi = (continuous_scaled_map if cont else scaled_map)(model, k, ref)
        N = phi.shape[0] - 1
        X = np.asarray(np.linalg.solve(np.eye(N) - phi[:N, :N], phi[:N, N]), dtype=np.float64)
        best = max(best, float(magnitude(X[lay["i_ld"]], X[lay["i_lq"]]).max()))
    return best


def peak_times(res: Results) -> dict[str, float]:
    """When the headline peaks happen, in the first event's window [s].

    Returns
    -------
    dict
        ``event_s``: the window's start; ``line_s`` and ``v_dev_s``: the sample of the
        largest line current and of the largest ``|v - v*|``; ``line_between_s`` and
        ``v_dev_between_s``: the start of the sample interval holding the largest value
        between samples (nan where none was computed or the largest value is at a sample).
        Empty without events.
    """
    from mgsim.metrics import voltage_deviation, window_mask

    windows = results_metrics(res).windows
    if len(windows) < 2:
        return {}
    w, s = windows[1], res.metric_series()
    mask = window_mask(s.time, w)
    t = s.time[mask]
    dev = voltage_deviation(s.bus_v_dq, s.bus_v_ref_dq)[1][mask].max(axis=1)
    line = s.line_i_mag[mask].max(axis=1)
    out = {
        "event_s": w.start,
        "line_s": float(t[np.argmax(line)]),
        "v_dev_s": float(t[np.argmax(dev)]),
    }
    for key, inside, at in (("line", "line_i_mag", line), ("v_dev", "v_dev_vec", dev)):
        out[f"{key}_between_s"] = float("nan")
        if s.peaks is None or not len(s.peaks.interval):
            continue
        k = s.peaks.interval
        t0, t1 = s.time[k], s.time[np.minimum(k + 1, len(s.time) - 1)]
        sel = np.flatnonzero((t0 >= w.start) & (t1 <= w.end))
        values = getattr(s.peaks, inside)[sel].max(axis=1)
        if sel.size and values.max() > at.max():
            out[f"{key}_between_s"] = float(t0[sel[np.argmax(values)]])
    return out


def run_case(case: Case, horizon: float | None = None) -> tuple[Record, Results | None]:
    """Simulate a case and reduce it to a :class:`Record` (and the results, if it ran)."""
    model = build_case(case, horizon)
    spec = spectrum(model, 0.0)
    nan = float("nan")
    common = dict(
        label=case.label,
        overrides=case.overrides,
        variant=case.variant,
        radius=spec.radius,
        slowest=spec.slowest,
        stable=spec.stable,
    )
    try:
        res = simulate(model)
    except (SimulationError, SteadyStateError) as exc:
        return Record(
            peak_line=nan,
            peak_v_dev=nan,
            initial_line=nan,
            steady_line=nan,
            sharing_error=nan,
            error=str(exc),
            **common,  # type: ignore[arg-type]
        ), None
    head = results_metrics(res).headline()
    s = res.summary()
    return Record(
        peak_line=head["peak_line_current_pu"],
        peak_v_dev=head["peak_voltage_deviation_pu"],
        initial_line=s["initial_line_current_pu"],
        steady_line=steady_line_current(model),
        sharing_error=head["max_sharing_error_pu"],
        peak_line_between=head["peak_line_current_continuous_pu"],
        peak_v_dev_between=head["peak_voltage_deviation_continuous_pu"],
        extra=peak_times(res) | genset_facts(res, spec),
        **common,  # type: ignore[arg-type]
    ), res


def genset_facts(res: Results, spec: Spectrum) -> dict[str, float]:
    """A run's genset numbers (none without a genset): its electromechanical mode (the mode
    led by its rotor angle or speed: ``swing_hz``, ``swing_zeta``), its rotor frequency's
    extremes [Hz] (``rotor_f_min``, ``rotor_f_max``) and the bus frequencies' nadir and
    peak [Hz] (``bus_f_min``, ``bus_f_max``)."""
    from mgsim.frequency import frequency_report
    from mgsim.results_genset import genset_signals

    if res.model.plant.gensets is None:
        return {}
    swing = next(
        (m for m in spec.modes if m.s.imag > 0
         and any(k in m.participation[0][0] for k in ("gen_delta", "gen_omega"))),
        None,
    )  # fmt: skip
    rotor = genset_signals(res)["f_rotor"]
    buses = frequency_report(res)
    return {
        "swing_hz": swing.frequency_hz if swing is not None else float("nan"),
        "swing_zeta": swing.damping if swing is not None else float("nan"),
        "rotor_f_min": float(rotor.min()),
        "rotor_f_max": float(rotor.max()),
        "bus_f_min": buses.nadir[0],
        "bus_f_max": buses.peak[0],
    }
