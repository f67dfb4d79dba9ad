"""Sparse assembly (mgsim/physics/backend.py): the plant and the control laws built with sparse
matrices are the dense ones entry for entry, and their storage grows linearly with the size.

The dense matrices are checked against the per-component equations in test_plant.py and
test_control.py; here the sparse build is compared with them on every shipped scenario, the
scenario variants of the control laws and a generated meshed grid.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import scipy.sparse as sp
from support import bundled

from mgsim.control.assembly import build_primary_law
from mgsim.model.plant import build_plant
from mgsim.physics.backend import DENSE, SPARSE, Backend, Matrix, dense
from mgsim.scenario.generate import grid_scenario
from mgsim.scenario.loader import load_scenario
from mgsim.scenario.scenario import Scenario

SHIPPED = ("three_dg.yaml", "three_dg_pi.yaml", "three_dg_mixed.yaml", "three_dg_variant.yaml")
FBL_READINGS = (
    "controller.di_ref_dt=analytic",
    "controller.di_ref_dt=omit",
    "controller.di_ref_dt=two_sample_difference",
    "controller.a_ij_scale=relative_to_K_v",
    "controller.consensus_sign=minus",
)


def _grid(rows: int, cols: int) -> Scenario:
    return load_scenario("grid.yaml", grid_scenario(rows, cols))


def _cases() -> list[tuple[str, Scenario]]:
    cases = [(name, bundled(name)) for name in (*SHIPPED, "six_dg_inverter.yaml")]
    cases += [(s, bundled("three_dg.yaml", s)) for s in FBL_READINGS]
    cases.append(("grid 4x5", _grid(4, 5)))
    return cases


def _same(sparse_matrix: object, dense_matrix: object) -> None:
    assert sp.issparse(sparse_matrix) and sparse_matrix.format == "csr"  # type: ignore[attr-defined]
    assert isinstance(dense_matrix, np.ndarray)
    got = dense(sparse_matrix)
    assert got.shape == dense_matrix.shape
    if dense_matrix.size == 0:
        return
    scale = max(float(np.max(np.abs(dense_matrix))), 1e-300)
    assert np.max(np.abs(got - dense_matrix)) <= 1e-15 * scale


@pytest.mark.parametrize(("name", "sc"), _cases(), ids=[c[0] for c in _cases()])
def test_sparse_plant_and_law_equal_the_dense_ones(name: str, sc: Scenario) -> None:
    full, thin = build_plant(sc), build_plant(sc, sparse=True)
    assert not full.sparse and thin.sparse
    for field in ("A", "B_u", "B_L"):
        _same(getattr(thin.net, field), getattr(full.net, field))
    groups, T_s = sc.controller_groups(), sc.simulation.T_s
    law_d, law_s = build_primary_law(full, groups, T_s), build_primary_law(thin, groups, T_s)
    assert law_s.sparse and not law_d.sparse
    for field in ("D", "D_z", "F", "F_z"):
        _same(getattr(law_s, field), getattr(law_d, field))


def test_sparse_storage_grows_linearly_with_the_network() -> None:
    """Stored entries per DG stay the same from a 4x4 to a 16x16 grid (16 to 256 DGs)."""
    per_dg = []
    for side in (4, 8, 16):
        sc = _grid(side, side)
        plant = build_plant(sc, sparse=True)
        law = build_primary_law(plant, sc.controller_groups(), sc.simulation.T_s)
        nnz = sum(int(m.nnz) for m in (plant.net.A, plant.net.B_u, plant.net.B_L))
        nnz += sum(int(m.nnz) for m in (law.D, law.D_z, law.F, law.F_z))
        per_dg.append(nnz / plant.n)
    assert max(per_dg) < 1.25 * min(per_dg), per_dg


def test_backend_operations_agree() -> None:
    """Each backend operation gives the same matrix dense and sparse."""
    rng = np.random.default_rng(3)
    a = rng.standard_normal((4, 5)) * (rng.random((4, 5)) < 0.5)
    b = rng.standard_normal((4, 3))
    rows, cols = np.array([0, 2, 2, 3]), np.array([1, 1, 1, 4])
    vals = np.array([1.0, 2.0, 3.0, 4.0])  # repeated entries add up
    ops: tuple[Callable[[Backend], Matrix], ...] = (
        lambda m: m.from_entries(rows, cols, vals, (4, 5)),
        lambda m: m.hstack([m.from_dense(a), m.from_dense(b)]),
        lambda m: m.vstack([m.from_dense(a), m.from_dense(a)]),
        lambda m: m.block_diag([m.from_dense(a), m.from_dense(b)]),
        lambda m: m.kron_eye2(m.from_dense(a)),
        lambda m: m.sub(m.from_dense(a), np.array([3, 0]), np.array([4, 1, 2])),
        lambda m: m.keep_rows(m.from_dense(a), np.array([1, 3])),
        lambda m: m.diag(vals),
        lambda m: m.block([[m.eye(2), m.zeros(2, 3)], [m.zeros(1, 2), m.from_dense(b[:1])]]),
    )
    for op in ops:
        _same(op(SPARSE), op(DENSE))
    assert DENSE.from_entries(rows, cols, vals, (4, 5))[2, 1] == 5.0


def test_consensus_on_a_large_graph_reaches_the_average() -> None:
    """Above SPARSE_FROM_AGENTS agents the iteration runs on a sparse W: on a 300-agent ring
    it reaches the true average (a conservation law: W is doubly stochastic) within the
    stated tolerance / (1 - lambda_2), like the dense product of the same W."""
    from mgsim.secondary.consensus import (
        SPARSE_FROM_AGENTS,
        average_consensus,
        consensus_weights,
    )

    n = 300
    assert n > SPARSE_FROM_AGENTS
    adj = np.zeros((n, n))
    idx = np.arange(n)
    adj[idx, (idx + 1) % n] = adj[(idx + 1) % n, idx] = 1.0
    w = consensus_weights(adj, "metropolis")
    values = np.random.default_rng(5).random(n)
    res = average_consensus(values, w, 1e-12, 2_000_000)
    lam2 = np.sort(np.abs(np.linalg.eigvalsh(w)))[-2]
    assert res.converged
    assert np.max(np.abs(res.estimates[:, 0] - values.mean())) < 1e-12 / (1 - lam2)
    x = values.copy()
    for _ in range(res.iterations):
        x = w @ x
    assert np.max(np.abs(x - res.estimates[:, 0])) < 1e-12
