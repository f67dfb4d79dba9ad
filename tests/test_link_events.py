"""Communication link failures: the law without a link against the law of a scenario whose
graph never had it, the secondary consensus on the remaining graph against its closed forms,
the rules, and a run."""

from __future__ import annotations

import numpy as np
import pytest
from support import bundled

from mgsim.api import build_model, simulate
from mgsim.engine.linear import scaled_map
from mgsim.scenario.errors import InputError
from mgsim.secondary.consensus import average_consensus, consensus_weights

FAIL_12 = "{kind: link_fail, time: 0.2, from: DG2, to: DG1}"


def test_a_failed_link_leaves_the_law_of_a_graph_without_it() -> None:
    """three_dg's graph is the triangle of its lines; failing DG1-DG2 must give, bit for bit,
    the closed loop of the same scenario with the explicit graph DG2-DG3, DG3-DG1."""
    failed = build_model(bundled("three_dg.yaml", f"events=[{FAIL_12}]"))
    edges = "communication.edges=[{from: DG2, to: DG3}, {from: DG3, to: DG1}]"
    without = build_model(bundled("three_dg.yaml", edges, "events=[]"))
    k = 3000
    ref = without.references(np.array([k]))[0]
    after = failed.at(k)
    np.testing.assert_array_equal(after.law.D, without.law.D)
    np.testing.assert_array_equal(scaled_map(after, k, ref), scaled_map(without, k, ref))
    before = failed.at(1000)
    assert not np.array_equal(before.law.D, without.law.D)  # the link counts before


def test_a_split_graph_agrees_within_each_part() -> None:
    """DG1 cut off from both: after the failures, DG1's utilization is its own load over its
    P_max, and DG2, DG3 agree on theirs (the average consensus of each part)."""
    events = (
        "events=[{kind: link_fail, time: 0.2, from: DG1, to: DG2}, "
        "{kind: link_fail, time: 0.2, from: DG1, to: DG3}, "
        "{kind: load_step, time: 0.3, bus: B2, P: 0.7}]"
    )
    sc = bundled("three_dg_pi.yaml", events, "simulation.horizon=0.5")
    model = build_model(sc)
    last = model.updates[-1]
    load = np.array([0.51, 0.7, 0.6])
    p_max = np.array([d.P_max for d in sc.dgs])
    assert last.K_u[0] == pytest.approx(load[0] / p_max[0], rel=1e-8)
    both = load[1:].sum() / p_max[1:].sum()
    assert last.K_u[1:] == pytest.approx([both, both], rel=1e-8)


def test_the_remaining_graph_converges_at_its_second_eigenvalue() -> None:
    """The disagreement of the secondary consensus on the graph left after a failure shrinks
    per iteration by |lambda_2| of that graph's weight matrix (the chain DG2-DG3-DG1)."""
    chain = np.array([[0, 0, 1], [0, 0, 1], [1, 1, 0]], dtype=float)
    W = consensus_weights(chain, "metropolis")
    lam2 = sorted(np.abs(np.linalg.eigvals(W)))[-2]
    x0 = np.array([[0.2, 1.0], [0.9, 1.0], [0.4, 1.0]])

    def spread(k: int) -> float:
        x = average_consensus(x0, W, 1e-300, k).estimates[:, 0]  # k iterations, no early stop
        return float(np.abs(x - x0[:, 0].mean()).max())

    ratio = spread(41) / spread(40)
    assert ratio == pytest.approx(lam2, rel=1e-6)
    # and that chain is the graph the secondary control uses once DG1-DG2 fails
    from mgsim.secondary import SecondaryController

    ctl = SecondaryController(bundled("three_dg.yaml", f"events=[{FAIL_12}]"))
    np.testing.assert_array_equal(ctl._weights_at(0.3), W)
    assert not np.array_equal(ctl._weights_at(0.1), W)


@pytest.mark.parametrize(
    ("events", "message"),
    [
        ("[{kind: link_fail, time: 0.2, from: DG1, to: DG9}]", r"unknown link 'DG1-DG9'"),
        ("[{kind: link_restore, time: 0.2, from: DG1, to: DG2}]", r"has not failed"),
        (f"[{FAIL_12}, {FAIL_12.replace('0.2', '0.3')}]", r"already failed"),
        ("[{kind: link_fail, time: 0.00001, from: DG1, to: DG2}]", r"first sample"),
    ],
)
def test_impossible_link_changes_are_located(events: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        bundled("three_dg.yaml", f"events={events}")


def test_a_run_with_a_link_failure_and_restoration() -> None:
    events = (
        f"events=[{FAIL_12}, {{kind: load_step, time: 0.3, bus: B1, P: 0.61}}, "
        "{kind: link_restore, time: 0.5, from: DG1, to: DG2}]"
    )
    sc = bundled("three_dg_pi.yaml", events, "simulation.horizon=0.7")
    res = simulate(build_model(sc))
    assert np.isfinite(res.x).all()
    assert [u.time for u in res.model.updates] == [0.0, 0.2, 0.3, 0.5]
