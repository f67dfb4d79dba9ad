"""Secondary control against independent references: centralised averages, a direct B-matrix
solve built by loops, the exact lossless AC power flow, and the paper's section IV-A numbers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from mgsim.scenario import Scenario, load_scenario
from mgsim.scenario.control import OnEvents, Periodic
from mgsim.scenario.events import LoadStep
from mgsim.secondary import (
    SecondaryController,
    average_consensus,
    branch_susceptance,
    consensus_weights,
    dc_line_flows,
    dc_power_flow,
    update_times,
    voltage_references,
)

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
FEW = settings(max_examples=25, deadline=None)

Edges = list[tuple[int, int]]


@st.composite
def connected_graphs(draw: st.DrawFn, min_nodes: int = 2, max_nodes: int = 30) -> tuple[int, Edges]:
    """A connected simple graph: a random spanning tree plus random extra edges."""
    n = draw(st.integers(min_nodes, max_nodes))
    edges = {(draw(st.integers(0, i - 1)), i) for i in range(1, n)}
    extra = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=2 * n))
    edges |= {(min(a, c), max(a, c)) for a, c in extra if a != c}
    # random orientation, so that "from" is not always the smaller index
    flips = draw(st.lists(st.booleans(), min_size=len(edges), max_size=len(edges)))
    return n, [
        (c, a) if flip else (a, c) for (a, c), flip in zip(sorted(edges), flips, strict=True)
    ]


def adjacency_of(n: int, edges: Edges) -> NDArray[np.float64]:
    adj = np.zeros((n, n))
    for a, c in edges:
        adj[a, c] = adj[c, a] = 1.0
    return adj


def positive_vectors(n: int, low: float, high: float) -> st.SearchStrategy[list[float]]:
    return st.lists(st.floats(low, high), min_size=n, max_size=n)


def bus_loads(sc: Scenario, bus_ids: tuple[str, ...]) -> NDArray[np.float64]:
    loads = {b.id: (b.load.P if b.load is not None else 0.0) for b in sc.buses}
    return np.array([loads[b] for b in bus_ids])


# --- consensus ----------------------------------------------------------------------------


@FEW
@given(graph=connected_graphs(), rule=st.sampled_from(["metropolis", "max_degree"]))
def test_weights_are_symmetric_doubly_stochastic_and_follow_the_rule(
    graph: tuple[int, Edges], rule: str
) -> None:
    n, edges = graph
    adj = adjacency_of(n, edges)
    w = consensus_weights(adj, "metropolis" if rule == "metropolis" else "max_degree")
    degree = [sum(1 for a, c in edges if n_ in (a, c)) for n_ in range(n)]
    expected = np.zeros((n, n))
    for a, c in edges:
        if rule == "metropolis":
            expected[a, c] = expected[c, a] = 1.0 / (1 + max(degree[a], degree[c]))
        else:
            expected[a, c] = expected[c, a] = 1.0 / (1 + max(degree))
    for i in range(n):
        expected[i, i] = 1.0 - sum(expected[i, j] for j in range(n) if j != i)
    np.testing.assert_allclose(w, expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(w, w.T)
    np.testing.assert_allclose(w.sum(axis=0), 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    assert np.all(w >= 0)
    assert np.all(np.diag(w) > 0)


@FEW
@given(
    graph=connected_graphs(),
    rule=st.sampled_from(["metropolis", "max_degree"]),
    data=st.data(),
)
def test_consensus_reaches_the_centralised_utilization_level(
    graph: tuple[int, Edges], rule: str, data: st.DataObject
) -> None:
    n, edges = graph
    p_load = np.array(data.draw(positive_vectors(n, 0.01, 10.0)))
    p_max = np.array(data.draw(positive_vectors(n, 0.1, 10.0)))
    w = consensus_weights(
        adjacency_of(n, edges), "metropolis" if rule == "metropolis" else "max_degree"
    )
    result = average_consensus(np.column_stack((p_load, p_max)), w, 1e-13, 1_000_000)
    assert result.converged
    assert result.estimates.shape == (n, 2)
    # centralised references, summed in plain Python
    avg_load = math.fsum(p_load.tolist()) / n
    avg_max = math.fsum(p_max.tolist()) / n
    np.testing.assert_allclose(result.estimates[:, 0], avg_load, rtol=1e-8)
    np.testing.assert_allclose(result.estimates[:, 1], avg_max, rtol=1e-8)
    k_u = result.estimates[:, 0] / result.estimates[:, 1]
    np.testing.assert_allclose(
        k_u, math.fsum(p_load.tolist()) / math.fsum(p_max.tolist()), rtol=1e-8
    )


def test_one_dimensional_values_give_one_column() -> None:
    w = consensus_weights(adjacency_of(3, [(0, 1), (1, 2)]), "metropolis")
    result = average_consensus(np.array([3.0, 0.0, 0.0]), w, 1e-12, 100_000)
    assert result.converged
    assert result.estimates.shape == (3, 1)
    np.testing.assert_allclose(result.estimates[:, 0], 1.0, rtol=1e-9)


def test_non_convergence_is_reported_not_raised() -> None:
    adj = adjacency_of(5, [(0, 1), (1, 2), (2, 3), (3, 4)])
    w = consensus_weights(adj, "metropolis")
    x0 = np.arange(5.0)
    result = average_consensus(x0, w, 1e-12, 1)
    assert not result.converged
    assert result.iterations == 1
    # one step, each agent mixing only its own and its neighbours' values
    by_hand = [
        x0[i] + sum(w[i, j] * (x0[j] - x0[i]) for j in (i - 1, i + 1) if 0 <= j < 5)
        for i in range(5)
    ]
    np.testing.assert_allclose(result.estimates[:, 0], by_hand, rtol=0, atol=1e-15)


def test_values_already_in_agreement_converge_at_once() -> None:
    w = consensus_weights(adjacency_of(3, [(0, 1), (1, 2)]), "max_degree")
    result = average_consensus(np.full((3, 2), 0.7), w, 1e-12, 1)
    assert result.converged
    assert result.iterations == 1


# --- DC power flow ------------------------------------------------------------------------


def test_branch_susceptance_models() -> None:
    r = np.array([0.0, 0.01, 0.3])
    x = np.array([0.02, 0.01, 0.1])
    np.testing.assert_allclose(branch_susceptance(r, x, "reactance_only"), 1.0 / x)
    series = [-(1.0 / complex(ri, xi)).imag for ri, xi in zip(r, x, strict=True)]
    np.testing.assert_allclose(branch_susceptance(r, x, "susceptance"), series, rtol=1e-14)


@FEW
@given(graph=connected_graphs(max_nodes=20), data=st.data())
def test_dc_power_flow_against_a_direct_solve(
    graph: tuple[int, Edges], data: st.DataObject
) -> None:
    n, edges = graph
    m = len(edges)
    b = np.array(data.draw(positive_vectors(m, 1.0, 100.0)))
    p = np.array(data.draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)))
    v = np.array(data.draw(positive_vectors(n, 0.9, 1.1))) if data.draw(st.booleans()) else None
    slack = data.draw(st.integers(0, n - 1))
    f = np.array([a for a, _ in edges], dtype=np.intp)
    t = np.array([c for _, c in edges], dtype=np.intp)

    delta = dc_power_flow(p, f, t, b, slack, v_mag=v)

    vm = [1.0] * n if v is None else v.tolist()
    bmat = [[0.0] * n for _ in range(n)]
    for k, (a, c) in enumerate(edges):
        y = vm[a] * vm[c] * b[k]
        bmat[a][a] += y
        bmat[c][c] += y
        bmat[a][c] -= y
        bmat[c][a] -= y
    assert delta[slack] == 0.0
    for i in range(n):
        if i != slack:
            lhs = sum(bmat[i][j] * delta[j] for j in range(n))
            assert lhs == pytest.approx(p[i], abs=1e-9)

    flows = [vm[a] * vm[c] * b[k] * (delta[a] - delta[c]) for k, (a, c) in enumerate(edges)]
    np.testing.assert_allclose(
        dc_line_flows(delta, f, t, b, v_mag=v), flows, rtol=1e-12, atol=1e-15
    )
    injected = [0.0] * n
    for k, (a, c) in enumerate(edges):
        injected[a] += flows[k]
        injected[c] -= flows[k]
    assert math.fsum(injected) == pytest.approx(0.0, abs=1e-9)
    # the slack takes up whatever the other buses do not balance
    others = math.fsum(p[i] for i in range(n) if i != slack)
    assert injected[slack] == pytest.approx(-others, abs=1e-9)


@FEW
@given(graph=connected_graphs(max_nodes=10), data=st.data())
def test_dc_power_flow_is_close_to_the_exact_lossless_ac_flow_at_small_angles(
    graph: tuple[int, Edges], data: st.DataObject
) -> None:
    n, edges = graph
    m = len(edges)
    x = np.array(data.draw(positive_vectors(m, 0.02, 0.2)))
    b = branch_susceptance(np.zeros(m), x, "susceptance")  # lossless: equals 1/x
    p = np.array(data.draw(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n)))
    slack = data.draw(st.integers(0, n - 1))
    f = np.array([a for a, _ in edges], dtype=np.intp)
    t = np.array([c for _, c in edges], dtype=np.intp)
    delta_dc = dc_power_flow(p, f, t, b, slack)
    spread = float(np.max(np.abs(delta_dc[f] - delta_dc[t])))
    assume(spread > 1e-9)  # not a flat network
    p = p * (0.02 / spread)  # scale the injections so that the largest line angle is 0.02 rad
    delta_dc = dc_power_flow(p, f, t, b, slack)
    keep = [i for i in range(n) if i != slack]

    def ac_injections(d: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Exact injections of lossless lines, sum_j b_ij sin(d_i - d_j), and their Jacobian."""
        out = np.zeros(n)
        jac = np.zeros((n, n))
        for k, (a, c) in enumerate(edges):
            out[a] += b[k] * math.sin(d[a] - d[c])
            out[c] -= b[k] * math.sin(d[a] - d[c])
            g = b[k] * math.cos(d[a] - d[c])
            jac[a, a] += g
            jac[c, c] += g
            jac[a, c] -= g
            jac[c, a] -= g
        return out, jac

    delta_ac = delta_dc.copy()
    for _ in range(50):  # Newton's method on the non-slack buses
        out, jac = ac_injections(delta_ac)
        residual = out[keep] - p[keep]
        if float(np.max(np.abs(residual), initial=0.0)) < 1e-14:
            break
        delta_ac[keep] -= np.linalg.solve(jac[np.ix_(keep, keep)], residual)
    out, _ = ac_injections(delta_ac)
    assert float(np.max(np.abs(out[keep] - p[keep]), initial=0.0)) < 1e-12
    # sin(d) = d (1 - d^2/6 + ...): at 0.02 rad the relative error is about 7e-5
    scale = max(float(np.max(np.abs(delta_dc))), 1e-300)
    assert float(np.max(np.abs(delta_ac - delta_dc))) <= 1e-3 * scale


