"""Relays: IEC 60255-151 curves against their closed form, the sampled scan against a plain
loop over the samples and against the continuous-time integral, chunking, the scenario rules,
and the trip log of a run (printed and in the results file)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq
from typer.testing import CliRunner

from mgsim.api import build_model, simulate
from mgsim.cli import app
from mgsim.protection import ProtectionScan
from mgsim.protection.curves import inverse_time
from mgsim.protection.elements import Element
from mgsim.results import results_metrics
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.scenario.scenario import Scenario
from mgsim.schedule.truncate import with_horizon

ROOT = Path(__file__).resolve().parent.parent
THREE_DG = ROOT / "scenarios" / "three_dg.yaml"
T_S = 1e-4

# IEC 60255-151 Table 1 (k, alpha), written out here, not read from the code
IEC = {
    "standard_inverse": (0.14, 0.02),
    "very_inverse": (13.5, 1.0),
    "extremely_inverse": (80.0, 2.0),
    "long_time_inverse": (120.0, 1.0),
}


def _scan(*elements: Element, T_s: float = T_S) -> ProtectionScan:
    return ProtectionScan(tuple(elements), T_s, np.zeros(0, dtype=np.intp))


def _feed(scan: ProtectionScan, current: np.ndarray, chunks: list[int] | None = None) -> None:
    """One line's current magnitudes [pu], in the given chunk lengths."""
    rows = current[:, None]
    edges = np.cumsum([0, *(chunks or [len(rows)])])
    for a, b in itertools.pairwise(edges):
        scan.advance(rows[a:b], np.zeros((b - a, 0, 2)))


def _element(curve: str = "standard_inverse", pickup: float = 1.0, **kw: float) -> Element:
    inverse = curve != "definite_time"
    return Element("OC-L1", "line L1", curve, 0, True, pickup, curve=curve if inverse else "", **kw)


@pytest.mark.parametrize("curve", sorted(IEC))
def test_curves_match_the_standard_closed_form(curve: str) -> None:
    k, alpha = IEC[curve]
    for m in (1.05, 1.5, 2.0, 5.0, 10.0, 20.0):
        expected = 0.3 * k / (m**alpha - 1.0)
        assert inverse_time(curve, np.array(m), 0.3) == pytest.approx(expected, rel=1e-14)
    assert inverse_time(curve, np.array([1.0, 0.5]), 0.3).tolist() == [math.inf, math.inf]
    # the usual table value: standard inverse at 10 x pickup, TMS 1: 2.97 s
    assert inverse_time("standard_inverse", np.array(10.0), 1.0) == pytest.approx(2.9706, 1e-4)


@pytest.mark.parametrize("curve", sorted(IEC))
@pytest.mark.parametrize("multiple", [1.3, 2.0, 4.0, 12.0])
def test_a_constant_current_trips_within_one_sample_of_the_curve(
    curve: str, multiple: float
) -> None:
    t0, tms = 0.0123, 0.05
    k, alpha = IEC[curve]
    t_op = tms * k / (multiple**alpha - 1.0)
    samples = int((t0 + t_op) / T_S) + 20
    time = np.arange(samples) * T_S
    current = np.where(time >= t0, multiple * 0.8, 0.3)
    scan = _scan(_element(curve, 0.8, tms=tms))
    _feed(scan, current)
    (trip,) = scan.trips()
    first = time[np.argmax(time >= t0)]
    assert first + t_op - 1e-9 <= trip.time < first + t_op + T_S + 1e-9
    assert trip.pickup_time == pytest.approx(first)
    assert trip.value == pytest.approx(multiple * 0.8)


def test_definite_time_and_instantaneous_elements() -> None:
    time = np.arange(5000) * T_S
    current = np.where(time >= 0.1, 3.0, 0.5)
    definite = _scan(_element("definite_time", 1.0, delay=0.2))
    _feed(definite, current)
    assert definite.trips()[0].time == pytest.approx(0.3, abs=T_S)
    high = _scan(
        _element("standard_inverse", 1.0, tms=0.1),
        Element("OC-L1", "line L1", "instantaneous", 0, True, 2.5, delay=0.0),
    )
    _feed(high, current)
    (trip,) = high.trips()  # one relay: its first element
    assert trip.element == "instantaneous"
    assert trip.time == pytest.approx(time[np.argmax(current > 2.5)])


