"""The propagation of constant maps by their increments against the plain recurrence, and the
round-off along a slow mode that the increment form avoids."""

from __future__ import annotations

import numpy as np
import pytest

from mgsim.engine import propagate
from mgsim.engine.propagate import advance_constant, block_powers

LD = np.longdouble


def _plain(phi: np.ndarray, X0: np.ndarray, n: int) -> np.ndarray:
    out = np.empty((n, len(X0)))
    X = X0
    for k in range(n):
        X = phi @ X
        out[k] = X
    return out


def _slow_loop(N: int, seed: int) -> np.ndarray:
    """An increment ``Phi - I`` with one slow mode (``1 - 1e-4`` per sample) among fast
    ones, its eigenvectors far from orthogonal (condition ~ 1e2), like a sampled loop's."""
    rng = np.random.default_rng(seed)
    V = np.eye(N) + 0.6 * rng.normal(size=(N, N))
    rates = np.concatenate([[-1e-4], -rng.uniform(0.05, 0.9, N - 1)])
    delta: np.ndarray = V @ np.diag(rates) @ np.linalg.inv(V)
    return delta


@pytest.mark.parametrize(("N", "stride"), [(24, 1), (24, 3), (60, 1), (60, 10)])
def test_advance_equals_the_recurrence(N: int, stride: int) -> None:
    """Small loops in blocks (every sample stored) or sample by sample, large ones sample by
    sample, strided storage picking the samples out: all equal ``Phi X`` repeated."""
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.normal(size=(N, N)))
    phi = q @ np.diag(rng.uniform(0.9, 0.9999, N)) @ q.T  # stable, slow like a sampled loop
    X0 = rng.normal(size=N)
    k1 = 10 * propagate.BLOCK * stride + 7  # a tail that is not a whole block or stride
    stored = np.unique(np.append(np.arange(0, k1 + 1, stride), k1)).astype(np.int64)
    reference = _plain(phi, X0, k1)
    cache: dict[str, np.ndarray] = {}
    rec, X_end = advance_constant(phi - np.eye(N), X0, 0, k1, stored, cache)
    assert len(rec) == len(stored) - 1  # sample 0 is not returned
    np.testing.assert_allclose(rec, reference[stored[1:] - 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(X_end, reference[-1], rtol=0, atol=1e-12)
    blocked = N <= propagate.BLOCK_MAX_STATES and stride == 1
    assert ("stack" in cache) == blocked


def test_the_block_powers_are_the_powers_and_the_step_is_rounded_once() -> None:
    """Each ``Phi^j - I`` of the stack against the power itself in extended precision (to
    1e-14 of the largest entry: composed in double), and the block step ``Phi^64 - I`` to a
    few units of the last place (composed in extended precision, rounded once)."""
    delta = _slow_loop(12, 3)
    stack, step = block_powers(delta, 64)
    phi = np.eye(12, dtype=LD) + delta.astype(LD)
    power = np.eye(12, dtype=LD)
    for j in range(64):
        power = phi @ power
        exact = power - np.eye(12, dtype=LD)
        scale = float(np.max(np.abs(exact)))
        assert float(np.max(np.abs(stack[j].astype(LD) - exact))) < 1e-14 * scale, j
    err = float(np.max(np.abs(step.astype(LD) - exact)))
    assert err < 4 * 2.0**-53 * scale, err


@pytest.mark.parametrize("N", [10, 30, 80])  # in blocks (10, 30), sample by sample (80)
def test_the_increment_form_keeps_the_slow_mode_to_round_off(N: int) -> None:
    """Over 3e4 samples of a mode of ``1 - 1e-4`` per sample, against the same ``Delta``
    iterated in extended precision. (A formed map ``I + Delta`` rounds its entries near 1 and
    repeats that rounding every sample; on these random loops it is 1x to 30x further off,
    on the paper's loops 40x: tests/test_sparse_engine.py.)"""
    delta = _slow_loop(N, 11)
    X0 = np.random.default_rng(2).normal(size=N)
    K = 30_000
    exact = np.empty((K, N), dtype=LD)
    X, d = X0.astype(LD), delta.astype(LD)
    for k in range(K):
        X = X + d @ X
        exact[k] = X
    stored = np.arange(K + 1, dtype=np.int64)
    ours, _ = advance_constant(delta, X0, 0, K, stored)
    err = float(np.max(np.abs(ours - exact))) / float(np.max(np.abs(exact)))
    assert err < 2e-13, err
