"""Metrics against closed-form signals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgsim.metrics import (
    Window,
    event_windows,
    overcurrent_times,
    overshoot,
    peak,
    settling_time,
    sharing_error,
    voltage_deviation,
    window_mask,
    window_slice,
)

DT = 1e-5
TIME = np.arange(0.0, 1.0 + DT / 2, DT)
WHOLE = Window("overall", 0.0, 1.0)


def test_event_windows_chain_events_to_the_end() -> None:
    windows = event_windows([0.5, 0.2, 0.5, 3.0], 2.5)
    assert [(w.start, w.end) for w in windows] == [(0.0, 2.5), (0.2, 0.5), (0.5, 2.5)]
    assert windows[2].label == "event 1 @ 0.5 s"


def test_settling_time_of_a_first_order_step_is_tau_ln_50() -> None:
    tau = 0.05
    y = (1.0 - np.exp(-TIME / tau))[:, None]
    assert settling_time(TIME, y, WHOLE)[0] == pytest.approx(tau * math.log(50.0), abs=2 * DT)
    # and with a 5 % band
    assert settling_time(TIME, y, WHOLE, band=0.05)[0] == pytest.approx(
        tau * math.log(20.0), abs=2 * DT
    )


def test_overshoot_of_a_second_order_step_matches_the_damping_formula() -> None:
    zeta, wn = 0.3, 60.0
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * TIME) * (
        np.cos(wd * TIME) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * TIME)
    )
    expected = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert overshoot(TIME, y[:, None], WHOLE)[0] == pytest.approx(expected, rel=1e-6)
    # a falling step overshoots downwards by the same fraction
    assert overshoot(TIME, (2 - y)[:, None], WHOLE)[0] == pytest.approx(expected, rel=1e-6)


def test_monotone_and_flat_signals_have_no_overshoot_and_settle_at_once() -> None:
    y = np.column_stack([1 - np.exp(-TIME / 0.1), np.full_like(TIME, 0.7)])
    np.testing.assert_array_equal(overshoot(TIME, y, WHOLE), [0.0, 0.0])
    assert settling_time(TIME, y, WHOLE)[1] == 0.0


def test_a_signal_still_oscillating_at_the_end_has_not_settled() -> None:
    y = 5.0 + np.sin(2 * np.pi * 3 * TIME)[:, None]
    assert math.isnan(settling_time(TIME, y, WHOLE)[0])
    # the same oscillation decaying fast settles well inside the window
    y = 5.0 + (np.exp(-TIME / 0.02) * np.sin(2 * np.pi * 3 * TIME))[:, None]
    assert 0.0 < settling_time(TIME, y, WHOLE)[0] < 0.2


def test_peak_of_a_damped_sine_in_a_window() -> None:
    y = np.exp(-TIME) * np.sin(2 * np.pi * 5 * TIME)
    values, times = peak(TIME, y[:, None], Window("w", 0.3, 1.0))
    # local maxima of e^-t sin(wt): tan(w t) = w; the first one after 0.3 s
    w = 2 * np.pi * 5
    t_star = (math.atan(w) + 2 * math.pi * 2) / w  # k = 2 is the first beyond 0.3 s
    assert times[0] == pytest.approx(t_star, abs=DT)
    assert values[0] == pytest.approx(math.exp(-t_star) * math.sin(w * t_star), rel=1e-8)


def test_voltage_deviation_separates_magnitude_and_vector() -> None:
    v = np.array([[[1.0, 0.0]], [[0.0, 1.0]]])  # (time, bus, 2)
    ref = np.array([[[1.0, 0.0]], [[1.0, 0.0]]])
    mag, vec = voltage_deviation(v, ref)
    np.testing.assert_allclose(mag[:, 0], [0.0, 0.0])
    np.testing.assert_allclose(vec[:, 0], [0.0, math.sqrt(2.0)])


def test_overcurrent_time_of_a_ramp_is_pickup_over_slope() -> None:
    i_mag = np.column_stack([2.0 * TIME, 0.1 * TIME])
    times = overcurrent_times(TIME, i_mag, pickup=0.8)
    assert times[0] == pytest.approx(0.4, abs=DT)
    assert math.isnan(times[1])


def test_sharing_error_at_the_end_of_the_window() -> None:
    p = np.column_stack([np.linspace(0, 1, TIME.size), np.full(TIME.size, 0.5)])
    p_ref = np.full_like(p, 0.5)
    err = sharing_error(TIME, p, p_ref, Window("w", 0.0, 0.5))
    assert err[0] == pytest.approx(0.0, abs=2 * DT) and err[1] == 0.0


@settings(deadline=None, max_examples=200)
@given(
    st.lists(st.integers(0, 60), min_size=1, max_size=40, unique=True),
    st.integers(-5, 65),
    st.integers(-5, 65),
)
def test_window_slice_selects_the_window_mask(ks: list[int], a: int, b: int) -> None:
    """The slice the metrics read is exactly the samples of ``[start, end]``."""
    t = np.sort(np.array(ks, dtype=float)) * 0.1
    w = Window("w", min(a, b) * 0.1, max(a, b) * 0.1)
    picked = np.arange(len(t))[window_slice(t, w)]
    assert np.array_equal(picked, np.flatnonzero(window_mask(t, w)))
