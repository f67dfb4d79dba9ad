"""The SRF-PLL (mgsim/physics/pll.py) and the bus frequencies of a run.

References written here: a constant voltage reads f_n (to round-off); a frequency step is tracked
without steady error (type 2) along the continuous closed form of (K_p s + K_i) / (s^2 +
K_p s + K_i) (the loop is sampled at 10 kHz, about 80 times its natural frequency); after a
phase jump the frequency deviation integrates to the jump; a run's nadir, peak and RoCoF do
not depend on the stored stride.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy import signal

from mgsim.api import Provenance, build_model, results_metrics, simulate, write_results
from mgsim.physics.pll import Pll, bus_frequency, pll_gains
from mgsim.scenario.loader import load_scenario, parse_override

ROOT = Path(__file__).resolve().parent.parent
T_S, F_N = 1e-4, 60.0


def _rotating(dw: float, phase: float, samples: int, amplitude: float = 1.0) -> np.ndarray:
    t = np.arange(samples) * T_S
    angle = phase + dw * t
    out: np.ndarray = amplitude * np.stack([np.cos(angle), np.sin(angle)], axis=-1)[:, None, :]
    return out


def test_a_constant_voltage_reads_the_nominal_frequency() -> None:
    f = bus_frequency(_rotating(0.0, 0.4, 2000, 311.0), T_S, F_N, 20.0, 0.707)
    assert np.max(np.abs(f - F_N)) < 1e-12  # locked from the first sample: round-off only


def test_a_frequency_step_follows_the_second_order_closed_form() -> None:
    dw = 2 * np.pi * 0.5  # the voltage turns 0.5 Hz faster than the frame
    K_p, K_i = pll_gains(20.0, 0.707)
    f = bus_frequency(_rotating(dw, 0.2, 4000), T_S, F_N, 20.0, 0.707)[:, 0]
    t = np.arange(4000) * T_S
    _, expected = signal.step(([K_p, K_i], [1.0, K_p, K_i]), T=t)
    assert np.max(np.abs((f - F_N) - 0.5 * expected)) < 0.02 * 0.5  # sampled vs continuous
    assert abs(f[-1] - F_N - 0.5) < 1e-9  # type 2: no steady error


def test_after_a_phase_jump_the_frequency_deviation_integrates_to_the_jump() -> None:
    v = np.concatenate([_rotating(0.0, 0.1, 500), _rotating(0.0, 0.1 + 0.3, 5000)])
    pll = Pll(*pll_gains(20.0, 0.707), T_S, F_N)
    f = pll.advance(v)[:, 0]
    moved = np.sum(2 * np.pi * (f - F_N)) * T_S
    assert moved == pytest.approx(0.3, abs=1e-9)
    assert abs(f[-1] - F_N) < 1e-9


def test_chunks_do_not_change_the_pll() -> None:
    v = _rotating(3.0, 0.0, 1000)
    whole = bus_frequency(v, T_S, F_N, 20.0, 0.707)
    pll = Pll(*pll_gains(20.0, 0.707), T_S, F_N)
    parts = np.concatenate([pll.advance(v[a : a + 137]) for a in range(0, 1000, 137)])
    np.testing.assert_array_equal(parts, whole)


def test_the_run_frequency_extremes_do_not_depend_on_the_stride(tmp_path: Path) -> None:
    attrs = []
    for stride in (1, 25):
        sets = ("simulation.horizon=0.8", f"simulation.output_stride={stride}")
        sc = load_scenario(
            ROOT / "scenarios" / "three_dg.yaml", overrides=tuple(map(parse_override, sets))
        )
        res = simulate(build_model(sc))
        path = write_results(res, results_metrics(res), tmp_path / str(stride), Provenance("t"))
        with h5py.File(path, "r") as f:
            attrs.append({k: v for k, v in f.attrs.items() if k.startswith("frequency_")})
            assert f["bus/f"].shape == (len(res.sample), 3)
            assert f["bus/f"].attrs["units"] in (b"Hz", "Hz")
    assert attrs[0].keys() == attrs[1].keys()
    for key, value in attrs[0].items():
        assert np.array_equal(np.asarray(value), np.asarray(attrs[1][key])), key
    assert attrs[0]["frequency_nadir_value"] < F_N < attrs[0]["frequency_peak_value"]
    assert 0.4 < attrs[0]["frequency_nadir_time"] < 0.7  # around the load step at 0.5 s


def test_a_frequency_ride_through_band_trips_on_the_pll_frequency(tmp_path: Path) -> None:
    from mgsim.acting import acted_scenario, relay_trips

    band = "[{side: over, threshold: 60.1, duration: 0.002}]"
    sets = (
        "simulation.horizon=0.8",
        "simulation.output_stride=1",
        f"protection.relays=[{{kind: frequency_ride_through, dg: DG1, bands: {band}}}]",
    )
    sc = load_scenario(
        ROOT / "scenarios" / "three_dg.yaml", overrides=tuple(map(parse_override, sets))
    )
    (trip,) = relay_trips(sc)
    res = simulate(build_model(sc))
    path = write_results(res, results_metrics(res), tmp_path, Provenance("t"))
    with h5py.File(path, "r") as f:
        hz = f["bus/f"][:, 0]
        t = f["time"][()]
    first = t[np.argmax(hz > 60.1)]
    assert trip.relay == "FRT-DG1" and trip.pickup_time == pytest.approx(first, abs=1e-9)
    assert 0.002 - 1e-9 <= trip.time - trip.pickup_time < 0.002 + T_S
    assert trip.value == pytest.approx(hz[round(trip.time / T_S)], abs=1e-9)
    acting = sc.model_copy(update={"protection": sc.protection.model_copy(update={"act": True})})
    acted, actions = acted_scenario(acting)
    assert [e.dg for e in acted.events if e.kind == "dg_trip"] == ["DG1"]
    assert actions[0].opens == pytest.approx(trip.time + 0.05)


def test_the_rocof_is_the_slope_of_a_frequency_ramp() -> None:
    from mgsim.frequency import window_frequencies
    from mgsim.metrics import event_windows

    t = np.arange(5000, dtype=np.float64) * T_S
    f = np.column_stack([F_N + 0.3 * t, F_N - 0.8 * np.maximum(t - 0.2, 0.0)])
    [whole] = window_frequencies(f, t, event_windows([], float(t[-1])), round(0.1 / T_S), T_S, 0.02)
    nadir, peak, rocof = whole.nadir, whole.peak, whole.rocof
    assert rocof[0] == pytest.approx(0.8, rel=1e-9) and rocof[1] == 1  # the steeper bus
    assert nadir[0] == pytest.approx(F_N - 0.8 * (t[-1] - 0.2)) and nadir[1:] == (1, t[-1])
    assert peak[0] == pytest.approx(F_N + 0.3 * t[-1]) and peak[1:] == (0, t[-1])


def test_window_frequencies_of_a_decaying_excursion() -> None:
    """An excursion ``f = 60 + a exp(-(t - t_0) / tau)`` from an event at ``t_0``: the
    window's peak is ``60 + a`` at ``t_0``, its settling time (band ``b`` around the
    window's final frequency ``f_end``) ``tau ln(a / (b + f_end - 60))`` within one sample,
    its RoCoF the largest ``|f(t) - f(t - w)| / w`` of the samples, and the window before the
    event neither moves nor settles."""
    from mgsim.frequency import window_frequencies
    from mgsim.metrics import event_windows

    a, tau, t0, band = 0.3, 0.05, 0.5, 0.01
    time = np.arange(20001, dtype=np.float64) * T_S
    f = np.where(time >= t0, F_N + a * np.exp(-(time - t0) / tau), F_N)[:, None]
    windows = event_windows([t0], float(time[-1]))
    lag = 1000
    overall, event = window_frequencies(f, time, windows, lag, T_S, band)
    assert event.peak[0] == pytest.approx(F_N + a) and event.peak[1] == 0
    assert event.peak[2] == pytest.approx(t0)
    f_end = float(f[-1, 0])
    want = tau * np.log(a / (band + f_end - F_N))
    assert abs(event.settling - want) <= T_S
    rate = np.abs(f[lag:, 0] - f[:-lag, 0]) / (lag * T_S)
    assert event.rocof[0] == pytest.approx(float(rate.max()), rel=1e-12)
    assert overall.peak[0] == event.peak[0]
    before = window_frequencies(f[:5000], time[:5000], event_windows([], 0.4999), lag, T_S, band)
    assert before[0].settling == 0.0 and before[0].nadir[0] == before[0].peak[0] == F_N


def test_a_run_reports_each_event_windows_frequency(tmp_path: Path) -> None:
    """three_dg's load step: the file's per-window extremes are those of ``/bus/f`` (stored
    at every sample) over the window's samples, and ``mgsim run`` prints them."""
    sets = ("simulation.horizon=0.8", "simulation.output_stride=1")
    sc = load_scenario(
        ROOT / "scenarios" / "three_dg.yaml", overrides=tuple(map(parse_override, sets))
    )
    res = simulate(build_model(sc))
    path = write_results(res, results_metrics(res), tmp_path, Provenance("t"))
    with h5py.File(path, "r") as h5:
        f, t = h5["bus/f"][...], h5["time"][...]
        labels = [str(x) for x in h5.attrs["frequency_window_label"]]
        assert labels == ["overall", "event 0 @ 0.5 s"]
        starts = h5.attrs["frequency_window_start_s"]
        for k, start in enumerate(starts):
            part = f[t >= start - 0.5e-4]
            assert h5.attrs["frequency_window_nadir_value"][k] == part.min()
            assert h5.attrs["frequency_window_peak_value"][k] == part.max()
        assert h5.attrs["frequency_window_settling_s"][1] > 0
    from typer.testing import CliRunner

    from mgsim.cli import app

    out = CliRunner().invoke(
        app,
        [
            "run",
            str(ROOT / "scenarios" / "three_dg.yaml"),
            "-o",
            str(tmp_path / "cli"),
            "--no-plots",
            "--set",
            sets[0],
        ],
    )
    assert out.exit_code == 0, out.output
    assert (
        "  event 0 @ 0.5 s: nadir " in out.stdout and "settled within 0.02 Hz after" in out.stdout
    )
