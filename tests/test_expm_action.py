"""``exp(t A) B`` by Taylor series with scaling (mgsim/physics/expm_action.py) against
``scipy.linalg.expm``, ``scipy.sparse.linalg.expm_multiply`` and closed forms."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import expm_multiply

from mgsim.physics.expm_action import (
    UNIT_ROUNDOFF,
    TaylorAction,
    balance_diagonal,
    taylor_action,
)

Array = NDArray[np.float64]


def _rel1(X: Array, ref: Array) -> float:
    """Relative error in the 1-norm."""
    return float(np.abs(X - ref).sum(axis=0).max() / np.abs(ref).sum(axis=0).max())


def _norm1(A: Any) -> float:
    return float(np.abs(A.toarray() if sp.issparse(A) else A).sum(axis=0).max())


def _physical(n: int, seed: int, big: float = 1e3) -> Any:
    """Random sparse stable matrix (density 0.05) with some rows ``big`` times larger: the
    rows of a stiff, per-unit-mixed plant. Strictly diagonally dominant rows with negative
    diagonal (kept by the row scaling), so every eigenvalue is in the left half-plane."""
    rng = np.random.default_rng(seed)
    R = sp.random_array((n, n), density=0.05, rng=rng, format="csr")
    R.data = rng.normal(size=R.data.size)
    R.setdiag(0.0)
    R.eliminate_zeros()
    rows = np.asarray(abs(R).sum(axis=1)).ravel()
    scale = np.where(rng.random(n) < 0.1, big, 1.0)
    return (sp.diags_array(scale) @ (R - sp.diags_array(rows + 1.0))).tocsr()


def _oscillators(nx: int, seed: int) -> Any:
    """``nx * nx`` damped 2x2 rotations ``[[a, w], [-w, a]]`` coupled by a 2-D grid
    Laplacian: order ``2 nx^2``."""
    rng = np.random.default_rng(seed)
    e = np.ones(nx)
    line = sp.diags_array([-e[:-1], 2.0 * e, -e[:-1]], offsets=[-1, 0, 1])
    laplacian = sp.kronsum(line, line)
    w = 20.0 * (1.0 + 0.5 * rng.random(nx * nx))
    a = -rng.uniform(0.1, 2.0, nx * nx)
    blocks = sp.block_diag([np.array([[ai, wi], [-wi, ai]]) for ai, wi in zip(a, w, strict=True)])
    return (blocks - sp.kron(laplacian, sp.eye_array(2))).tocsr()


@pytest.mark.parametrize("n", [50, 120, 300])
@pytest.mark.parametrize("target", [0.5, 5.0, 50.0])
def test_against_dense_expm(n: int, target: float) -> None:
    A = _physical(n, seed=n)
    t = target / _norm1(A)  # ||t A||_1 = target
    B = np.random.default_rng(1).normal(size=(n, 4))
    ref = scipy.linalg.expm(t * A.toarray()) @ B
    action = taylor_action(A, t)
    assert _rel1(action.apply(B), ref) <= 1e-12
    assert _rel1(taylor_action(A.toarray(), t).apply(B), ref) <= 1e-12  # dense A
    assert _rel1(taylor_action(A, t, p_max=1).apply(B), ref) <= 1e-12  # plain 1-norm


def test_large_sparse_against_expm_multiply() -> None:
    A = _oscillators(50, seed=3)  # n = 5000: the estimated ||A^p|| path
    assert A.shape == (5000, 5000)
    B = np.random.default_rng(2).normal(size=(5000, 5))
    for t in (0.01, 0.1, 1.0):
        action = taylor_action(A, t)
        assert _rel1(action.apply(B), expm_multiply(t * A, B)) <= 1e-12
        again = taylor_action(A, t)  # the norm estimates are deterministic
        assert (again.m, again.s) == (action.m, action.s)


@pytest.mark.parametrize("wt", [1e-3, 1.0, 10.0, 100.0])
def test_rotation_closed_form(wt: float) -> None:
    w, t = 377.0, wt / 377.0
    want = np.array([[math.cos(wt), math.sin(wt)], [-math.sin(wt), math.cos(wt)]])
    for A in (np.array([[0.0, w], [-w, 0.0]]), sp.csr_array([[0.0, w], [-w, 0.0]])):
        got = taylor_action(A, t).apply(np.eye(2))
        np.testing.assert_allclose(got, want, rtol=0, atol=5e-15 * max(1.0, wt))
        # the rounding in each step grows like u exp(theta_m): a lower degree is more accurate
        got = taylor_action(A, t, m_max=30).apply(np.eye(2))
        np.testing.assert_allclose(got, want, rtol=0, atol=3e-16 * max(1.0, wt))


def test_nilpotent_exact_series() -> None:
    rng = np.random.default_rng(4)
    for n in (2, 3, 8):
        N = np.triu(rng.normal(size=(n, n)), 1)
        t = 1.7
        want = sum(np.linalg.matrix_power(t * N, k) / math.factorial(k) for k in range(n))
        got = taylor_action(sp.csr_array(N), t).apply(np.eye(n))
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14 * np.abs(want).max())
    # N^2 = 0: alpha_2 = 0, so the degree-1 polynomial I + tN (exact) is chosen
    action = taylor_action(np.array([[0.0, 5.0], [0.0, 0.0]]), 3.0)
    assert (action.m, action.s) == (1, 1)
    np.testing.assert_array_equal(action.apply(np.eye(2)), [[1.0, 15.0], [0.0, 1.0]])


def test_tiny_norm_is_cheap_and_zero_is_identity() -> None:
    A = _physical(60, seed=5)
    shifted = A - sp.diags_array(np.full(60, A.diagonal().mean()))  # the norm that counts
    for target, m in ((1e-20, 1), (1e-10, 2), (1e-6, 3)):
        action = taylor_action(A, target / _norm1(shifted))
        assert action.s == 1
        assert action.m <= m
    zero = taylor_action(A, 0.0)
    assert (zero.m, zero.s) == (0, 1)
    B = np.arange(120.0).reshape(60, 2)
    np.testing.assert_array_equal(zero.apply(B), B)


PAPER_THETA = {
    1: 2.29e-16, 2: 2.58e-8, 3: 1.39e-5, 4: 3.40e-4, 5: 2.40e-3, 6: 9.07e-3, 7: 2.38e-2,
    8: 5.00e-2, 9: 8.96e-2, 10: 1.44e-1, 11: 2.14e-1, 12: 3.00e-1, 13: 4.00e-1, 14: 5.14e-1,
    15: 6.41e-1, 16: 7.81e-1, 17: 9.31e-1, 18: 1.09, 19: 1.26, 20: 1.44, 21: 1.62, 22: 1.82,
    23: 2.01, 24: 2.22, 25: 2.43, 26: 2.64, 27: 2.86, 28: 3.08, 29: 3.31, 30: 3.54, 35: 4.70,
    40: 6.00, 45: 7.20, 50: 8.50, 55: 9.90,
}  # fmt: skip
"""theta_m of Al-Mohy and Higham 2011, Table 3.1 (double precision), typed from the paper."""


def test_cost_of_a_normal_matrix_is_the_papers_closed_form() -> None:
    """A normal matrix with zero trace: ``||A^p||^(1/p) = ||A||_1``, so the cost is
    ``min_m m ceil(||t A||_1 / theta_m)`` over the paper's table: 40, 300, 1155, 2255."""
    A = np.diag([1.0, -1.0])
    for target in (5.0, 50.0, 200.0, 400.0):
        want = min(m * math.ceil(target / theta) for m, theta in PAPER_THETA.items())
        assert taylor_action(A, target).cost == want, target