def test_dc_power_flow_rejects_a_bus_cut_off_from_the_slack() -> None:
    f = np.array([0], dtype=np.intp)
    t = np.array([1], dtype=np.intp)
    with pytest.raises(ValueError, match="connected"):
        dc_power_flow(np.array([0.1, -0.1, 0.0]), f, t, np.array([10.0]), 0)


# --- eq (7) -------------------------------------------------------------------------------


@FEW
@given(
    v=st.lists(st.floats(0.6, 1.4), min_size=1, max_size=8),
    data=st.data(),
)
def test_voltage_references_have_the_set_magnitude_and_angle(
    v: list[float], data: st.DataObject
) -> None:
    delta = data.draw(st.lists(st.floats(-3.1, 3.1), min_size=len(v), max_size=len(v)))
    ref = voltage_references(np.array(v), np.array(delta))
    assert ref.shape == (len(v), 2)
    np.testing.assert_allclose(np.hypot(ref[:, 0], ref[:, 1]), v, rtol=1e-14)
    np.testing.assert_allclose(np.arctan2(ref[:, 1], ref[:, 0]), delta, rtol=0, atol=1e-14)


# --- the scenario adapter -----------------------------------------------------------------


def test_three_dg_generation_references_match_the_paper() -> None:
    sc = load_scenario(SCENARIOS / "three_dg.yaml")
    ctrl = SecondaryController(sc)
    p_max = np.array([dg.P_max for dg in sc.dgs])
    np.testing.assert_array_equal(p_max, [0.9, 0.8, 1.0])  # section IV-A

    before = bus_loads(sc, ctrl.topology.bus_ids)
    np.testing.assert_array_equal(before, [0.51, 0.51, 0.60])
    update = ctrl.update(0.0, before)
    assert update.converged
    reference = math.fsum(before) / math.fsum(p_max) * p_max
    np.testing.assert_allclose(update.P_ref, reference, rtol=0, atol=1e-9)
    np.testing.assert_allclose(update.P_ref, [0.54, 0.48, 0.60], rtol=0, atol=1e-9)  # paper
    np.testing.assert_allclose(update.K_u, math.fsum(before) / math.fsum(p_max), atol=1e-12)

    step = next(e for e in sc.events if isinstance(e, LoadStep))
    after = before.copy()
    after[ctrl.topology.bus_ids.index(step.bus)] = step.P
    np.testing.assert_array_equal(after, [0.61, 0.51, 0.60])
    update = ctrl.update(step.time, after)
    assert update.converged
    reference = math.fsum(after) / math.fsum(p_max) * p_max
    np.testing.assert_allclose(update.P_ref, reference, rtol=0, atol=1e-9)
    # The paper prints 0.58, 0.51, 0.64 pu after the step. The formula with its stated loads
    # gives 1.72 / 2.7 * P_max = 0.5733, 0.5096, 0.6370: DG2 and DG3 round to the printed
    # values, DG1 rounds to 0.57, not 0.58 (0.58 would need a total load of 1.74 pu).
    assert [round(float(x), 2) for x in reference[1:]] == [0.51, 0.64]
    assert round(float(reference[0]), 2) == 0.57


