"""Per-unit base and network indexing against closed-form facts."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mgsim.model.topology import build_topology
from mgsim.physics.graph import incidence_matrix, laplacian, weighted_adjacency
from mgsim.physics.per_unit import per_unit_base
from mgsim.scenario import load_scenario


def test_per_unit_base_carries_s_base_at_one_pu() -> None:
    pu = per_unit_base(10e3, 380.0, 60.0)
    assert pu.v_base == math.sqrt(2 / 3) * 380.0
    # amplitude-invariant power of 1 pu voltage and 1 pu current in phase
    assert math.isclose(1.5 * pu.v_base * pu.i_base, 10e3, rel_tol=1e-14)
    assert math.isclose(pu.z_base, 380.0**2 / 10e3, rel_tol=1e-14)
    assert math.isclose(pu.omega, 376.99111843077515, rel_tol=1e-15)


def test_incidence_gives_kcl_and_kvl() -> None:
    e = incidence_matrix(3, np.array([0, 1, 2]), np.array([1, 2, 0]))
    i_branch = np.array([1.0, 2.0, 3.0])
    # current leaving each node: node 0 sends 1 on branch 0, receives 3 on branch 2
    np.testing.assert_array_equal(e @ i_branch, [1 - 3, 2 - 1, 3 - 2])
    v = np.array([10.0, 7.0, 4.0])
    np.testing.assert_array_equal(e.T @ v, [3.0, 3.0, -6.0])
    assert np.all(e.sum(axis=0) == 0)


def test_laplacian_rows_sum_to_zero() -> None:
    adj = weighted_adjacency(4, np.array([0, 1, 2]), np.array([1, 2, 3]), np.array([1.0, 2, 3]))
    lap = laplacian(adj)
    np.testing.assert_allclose(lap.sum(axis=1), 0.0)
    assert np.allclose(lap, lap.T)


def test_six_dg_topology(root: Path) -> None:
    topo = build_topology(load_scenario(root / "scenarios" / "six_dg_inverter.yaml"))
    assert topo.dg_ids == ("DG1", "DG2", "DG3", "DG4", "DG5", "DG6")
    assert topo.bus_ids == ("B1", "B2", "B3", "B4", "B5", "B6")
    # the default communication graph is the line graph
    expected = {(0, 1), (1, 2), (0, 2), (0, 3), (1, 4), (2, 5)}
    links = {(i, j) for i in range(6) for j in range(i + 1, 6) if topo.comm_adjacency[i, j]}
    assert links == expected
    assert np.all(topo.a_ij[topo.comm_adjacency > 0] == 0.7)