def test_doubling_t_at_most_doubles_the_cost() -> None:
    """``alpha_p(2 t A) = 2 alpha_p(t A)``, so per degree ``m`` the steps go from
    ``ceil(x)`` to ``ceil(2 x)``, between ``2 ceil(x) - 1`` and ``2 ceil(x)``: the least
    cost ``c(2t)`` lies in ``[2 c(t) - 55, 2 c(t)]`` (55 the largest degree), for a
    non-normal matrix whose power norms refine the selection."""
    big = _physical(100, seed=6)
    for scale in (20.0, 100.0, 400.0):
        t = scale / _norm1(big)
        c1, c2 = taylor_action(big, t).cost, taylor_action(big, 2 * t).cost
        assert 2 * c1 - 55 <= c2 <= 2 * c1, (scale, c1, c2)


def test_vector_and_block_agree_and_apply_is_deterministic() -> None:
    A = _physical(80, seed=7)
    action = taylor_action(A, 5.0 / _norm1(A))
    B = np.random.default_rng(8).normal(size=(80, 6))
    keep = B.copy()
    X = action.apply(B)
    np.testing.assert_array_equal(B, keep)  # B is not changed
    np.testing.assert_array_equal(action.apply(B), X)  # bit-identical on repetition
    for k in range(6):
        x = action.apply(B[:, k])
        assert x.shape == (80,)
        np.testing.assert_array_equal(x, action.apply(B[:, k : k + 1])[:, 0])
        np.testing.assert_allclose(x, X[:, k], rtol=0, atol=1e-14 * np.abs(X[:, k]).max())


