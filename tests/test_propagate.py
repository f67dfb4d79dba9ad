"""The strided propagation of a constant map against the plain recurrence."""

from __future__ import annotations

import numpy as np
import pytest

from mgsim.engine import propagate
from mgsim.engine.propagate import advance_constant


def _plain(phi: np.ndarray, X0: np.ndarray, n: int) -> np.ndarray:
    out = np.empty((n, len(X0)))
    X = X0
    for k in range(n):
        X = phi @ X
        out[k] = X
    return out


@pytest.mark.parametrize("stride", [1, 3, 10])
def test_blocked_advance_equals_the_recurrence(stride: int) -> None:
    rng = np.random.default_rng(7)
    N = 24
    q, _ = np.linalg.qr(rng.normal(size=(N, N)))
    phi = q @ np.diag(rng.uniform(0.9, 0.9999, N)) @ q.T  # stable, slow like a sampled loop
    X0 = rng.normal(size=N)
    k1 = 1000 * stride + 7  # a tail that is not a whole stride
    stored = np.append(np.arange(0, k1 + 1, stride), k1).astype(np.int64)
    stored = np.unique(stored)
    reference = _plain(phi, X0, k1)
    rec, X_end = advance_constant(phi, X0, 0, k1, stored)
    assert len(rec) == len(stored) - 1  # sample 0 is not returned
    np.testing.assert_allclose(rec, reference[stored[1:] - 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(X_end, reference[-1], rtol=0, atol=1e-12)


def test_the_block_path_is_taken_and_cached() -> None:
    phi = np.diag([0.5, 0.9])
    powers: dict[int, np.ndarray] = {}
    stored = np.arange(0, 4 * propagate.BLOCK + 1, dtype=np.int64)
    rec, _ = advance_constant(phi, np.ones(2), 0, int(stored[-1]), stored, powers)
    assert -1 in powers and powers[-1].shape == (propagate.BLOCK, 2, 2)
    np.testing.assert_allclose(rec[:, 1], 0.9 ** np.arange(1, len(stored)), rtol=1e-12)


def test_large_systems_advance_in_lanes_like_one_product_at_a_time() -> None:
    """Above BLOCK_MAX_STATES a long run of stored samples goes by lanes of matrix-matrix
    products; it equals the sample-by-sample products to round-off."""
    rng = np.random.default_rng(4)
    N = propagate.BLOCK_MAX_STATES + 1
    A = rng.normal(size=(N, N))
    A *= 0.999 / np.abs(np.linalg.eigvals(A)).max()
    phi = np.eye(N + 1)
    phi[:N, :N], phi[:N, N] = A, rng.normal(size=N)
    X0 = np.append(rng.normal(size=N), 1.0)
    for stride in (1, 3):
        stored = np.arange(0, 40 * propagate.LANES + 7, stride)
        out, X = advance_constant(phi, X0, 0, int(stored[-1]), stored)
        ref, x = [], X0
        for k in range(1, int(stored[-1]) + 1):
            x = phi @ x
            if k % stride == 0:
                ref.append(x)
        assert np.allclose(out, np.array(ref), rtol=0, atol=1e-12 * np.abs(ref).max())
        assert np.allclose(X, x, rtol=0, atol=1e-12 * np.abs(x).max())
