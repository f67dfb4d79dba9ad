"""DG trips, reconnections, leaves and joins: restarted Radau on the plant written out per
component with the tripped inverter left out, the secondary's redistribution and slack
against their closed forms, the law of a DG that left against a graph without its links,
and the rules."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from support import (
    PI,
    addresses,
    bundled,
    fake_secondary,
    plant_rhs,
    restarted_pi_error,
    scenario,
)

from mgsim.api import build_model, simulate
from mgsim.engine.linear import scaled_map
from mgsim.scenario.errors import InputError

Array = NDArray[np.float64]
TRIP = "[{kind: dg_trip, time: 3 ms, dg: DG2}, {kind: dg_reconnect, time: 6 ms, dg: DG2}]"


@pytest.mark.slow
def test_a_trip_and_reconnection_match_restarted_radau() -> None:
    sc = scenario(controller=PI, events=TRIP, horizon=0.009)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    at = addresses(sc)
    intact, tripped = plant_rhs(sc), plant_rhs(sc, out_dgs={1})

    def breaker(k: int, x: Array, zv: Array, zi: Array) -> None:
        if k == 30:  # the breaker interrupts DG2's filter current
            x[at["i_ad"][1]] = x[at["i_aq"][1]] = 0.0
        if k == 60:  # reconnected: DG2's integrators start afresh
            zv[[1, 4]] = zi[[1, 4]] = 0.0

    worst = restarted_pi_error(
        model,
        res,
        lambda k: np.array([0.51, 0.51, 0.6]),
        lambda k: tripped if 30 <= k < 60 else intact,
        breaker,
    )
    assert worst < 1e-7, worst
    assert np.abs(res.x[31:60, at["i_ad"][1]]).max() < 1e-12 * model.plant.scale[0]


def test_a_trip_moves_its_share_to_the_others_and_the_slack_if_needed() -> None:
    """DG3 (the slack, largest P_max) trips: K_u = total load / (P_max1 + P_max2), P*_3 = 0,
    and the power flow's slack angle is DG1's (the largest left)."""
    sc = bundled("three_dg_pi.yaml", "events=[{kind: dg_trip, time: 0.2, dg: DG3}]",
                 "simulation.horizon=0.4")  # fmt: skip
    upd = build_model(sc).updates[-1]
    load = 0.51 + 0.51 + 0.6
    k_u = load / (0.9 + 0.8)
    assert upd.K_u == pytest.approx([k_u] * 3, rel=1e-9)
    assert upd.P_ref == pytest.approx([k_u * 0.9, k_u * 0.8, 0.0], rel=1e-9)
    assert upd.delta[0] == 0.0 and upd.delta[2] != 0.0


def test_a_dg_that_leaves_takes_its_links_and_its_share_of_the_consensus() -> None:
    leave = "events=[{kind: dg_leave, time: 0.2, dg: DG1}]"
    left = build_model(bundled("three_dg.yaml", leave, "simulation.horizon=0.4"))
    # the same graph with DG1's links weighted zero: no consensus term to or from DG1
    edges = (
        "communication.edges=[{from: DG2, to: DG3}, {from: DG1, to: DG2, a_ij: 0}, "
        "{from: DG1, to: DG3, a_ij: 0}]"
    )
    without = build_model(bundled("three_dg.yaml", edges, "events=[]", "simulation.horizon=0.4"))
    k = 3000
    np.testing.assert_array_equal(left.at(k).law.D, without.law.D)
    upd = left.updates[-1]
    # DG2 and DG3 agree on their own loads and capacity; DG1 takes its load away with it
    both = (0.51 + 0.6) / (0.8 + 1.0)
    assert upd.K_u[1:] == pytest.approx([both, both], rel=1e-8)
    assert upd.P_ref[0] == 0.0
    ref = left.references(np.array([k]))[0]
    assert np.isfinite(scaled_map(left.at(k), k, ref)).all()


@pytest.mark.parametrize(
    ("events", "message"),
    [
        ("[{kind: dg_trip, time: 0.1, dg: DG9}]", r"unknown DG 'DG9'"),
        ("[{kind: dg_reconnect, time: 0.1, dg: DG1}]", r"is not out"),
        (
            "[{kind: dg_trip, time: 0.1, dg: DG1}, {kind: dg_trip, time: 0.2, dg: DG1}]",
            r"already out",
        ),
        (
            "[{kind: dg_trip, time: 0.1, dg: DG1}, {kind: dg_join, time: 0.2, dg: DG1}]",
            r"went out by dg_trip: use dg_reconnect",
        ),
        (
            "[{kind: dg_trip, time: 0.1, dg: DG1}, {kind: dg_trip, time: 0.1, dg: DG2}, "
            "{kind: dg_leave, time: 0.2, dg: DG3}]",
            r"island B1, B2, B3 has no DG in service",
        ),
        ("[{kind: dg_trip, time: 0.00001, dg: DG1}]", r"first sample"),
    ],
)
def test_impossible_dg_changes_are_located(events: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        bundled("three_dg_pi.yaml", f"events={events}")


def test_a_run_reports_the_trip_and_the_reconnection() -> None:
    events = (
        "events=[{kind: dg_trip, time: 0.2, dg: DG2}, {kind: dg_reconnect, time: 0.4, dg: DG2}]"
    )
    res = simulate(build_model(bundled("three_dg_pi.yaml", events, "simulation.horizon=0.6")))
    trip, back = res.discarded
    assert "DG DG2 tripped" in trip.what and trip.energy > 0
    # the filter inductor's 3/4 L_f |i_a|^2 at the trip sample, the energy the breaker discards
    (row,) = np.flatnonzero(res.sample == 2000)
    at = addresses(res.model.scenario)
    i2 = res.x[row, at["i_ad"][1]] ** 2 + res.x[row, at["i_aq"][1]] ** 2
    L_f = res.model.scenario.dgs[1].filter.L
    assert trip.energy == pytest.approx(0.75 * L_f * i2, rel=1e-12)
    assert "re-initialized" in back.what and back.energy == 0.0
    t = res.time
    assert np.abs(res.dg_i_a_dq[(t > 0.201) & (t < 0.399), 1]).max() == 0.0
    assert np.abs(res.dg_i_a_dq[t > 0.45, 1]).max() > 0.01


def test_the_shipped_communication_scenario_runs_its_story() -> None:
    """scenarios/six_dg_comm.yaml: while DG4 is out (1.2 s to 1.8 s) it has no share and no
    capacity in the consensus; before and after, the DGs agree on one utilization as far as
    the consensus explicit in time gets in its 75 lossy, delayed iterations (and exactly once
    iterated to convergence)."""
    instant = (
        "secondary.consensus.iteration_period=null",  # no time, so no delay or loss either
        "secondary.consensus.delay=0",
        "secondary.consensus.loss=null",
        "secondary.consensus.edges=[]",
    )
    cases: tuple[tuple[tuple[str, ...], float], ...] = (((), 0.1), (instant, 1e-6))
    for sets, spread in cases:
        model = build_model(bundled("six_dg_comm.yaml", *sets))
        j = model.plant.topology.dg_ids.index("DG4")
        for u in model.updates:
            if 1.2 <= u.time < 1.8:
                assert u.K_u[j] == 0.0 and u.P_ref[j] == 0.0
            elif u.time < 0.8 or u.time >= 2.2:
                assert np.ptp(u.K_u) < spread, u.time
                assert u.consensus_error < spread / 2, u.time
    res = simulate(model)
    assert np.isfinite(res.x).all()