def test_balancing_is_an_exact_similarity_that_lowers_the_norm() -> None:
    rng = np.random.default_rng(9)
    n = 200
    R = sp.random_array((n, n), density=0.05, rng=rng, format="csr")
    R.data = rng.normal(size=R.data.size)
    A0 = (R - 3.0 * sp.eye_array(n)).tocsr()
    D0 = 2.0 ** rng.integers(-10, 10, n)
    A = (sp.diags_array(1.0 / D0) @ A0 @ sp.diags_array(D0)).tocsr()  # badly scaled
    A_bal, d = balance_diagonal(A)
    np.testing.assert_array_equal(np.frexp(d)[0], 0.5)  # powers of 2
    np.testing.assert_array_equal(A_bal.toarray(), A.toarray() * (d[None, :] / d[:, None]))
    assert _norm1(A_bal) <= _norm1(A) / 1000.0
    B = rng.normal(size=(n, 3))
    ref = (scipy.linalg.expm(A0.toarray()) * (D0[None, :] / D0[:, None])) @ B  # exact scaling
    plain, balanced = taylor_action(A, 1.0), taylor_action(A, 1.0, balance=True)
    via_bal = d[:, None] * taylor_action(A_bal, 1.0).apply(B / d[:, None])
    for X in (plain.apply(B), balanced.apply(B), via_bal):
        assert _rel1(X, ref) <= 1e-12
    assert balanced.cost < plain.cost
    for M in (_physical(150, seed=10), _physical(150, seed=10).toarray(), np.eye(3)):
        M_bal, _ = balance_diagonal(M)
        assert _norm1(M_bal) <= _norm1(M)


def test_tail_bound_and_tolerance() -> None:
    A = _physical(100, seed=11)
    t = 20.0 / _norm1(A)
    B = np.random.default_rng(12).normal(size=(100, 2))
    ref = scipy.linalg.expm(t * A.toarray()) @ B
    action = taylor_action(A, t)
    assert action.backward_error_bound == UNIT_ROUNDOFF
    X, tail = action.apply(B, with_tail=True)
    np.testing.assert_array_equal(X, action.apply(B))
    assert 0.0 <= tail <= 1e-14 * np.abs(X).sum(axis=0).max()
    loose = taylor_action(A, t, tol=1e-8)
    assert loose.backward_error_bound == 1e-8
    assert _rel1(loose.apply(B), ref) <= 1e-7
    t = 1.0 / _norm1(A)  # exp(-tA) grows: keep its condition modest
    back = taylor_action(A, -t).apply(taylor_action(A, t).apply(B))  # exp(-tA) exp(tA) B
    assert _rel1(back, B) <= 1e-14


def test_direct_construction_and_bad_input() -> None:
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    chosen = taylor_action(A, 0.5)
    direct = TaylorAction(A=A, t=0.5, m=chosen.m, s=chosen.s, shift=chosen.shift)
    np.testing.assert_array_equal(direct.apply(np.eye(2)), chosen.apply(np.eye(2)))
    np.testing.assert_allclose(chosen.apply(np.eye(2)), scipy.linalg.expm(0.5 * A), rtol=1e-15)
    with pytest.raises(ValueError, match="square"):
        taylor_action(np.ones((2, 3)), 1.0)
    with pytest.raises(ValueError, match="shape"):
        chosen.apply(np.ones(3))
    with pytest.raises(ValueError, match="bad parameters"):
        taylor_action(A, math.inf)


def test_the_csr_kernel_column_product_equals_the_operator() -> None:
    """The one-column product by scipy's CSR kernel (the series' inner loop) is ``M @ x``,
    bit for bit; and the series on one column (its in-place loop) equals the block loop's,
    bit for bit."""
    from mgsim.physics.csr_column import column_product

    M = _physical(300, seed=5)
    x = np.random.default_rng(6).normal(size=(300, 1))
    np.testing.assert_array_equal(column_product(M, x), M @ x)
    action = taylor_action(M, 5.0 / _norm1(M), balance=True)
    block, _ = action.apply(x, with_tail=True)  # with_tail: the block loop
    np.testing.assert_array_equal(action.apply(x), block)
