"""Average consensus over an undirected communication graph (section III-A of the paper).

Every agent ``i`` holds a value ``x_i`` (or a row of values) and repeatedly replaces it by a
weighted average of its own and its neighbours' values, ``x <- W x`` with ``w_ij = 0`` off the
links. With a symmetric, doubly stochastic ``W`` whose graph is connected and whose diagonal is
positive, every agent's value converges to the average of the initial values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

WeightRule = Literal["metropolis", "max_degree"]
"""Rule for the consensus weights: Metropolis-Hastings or maximum degree."""


def _links(adjacency: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Boolean link matrix of a square, symmetric adjacency matrix (diagonal ignored)."""
    adj = np.asarray(adjacency, dtype=float)
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1]:
        raise ValueError(f"adjacency must be a square matrix, got shape {adj.shape}")
    if not np.all(np.isfinite(adj)) or np.any(adj < 0):
        raise ValueError("adjacency must be finite and non-negative")
    if not np.array_equal(adj, adj.T):
        raise ValueError("adjacency must be symmetric (an undirected graph)")
    links = adj > 0
    np.fill_diagonal(links, False)
    return links


def consensus_weights(adjacency: NDArray[np.float64], rule: WeightRule) -> NDArray[np.float64]:
    """Symmetric, doubly stochastic consensus weight matrix of an undirected graph.

    Parameters
    ----------
    adjacency
        Symmetric ``(n, n)`` adjacency matrix [-]; any positive off-diagonal entry is a link
        (its value is not used), the diagonal is ignored.
    rule
        ``"metropolis"``: ``w_ij = 1 / (1 + max(d_i, d_j))`` on each link ``ij``.
        ``"max_degree"``: ``w_ij = 1 / (1 + d_max)`` on each link.
        In both, ``w_ii = 1 - sum_j w_ij`` and ``w_ij = 0`` off the links; ``d_i`` is the degree
        of agent ``i`` and ``d_max`` the largest degree.

    Returns
    -------
    NDArray
        ``(n, n)`` weight matrix ``W`` [-]: symmetric, rows and columns summing to 1, with a
        strictly positive diagonal (so the iteration cannot oscillate).

    Raises
    ------
    ValueError
        If ``adjacency`` is not a square, symmetric, non-negative matrix, or ``rule`` is unknown.
    """
    links = _links(adjacency)
    n = links.shape[0]
    degree = links.sum(axis=1).astype(float)
    if rule == "metropolis":
        pair_max = np.maximum(degree[:, None], degree[None, :])
        w = np.where(links, 1.0 / (1.0 + pair_max), 0.0)
    elif rule == "max_degree":
        d_max = float(degree.max()) if n else 0.0
        w = np.where(links, 1.0 / (1.0 + d_max), 0.0)
    else:
        raise ValueError(f"unknown consensus weight rule {rule!r}")
    w[np.diag_indices(n)] = 1.0 - w.sum(axis=1)
    return w


SPARSE_FROM_AGENTS = 200
"""Above this many agents the iteration multiplies by ``W`` stored sparse (same products,
summed in another order; the shipped scenarios stay on the dense product)."""


@dataclass(frozen=True)
class ConsensusResult:
    """Outcome of an average-consensus run.

    Attributes
    ----------
    estimates
        ``(n, k)`` final estimates: row ``i`` is what agent ``i`` believes the averages of the
        ``k`` quantities are [units of the input values].
    iterations
        Number of updates ``x <- W x`` performed [-].
    converged
        Whether the last update changed every estimate by less than the tolerance.
    """

    estimates: NDArray[np.float64]
    iterations: int
    converged: bool


def average_consensus(
    values: NDArray[np.float64],
    weights: NDArray[np.float64],
    tolerance: float,
    max_iterations: int,
) -> ConsensusResult:
    """Run the average-consensus iteration ``x <- W x`` until it settles.

    Agent ``i`` forms ``x_i <- w_ii x_i + sum_{j in N(i)} w_ij x_j`` from its own value and
    its neighbours' only (``w_ij = 0`` off the links), all agents at once. The iteration stops
    after the first update whose largest change ``max |x_new - x|`` is below ``tolerance``;
    the distance to the true average is then of the order of ``tolerance / (1 - lambda_2)``,
    with ``lambda_2`` the second largest eigenvalue modulus of ``W``.

    Parameters
    ----------
    values
        Initial values, ``(n,)`` for one quantity or ``(n, k)`` for ``k`` quantities at once
        [any unit].
    weights
        ``(n, n)`` consensus weights [-], e.g. from :func:`consensus_weights`.
    tolerance
        Stop when no estimate changes by this much or more in one update [unit of values].
    max_iterations
        Most updates to perform [-]; reaching it without settling gives ``converged=False``
        (not an exception).

    Returns
    -------
    ConsensusResult
        Estimates as an ``(n, k)`` array (``k = 1`` for 1-D input), the number of updates and
        whether the run converged.

    Raises
    ------
    ValueError
        If the shapes disagree, ``tolerance`` is not positive or ``max_iterations < 1``.
    """
    x = np.array(values, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    w = np.asarray(weights, dtype=float)
    if x.ndim != 2 or w.shape != (x.shape[0], x.shape[0]):
        raise ValueError(
            f"values of shape {np.shape(values)} do not match weights of shape {w.shape}"
        )
    if not tolerance > 0:
        raise ValueError(f"tolerance must be positive, got {tolerance}")
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be at least 1, got {max_iterations}")
    step = w
    if x.shape[0] > SPARSE_FROM_AGENTS:  # a large graph: W has a few entries per row
        from scipy import sparse

        step = sparse.csr_array(w)
    for iteration in range(1, max_iterations + 1):
        x_new = step @ x
        change = float(np.max(np.abs(x_new - x))) if x.size else 0.0
        x = x_new
        if change < tolerance:
            return ConsensusResult(estimates=x, iterations=iteration, converged=True)
    return ConsensusResult(estimates=x, iterations=max_iterations, converged=False)