def test_controller_angles_solve_the_scenario_dc_power_flow() -> None:
    sc = load_scenario(SCENARIOS / "six_dg_inverter.yaml")
    ctrl = SecondaryController(sc)
    load = bus_loads(sc, ctrl.topology.bus_ids)
    update = ctrl.update(0.2, load)
    # per-unit impedance base from the scenario's base alone: Z = V_ll^2 / S
    z_base = sc.base.v_ll_rms**2 / sc.base.s_base
    omega = 2 * math.pi * sc.base.f_nominal
    index = {bus: k for k, bus in enumerate(ctrl.topology.bus_ids)}
    v = [dg.V_set for dg in sc.dgs]
    n = len(sc.dgs)
    bmat = np.zeros((n, n))
    for line in sc.lines:
        a, c = index[line.from_bus], index[line.to]
        r, x = line.r / z_base, omega * line.L / z_base
        y = v[a] * v[c] * -(1.0 / complex(r, x)).imag  # default line model: susceptance
        bmat[a, a] += y
        bmat[c, c] += y
        bmat[a, c] -= y
        bmat[c, a] -= y
    injection = update.P_ref - load
    assert update.delta[ctrl.slack] == 0.0
    for i in range(n):
        if i != ctrl.slack:
            assert bmat[i] @ update.delta == pytest.approx(injection[i], abs=1e-12)
    np.testing.assert_allclose(update.v_ref_dq[:, 0], np.array(v) * np.cos(update.delta))
    np.testing.assert_allclose(update.v_ref_dq[:, 1], np.array(v) * np.sin(update.delta))