def _loop_reference(elements: list[Element], values: np.ndarray, T_s: float) -> list[int]:
    """The definition, sample by sample: integrate T_s / t_op while beyond, reset inside,
    operate at the first sample whose integral so far reaches 1 (or at once)."""
    out = []
    for j, e in enumerate(elements):
        acc, hit = 0.0, -1
        for k, v in enumerate(values[:, j]):
            if acc >= 1.0 - 1e-9:  # reached, to the round-off of the sum
                hit = k
                break
            beyond = v > e.threshold if e.over else v < e.threshold
            if not beyond:
                acc = 0.0
                continue
            if e.curve:
                t_op = e.tms * IEC[e.curve][0] / ((v / e.threshold) ** IEC[e.curve][1] - 1.0)
            else:
                t_op = e.delay
            if t_op == 0.0:
                hit = k
                break
            acc += T_s / t_op
        out.append(hit)
    return out


def test_the_scan_is_the_sample_loop_whatever_the_chunks() -> None:
    rng = np.random.default_rng(7)
    n = 6000
    t = np.arange(n) * T_S
    # bursts above and below pickup, to exercise pickups, resets and trips
    values = np.column_stack(
        [
            1.0 + 0.9 * np.sin(2 * np.pi * 3.0 * t + p) + 0.05 * rng.standard_normal(n)
            for p in (0.0, 1.0, 2.0, 3.0)
        ]
    )
    elements = [
        Element("A", "line A", "si", 0, True, 1.2, curve="standard_inverse", tms=0.002),
        Element("B", "line B", "ei", 1, True, 1.1, curve="extremely_inverse", tms=0.001),
        Element("C", "line C", "dt", 2, True, 1.5, delay=0.02),
        Element("D", "DG D", "under", 3, False, 0.3, delay=0.015),
    ]
    expected = _loop_reference(elements, values, T_S)
    assert all(k > 0 for k in expected), f"every element should operate: {expected}"
    lines = values[:, :3]
    volts = np.stack([values[:, 3], np.zeros(n)], axis=-1)[:, None, :]  # |v| of DG D's bus
    for chunks in ([n], [1] * 50 + [n - 50], [997, 1, 2, 2000, n - 3000]):
        scan = ProtectionScan(tuple(elements), T_S, np.array([0], dtype=np.intp))
        edges = np.cumsum([0, *chunks])
        for a, b in itertools.pairwise(edges):
            scan.advance(lines[a:b], volts[a:b])
        assert scan.operated.tolist() == expected


def test_a_varying_current_trips_where_the_continuous_integral_reaches_one() -> None:
    """A current rising linearly through pickup: the time at which the integral of
    1 / t_op(I(t)) reaches 1 (quad, brentq) against the sampled relay."""
    pickup, tms, t0, rate = 1.0, 0.1, 0.05, 8.0  # I = pickup at t0, rising 8 pu/s

    def current(t: float) -> float:
        return 0.5 + rate * (t - t0 + 0.5 / rate)

    def speed(t: float) -> float:  # 1 / t_op(I(t)), very inverse: (M - 1) / (13.5 TMS)
        return (current(t) / pickup - 1.0) / (tms * 13.5)

    def progress(t_end: float) -> float:
        return float(quad(speed, t0, t_end)[0])

    expected = brentq(lambda t: progress(t) - 1.0, t0 + 1e-6, 2.0, xtol=1e-12)
    time = np.arange(int(1.0 / T_S)) * T_S
    scan = _scan(_element("very_inverse", pickup, tms=tms))
    _feed(scan, 0.5 + rate * (time - t0 + 0.5 / rate))
    (trip,) = scan.trips()
    # held samples lag the ramp by half a sample on average: within two samples
    assert abs(trip.time - expected) <= 2 * T_S


def test_a_short_surge_resets_and_does_not_trip() -> None:
    t_op = float(inverse_time("standard_inverse", np.array(2.0), 0.1))
    time = np.arange(int(3 * t_op / T_S)) * T_S
    # two surges of 0.6 t_op each, separated by a dip: the integral resets in between
    surge = ((time > 0.1) & (time < 0.1 + 0.6 * t_op)) | (
        (time > 0.2 + 0.6 * t_op) & (time < 0.2 + 1.2 * t_op)
    )
    scan = _scan(_element("standard_inverse", 1.0, tms=0.1))
    _feed(scan, np.where(surge, 2.0, 0.5))
    assert scan.trips() == ()


