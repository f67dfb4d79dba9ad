"""Metrics at full resolution and the continuous-time peaks between samples.

References: solve_ivp Radau (rtol 1e-11) inside every sample interval of a window, with the
inverter voltage held, on the plant written per component (tests/test_engine_support.py);
a closed-form parabola for the refinement.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from support import radau_interval_max

from mgsim.assembly import build_model
from mgsim.engine.intersample import SUBDIVISIONS, _refined_max
from mgsim.engine.run import simulate
from mgsim.results import Results, results_metrics
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.schedule.truncate import with_horizon

Array = NDArray[np.float64]
ROOT = Path(__file__).resolve().parent.parent


def _run(name: str, t_end: float, *sets: str) -> Results:
    sc = load_scenario(ROOT / "scenarios" / name, overrides=tuple(parse_override(s) for s in sets))
    return simulate(build_model(with_horizon(sc, t_end)))


def _radau_interval_max(res: Results, k: int) -> tuple[Array, Array]:
    """Largest |i_l| per line and |v - v*| per bus inside interval k, from Radau on the plant
    with the sampled inverter voltage held (support.radau_interval_max)."""
    best = radau_interval_max(res, k, lambda u, t: u)
    m = res.model.plant.m
    return best[:m], best[m:]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "sets"),
    [("three_dg_pi.yaml", ()), ("three_dg_variant.yaml", ())],
)
@pytest.mark.slow
def test_continuous_peak_against_radau_in_every_interval(name: str, sets: tuple[str, ...]) -> None:
    """The event window's peak between samples equals the largest Radau value over all its
    intervals (every one evaluated, not only the engine's candidates)."""
    res = _run(name, 0.503, "simulation.output_stride=1", *sets)
    report = results_metrics(res)
    assert report.line_peak_continuous is not None
    assert report.v_dev_vec_continuous is not None
    k_event = res.model.schedule.sample(0.5)
    line, vec = [], []
    for k in range(k_event, res.model.n_samples):
        a, b = _radau_interval_max(res, k)
        line.append(a)
        vec.append(b)
    ref_line, ref_vec = np.max(line, axis=0), np.max(vec, axis=0)
    assert np.allclose(report.line_peak_continuous[1], ref_line, rtol=1e-9, atol=1e-12)
    assert np.allclose(report.v_dev_vec_continuous[1], ref_vec, rtol=1e-9, atol=1e-12)
    # between samples is never below at the samples
    assert np.all(report.line_peak_continuous >= report.line_peak - 1e-15)
    assert np.all(report.v_dev_vec_continuous >= report.v_dev_vec - 1e-15)


def test_metrics_do_not_depend_on_the_output_stride() -> None:
    fine = results_metrics(_run("three_dg_pi.yaml", 0.6, "simulation.output_stride=1"))
    coarse = results_metrics(_run("three_dg_pi.yaml", 0.6, "simulation.output_stride=37"))
    for name in ("line_peak", "line_peak_time", "v_dev_vec", "v_dev_mag", "line_settling"):
        assert np.array_equal(getattr(fine, name), getattr(coarse, name), equal_nan=True), name
    assert fine.line_peak_continuous is not None and coarse.line_peak_continuous is not None
    assert np.array_equal(fine.line_peak_continuous, coarse.line_peak_continuous)


def test_stored_samples_alone_miss_the_fast_peak() -> None:
    """What the stored samples (stride 10) would report is below the full-resolution peak
    when the peak falls between them: the reason metrics read every sample."""
    res = _run("three_dg_pi.yaml", 0.6, "simulation.output_stride=10")
    full = results_metrics(res).headline()["peak_voltage_deviation_pu"]
    dev = res.bus_v_dq - res.bus_v_ref_dq
    stored_only = float(np.hypot(dev[..., 0], dev[..., 1])[res.time >= 0.5].max())
    assert full >= stored_only
    assert full > stored_only * (1 + 1e-6)


def test_parabolic_refinement_is_exact_for_a_parabola() -> None:
    tau = np.linspace(0.0, 1.0, SUBDIVISIONS + 1)
    peak_at = np.array([0.3141, 0.72, 0.0])
    f = 2.0 - 5.0 * (tau[:, None] - peak_at[None, :]) ** 2
    out = _refined_max(f)
    assert np.allclose(out[:2], 2.0, rtol=0, atol=1e-14)
    assert out[2] == pytest.approx(2.0)  # at the edge: the grid value


def test_peaks_between_samples_can_be_switched_off() -> None:
    res = _run("three_dg_pi.yaml", 0.52, "metrics.between_samples=false")
    report = results_metrics(res)
    assert report.line_peak_continuous is None
    assert np.isnan(report.headline()["peak_line_current_continuous_pu"])
    assert report.continuous_method.startswith("not computed")
    on = results_metrics(_run("three_dg_pi.yaml", 0.52))
    assert np.array_equal(on.line_peak, report.line_peak)  # at-sample metrics unchanged
