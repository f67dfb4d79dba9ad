"""The increments the sampled engine advances with: ``exp(A) - I``
(mgsim/physics/expm.py, ``expm_increment``) and the hold integral ``integral_0^T exp(A t)
dt`` (mgsim/physics/discretize.py, ``hold_integral``), against closed forms, scipy, and
an extended-precision Taylor series."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from support import expm_extended

from mgsim.physics.discretize import hold_integral
from mgsim.physics.expm import expm, expm_increment


def _network_like(n: int, seed: int) -> np.ndarray:
    """Fast, lightly damped, strongly coupled blocks (an RLC network's ``A`` [1/s])."""
    rng = np.random.default_rng(seed)
    A: np.ndarray = -np.diag(rng.uniform(10.0, 3e3, n)) + np.triu(rng.normal(size=(n, n)) * 5e3, 1)
    return A


def _augmented_extended(A: np.ndarray, T: float) -> np.ndarray:
    """``integral_0^T exp(A t) dt`` as the top-right block of ``exp([[A, I], [0, 0]] T)`` in
    extended precision (:func:`support.expm_extended`)."""
    n = len(A)
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:] = A * T, np.eye(n) * T
    return np.asarray(expm_extended(M)[:n, n:].astype(float))


def test_expm_increment_closed_forms() -> None:
    """Diagonal: ``expm1`` of each entry, also where ``exp(a) - 1`` would cancel; a Jordan
    block: ``[[e^a - 1, b e^a], [0, e^a - 1]]``."""
    d = np.array([-3.0, 1e-12, -4e-9, 0.5, 7.0])
    np.testing.assert_allclose(expm_increment(np.diag(d)), np.diag(np.expm1(d)), rtol=2e-14)
    for a in (1e-10, 3e-5, 0.7):
        J = np.array([[a, 2.0], [0.0, a]])
        want = np.array([[np.expm1(a), 2.0 * np.exp(a)], [0.0, np.expm1(a)]])
        np.testing.assert_allclose(expm_increment(J), want, rtol=1e-14, atol=0)
    np.testing.assert_array_equal(expm_increment(np.zeros((3, 3))), np.zeros((3, 3)))
    assert np.isnan(expm_increment(np.array([[np.nan]]))).all()
    with pytest.raises(ValueError, match="square"):
        expm_increment(np.ones((2, 3)))


@pytest.mark.parametrize("norm", [1e-3, 0.2, 5.0, 40.0])
def test_expm_increment_is_expm_less_the_identity(norm: float) -> None:
    rng = np.random.default_rng(3)
    A = rng.normal(size=(20, 20))
    A *= norm / np.abs(A).sum(axis=0).max()
    want = scipy.linalg.expm(A)
    got = expm_increment(A) + np.eye(20)
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-14 * np.abs(want).max())
    np.testing.assert_allclose(got, expm(A), rtol=0, atol=2e-14 * np.abs(want).max())


def test_hold_integral_closed_forms() -> None:
    """Diagonal: ``(e^{aT} - 1) / a`` (``T`` at ``a = 0``); a Jordan block
    ``[[a, b], [0, a]]``: its corner ``b (e^{aT} (aT - 1) + 1) / a^2``."""
    T = 1e-4
    d = np.array([-3e4, -50.0, 0.0, 1e-9, 2e3])
    want = np.where(d == 0.0, T, np.expm1(d * T) / np.where(d == 0.0, 1.0, d))
    np.testing.assert_allclose(np.diag(hold_integral(np.diag(d), T)), want, rtol=1e-14)
    a, b = -700.0, 3e5
    got = hold_integral(np.array([[a, b], [0.0, a]]), T)
    corner = b * (np.exp(a * T) * (a * T - 1.0) + 1.0) / a**2
    np.testing.assert_allclose(got, [[np.expm1(a * T) / a, corner], [0.0, np.expm1(a * T) / a]],
                               rtol=1e-13)  # fmt: skip
    np.testing.assert_array_equal(hold_integral(np.zeros((2, 2)), T), T * np.eye(2))


@pytest.mark.parametrize(("n", "seed"), [(6, 1), (24, 7), (60, 2)])
def test_hold_integral_on_a_network_like_matrix(n: int, seed: int) -> None:
    """Against the extended-precision series of the augmented matrix (to 1e-15 of the
    largest entry), and its defining identity ``exp(A T) - I = Psi A`` (scipy's ``expm``)."""
    A, T = _network_like(n, seed), 1e-4
    got = hold_integral(A, T)
    want = _augmented_extended(A, T)
    err = np.max(np.abs(got - want)) / np.abs(want).max()
    assert err < 1e-15, err
    increment = scipy.linalg.expm(A * T) - np.eye(n)
    np.testing.assert_allclose(got @ A, increment, rtol=0, atol=1e-13 * np.abs(increment).max())