def _three_dg(relays: str, horizon: float = 0.7) -> Scenario:
    sc = load_scenario(THREE_DG, overrides=(parse_override(f"protection.relays={relays}"),))
    return with_horizon(sc, horizon)


def test_a_run_reports_the_instantaneous_trip_at_the_first_sample_above() -> None:
    # a slow time-delayed element (TMS 10: tens of seconds), so the high-set one acts first
    relays = (
        "[{kind: overcurrent, line: all, pickup: 0.3, time_multiplier: 10, instantaneous: 0.5}]"
    )
    sc = _three_dg(relays)
    res = simulate(build_model(sc))
    trips = results_metrics(res).trips
    s = res.metric_series()
    lines = res.model.plant.topology.line_ids
    expected = {
        f"OC-{line}": s.time[np.argmax(s.line_i_mag[:, j] > 0.5)]
        for j, line in enumerate(lines)
        if (s.line_i_mag[:, j] > 0.5).any()
    }
    got = {t.relay: t.time for t in trips if t.element == "instantaneous"}
    assert got and got == pytest.approx(expected)


def test_bad_relays_are_located() -> None:
    from mgsim.scenario.errors import InputError

    with pytest.raises(InputError, match=r"protection\.relays\[0\]\.line.*unknown line 'L99'"):
        _three_dg("[{kind: overcurrent, line: L99, pickup: 1.0}]")
    with pytest.raises(InputError, match=r"instantaneous.*must be above"):
        _three_dg("[{kind: overcurrent, line: L12, pickup: 1.0, instantaneous: 0.5}]")
    with pytest.raises(InputError, match=r"already has a overcurrent relay"):
        _three_dg(
            "[{kind: overcurrent, line: all, pickup: 1}, {kind: overcurrent, line: L12, pickup: 2}]"
        )
    with pytest.raises(InputError, match=r"unknown DG 'DG9'"):
        _three_dg("[{kind: voltage_ride_through, dg: DG9}]")


def test_mgsim_run_prints_and_stores_the_trip_log(tmp_path: Path) -> None:
    relays = (
        "protection.relays=[{kind: overcurrent, line: all, pickup: 0.3, instantaneous: 0.5}, "
        "{kind: voltage_ride_through, dg: DG1, bands: [{side: under, threshold: 0.95, "
        "duration: 0.005}]}]"
    )
    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.7", "--no-plots"]
    out = CliRunner().invoke(app, [*args, "--set", relays])
    assert out.exit_code == 0, out.output
    assert "would operate" in out.output and "RT-DG1" in out.output, out.output
    with h5py.File(tmp_path / "three_dg.h5") as f:
        g = f["protection"]
        relays_in_file = [r.decode() for r in g["relay"][()]]
        assert g.attrs["relays"] == 2
        assert "RT-DG1" in relays_in_file
        assert np.all(np.diff(g["time"][()]) >= 0)
        assert g["time"].attrs["units"] == "s"


def test_the_margin_is_the_share_of_the_operate_time_a_surge_lasted() -> None:
    multiple, tms = 1.6, 0.1
    t_op = float(inverse_time("very_inverse", np.array(multiple), tms))
    time = np.arange(int(t_op / T_S)) * T_S
    lasting = 0.4 * t_op
    current = np.where((time >= 0.01) & (time < 0.01 + lasting), multiple, 0.2)
    scan = _scan(_element("very_inverse", 1.0, tms=tms))
    _feed(scan, current)
    assert scan.trips() == ()
    (margin,) = scan.margins()
    assert margin.progress == pytest.approx(lasting / t_op, abs=T_S / t_op)
    assert margin.extreme == multiple and margin.threshold == 1.0