def test_loss_estimate_is_shared_and_absorbed_by_the_slack() -> None:
    base = load_scenario(SCENARIOS / "three_dg.yaml")
    sc = base.model_copy(
        update={
            "secondary": base.secondary.model_copy(update={"loss_estimate": 0.09, "delay": 0.01})
        }
    )
    ctrl = SecondaryController(sc)
    load = bus_loads(sc, ctrl.topology.bus_ids)
    update = ctrl.update(0.5, load)
    p_max = np.array([dg.P_max for dg in sc.dgs])
    np.testing.assert_allclose(update.K_u, (math.fsum(load) + 0.09) / math.fsum(p_max), rtol=1e-12)
    assert math.fsum(update.P_ref) == pytest.approx(math.fsum(load) + 0.09, abs=1e-12)
    assert update.apply_time == pytest.approx(0.51)
    flows = dc_line_flows(
        update.delta, ctrl.topology.line_from, ctrl.topology.line_to, ctrl.b, v_mag=ctrl.v_set
    )
    net = np.zeros(3)
    np.add.at(net, ctrl.topology.line_from, flows)
    np.add.at(net, ctrl.topology.line_to, -flows)
    injection = update.P_ref - load
    others = [i for i in range(3) if i != ctrl.slack]
    np.testing.assert_allclose(net[others], injection[others], atol=1e-12)
    # the slack's power-flow injection is its reference minus the whole loss estimate
    assert net[ctrl.slack] == pytest.approx(injection[ctrl.slack] - 0.09, abs=1e-12)


def test_slack_auto_picks_the_largest_capacity_and_an_explicit_id_is_honoured() -> None:
    three = load_scenario(SCENARIOS / "three_dg.yaml")
    six = load_scenario(SCENARIOS / "six_dg_inverter.yaml")
    c3, c6 = SecondaryController(three), SecondaryController(six)
    assert c3.topology.dg_ids[c3.slack] == "DG3"
    assert c6.topology.dg_ids[c6.slack] == "DG1"

    load = bus_loads(three, c3.topology.bus_ids)
    auto = c3.update(0.0, load)
    explicit = three.model_copy(
        update={"secondary": three.secondary.model_copy(update={"slack": "DG2"})}
    )
    c2 = SecondaryController(explicit)
    assert c2.topology.dg_ids[c2.slack] == "DG2"
    moved = c2.update(0.0, load)
    assert moved.delta[c2.slack] == 0.0
    np.testing.assert_allclose(moved.P_ref, auto.P_ref, rtol=0, atol=1e-15)
    # a different slack only shifts the angle reference
    np.testing.assert_allclose(moved.delta, auto.delta - auto.delta[c2.slack], atol=1e-15)

    # ties: the first in file order
    tied = three.model_copy(
        update={"dgs": tuple(dg.model_copy(update={"P_max": 1.0}) for dg in three.dgs)}
    )
    assert SecondaryController(tied).slack == 0


def test_update_times() -> None:
    three = load_scenario(SCENARIOS / "three_dg.yaml")
    np.testing.assert_array_equal(update_times(three), [0.0, 0.5])

    six = load_scenario(SCENARIOS / "six_dg_inverter.yaml")
    assert isinstance(six.secondary.update, Periodic)
    times = update_times(six)
    assert len(times) == 15  # 0, 0.2, ..., 2.8 (3.0 is the horizon, excluded)
    assert times[0] == 0.0
    np.testing.assert_allclose(np.diff(times), 0.2, rtol=1e-12)
    assert times[-1] == pytest.approx(2.8)
    assert times[-1] < six.simulation.horizon

    on_events = six.model_copy(
        update={
            "secondary": six.secondary.model_copy(update={"update": OnEvents(policy="on_events")})
        }
    )
    # the step's time and the ramp's start and end
    np.testing.assert_allclose(update_times(on_events), [0.0, 0.5, 1.5, 2.5])

    odd = six.model_copy(
        update={
            "secondary": six.secondary.model_copy(
                update={"update": Periodic(policy="periodic", period=0.7)}
            )
        }
    )
    np.testing.assert_allclose(update_times(odd), [0.0, 0.7, 1.4, 2.1, 2.8])


def test_a_bus_cut_off_from_the_slack_is_refused() -> None:
    from mgsim.physics.graph import is_connected
    from mgsim.secondary.power_flow import dc_power_flow

    # buses 0-1-2 in a chain, bus 3 connected to nothing
    f, t = np.array([0, 1], dtype=np.intp), np.array([1, 2], dtype=np.intp)
    p = np.array([0.0, -0.1, 0.1, 0.0])
    with pytest.raises(ValueError, match="connected to the slack"):
        dc_power_flow(p, f, t, np.ones(2), slack=0)
    delta = dc_power_flow(p[:3], f, t, np.ones(2), slack=0)  # the connected part solves
    assert delta[0] == 0.0 and np.isfinite(delta).all()
    assert is_connected({"a", "b", "c"}, [("a", "b"), ("c", "b")])
    assert not is_connected({"a", "b", "c"}, [("a", "b"), ("c", "x")])
    assert is_connected(set(), [])