def test_the_reports_claim_a_high_set_below_the_surge_operates_and_above_does_not() -> None:
    """docs/reproduction.md section 9 says an instantaneous element set below the load
    step's peak line current would operate on it: check both sides of the peak."""
    from mgsim.analysis.relays import relay_checks

    check = relay_checks(0.7)[0]  # the proposed controller on three_dg
    for factor, operates in ((0.99, True), (1.01, False)):
        high = factor * check.peak_line
        relays = f"[{{kind: overcurrent, line: all, pickup: 1.25, instantaneous: {high!r}}}]"
        trips = results_metrics(simulate(build_model(_three_dg(relays)))).trips
        hit = [t for t in trips if t.element == "instantaneous"]
        assert bool(hit) is operates, (factor, trips)
        if operates:
            assert hit[0].relay == f"OC-{check.peak_line_id}"


def _acting(horizon: float, tms: float = 0.005, breaker: float = 0.05) -> Scenario:
    sets = (
        "protection.act=true",
        f"protection.breaker_time={breaker}",
        f"protection.relays=[{{kind: overcurrent, line: all, pickup: 0.025, "
        f"time_multiplier: {tms}}}]",
    )
    path = ROOT / "scenarios" / "three_dg_pi.yaml"
    return with_horizon(load_scenario(path, overrides=tuple(map(parse_override, sets))), horizon)


def test_an_acting_relay_opens_its_line_a_breaker_time_after_it_operates() -> None:
    from mgsim.acting import acted_scenario, relay_trips

    sc = _acting(1.0)
    first = relay_trips(sc)  # the relays of the run as written
    acted, actions = acted_scenario(sc)
    opened = [a for a in actions if a.opens is not None]
    assert opened and opened[0].relay == first[0].relay
    assert opened[0].operated == first[0].time  # the replay is the same run up to the trip
    assert opened[0].opens == pytest.approx(first[0].time + 0.05)
    trips = sorted((e.line, e.time) for e in acted.events if e.kind == "line_trip")
    done = sorted((a.device.removeprefix("line "), a.opens) for a in opened)
    assert trips == done  # every acting relay's trip is in the run, and nothing else
    line = opened[0].device.removeprefix("line ")
    res = simulate(build_model(acted))
    j = res.model.plant.topology.line_ids.index(line)
    assert opened[0].opens is not None
    after = res.time > opened[0].opens + 1e-3
    assert np.abs(res.line_i_dq[after, j]).max() < 1e-12 * res.model.plant.pu.i_base


def test_a_breaker_that_would_open_after_the_horizon_is_reported() -> None:
    from mgsim.acting import acted_scenario

    sc = _acting(0.36, breaker=0.05)  # OC-L12 operates near 0.335 s
    acted, actions = acted_scenario(sc)
    assert actions and actions[0].opens is None and "after the horizon" in actions[0].note
    assert acted == sc


def test_relays_that_do_not_act_leave_the_scenario_alone() -> None:
    from mgsim.acting import acted_scenario

    sc = _three_dg("[{kind: overcurrent, line: all, pickup: 0.025, time_multiplier: 0.005}]")
    assert acted_scenario(sc) == (sc, ())


def test_an_acting_ride_through_relay_trips_its_dg() -> None:
    from mgsim.acting import acted_scenario, relay_trips

    sets = (
        "protection.act=true",
        "protection.relays=[{kind: voltage_ride_through, dg: all}]",
        "events=[{kind: bus_fault, time: 0.1, clear: 0.5, bus: B2, R: 0.5, X: 0.5}]",
    )
    path = ROOT / "scenarios" / "three_dg_pi.yaml"
    sc = with_horizon(load_scenario(path, overrides=tuple(map(parse_override, sets))), 0.8)
    acted, actions = acted_scenario(sc)
    (act,) = [a for a in actions if a.opens is not None]
    # UV2 (0.45 pu for 0.16 s) at DG2's faulted bus: 0.16 s after the dip, within a sample
    (first,) = [t for t in relay_trips(sc) if t.relay == "RT-DG2"]
    assert act.relay == "RT-DG2" and first.element.startswith("under 0.45")
    assert first.pickup_time + 0.16 <= act.operated + 1e-9 < first.pickup_time + 0.16 + 1e-4
    trips = [e for e in acted.events if e.kind == "dg_trip"]
    assert [e.dg for e in trips] == ["DG2"]
    assert trips[0].time == pytest.approx(act.operated + 0.05)
    res = simulate(build_model(acted))
    t = res.time
    assert np.abs(res.dg_i_a_dq[t > act.operated + 0.051, 1]).max() == 0.0
