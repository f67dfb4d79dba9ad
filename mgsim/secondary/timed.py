"""Average consensus explicit in time: a fixed number of iterations with delayed, lossy links.

Agent ``i`` updates once per iteration period from the newest message of each neighbour:

    x_i(m+1) = x_i(m) + sum_j w_ij (x_j(s_ij) - x_i(s_ij))

``s_ij`` is the iteration the message was sent at (its time stamp): ``m - d_ij`` on a link
that delays its messages by ``d_ij`` iterations and loses none. The agent compares the
neighbour's value with its own value of the same age, so with symmetric weights and delays
every term has its opposite and the average is kept exactly (Olfati-Saber and Murray's
symmetric-delay form); a uniform delay ``d`` gives each mode of ``I - W`` (eigenvalue
``mu``) the recursion ``y(m+1) = y(m) - mu y(m-d)``, stable iff
``0 < mu < 2 cos(d pi / (2d + 1))`` (Levin and May, 1976).

A lost message leaves the receiver with the last one it got (``hold``: the stamp stays) or
without the neighbour's term for that iteration (``drop``). Until a link's first message
arrives the term is absent. Losses break the symmetry: the average then moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.graph import islands


@dataclass(frozen=True)
class TimedConsensus:
    """The outcome of a timed consensus.

    Attributes
    ----------
    estimates
        ``(n, k)`` every agent's values after the last iteration [unit of the inputs].
    trajectory
        ``(M + 1, n, k)`` the values after each iteration, the inputs first.
    converged
        Whether the last iteration changed every value by less than the tolerance.
    """

    estimates: NDArray[np.float64]
    trajectory: NDArray[np.float64]
    converged: bool


def directed_links(weights: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Receivers and senders ``(i, j)`` of every directed link (``w_ij > 0``, ``i != j``),
    in row-major order."""
    w = np.asarray(weights, dtype=float)
    mask = w > 0
    np.fill_diagonal(mask, False)
    rx, tx = np.nonzero(mask)
    return rx.astype(np.intp), tx.astype(np.intp)


def timed_consensus(
    values: NDArray[np.float64],
    weights: NDArray[np.float64],
    iterations: int,
    delay: NDArray[np.int64] | None = None,
    delivered: NDArray[np.bool_] | None = None,
    hold: bool = True,
    tolerance: float = 1e-10,
) -> TimedConsensus:
    """Run ``iterations`` updates of the symmetric-delay consensus.

    Parameters
    ----------
    values
        Initial values, ``(n,)`` or ``(n, k)`` [any unit].
    weights
        ``(n, n)`` consensus weights [-] (off-diagonal entries used; see the module text).
    iterations
        Updates to perform, ``M >= 0`` [-].
    delay
        ``(n, n)`` delay of the messages from ``j`` to ``i`` in iterations [-]; None: none.
    delivered
        ``(M, E)`` whether the message sent at iteration ``s`` on directed link ``e`` (the
        order of :func:`directed_links`) arrives; None: every message arrives.
    hold
        On a lost message keep using the last one received (True) or drop the term (False).
    tolerance
        ``converged`` when the last update changed no value by this much [unit of values].

    Returns
    -------
    TimedConsensus
        Final values, the values after every iteration, and whether the last change was small.
    """
    x0 = np.array(values, dtype=float)
    x0 = x0[:, None] if x0.ndim == 1 else x0
    w = np.asarray(weights, dtype=float)
    rx, tx = directed_links(w)
    gain = w[rx, tx][:, None]
    lag = np.zeros(len(rx), np.int64) if delay is None else np.asarray(delay)[rx, tx]
    history = np.empty((iterations + 1, *x0.shape))
    history[0] = x0
    stamp = np.full(len(rx), -1, dtype=np.int64)
    change = 0.0
    for m in range(iterations):
        sent = m - lag
        arrived = sent >= 0
        if delivered is not None:
            arrived &= delivered[np.maximum(sent, 0), np.arange(len(rx))]
        stamp = np.where(arrived, sent, stamp if hold else -1)
        on = stamp >= 0
        terms = gain[on] * (history[stamp[on], tx[on]] - history[stamp[on], rx[on]])
        step = np.zeros_like(x0)
        np.add.at(step, rx[on], terms)
        history[m + 1] = history[m] + step
        change = float(np.max(np.abs(step))) if step.size else 0.0
    return TimedConsensus(
        estimates=history[-1], trajectory=history, converged=iterations > 0 and change < tolerance
    )


MAX_RATE_STATES = 600
"""Largest history state (agents times the longest delay plus one) whose rate is computed."""


def iteration_matrix(weights: NDArray[np.float64], delay: NDArray[np.int64]) -> NDArray[np.float64]:
    """The lossless delayed iteration as one linear map on the history
    ``[x(m); x(m-1); ...; x(m-D)]`` (``D`` the longest delay), shape ``(n (D+1),) * 2``."""
    w = np.asarray(weights, dtype=float)
    n = w.shape[0]
    rx, tx = directed_links(w)
    lag = np.asarray(delay)[rx, tx] if len(rx) else np.zeros(0, np.int64)
    depth = int(lag.max()) + 1 if lag.size else 1
    M = np.zeros((n * depth, n * depth))
    M[:n, :n] = np.eye(n)
    for i, j, d in zip(rx, tx, lag, strict=True):
        M[i, d * n + j] += w[i, j]
        M[i, d * n + i] -= w[i, j]
    M[n:, : n * (depth - 1)] = np.eye(n * (depth - 1))
    return M


def disagreement_rate(weights: NDArray[np.float64], delay: NDArray[np.int64]) -> float:
    """Largest ``|z|`` of the lossless delayed iteration once the consensus modes are left
    out: the factor by which the disagreement shrinks per iteration in the long run (at or
    above 1: it does not converge). One consensus mode per connected part of the graph
    (eigenvalue 1) is removed. nan when the history state exceeds :data:`MAX_RATE_STATES`.
    """
    w = np.asarray(weights, dtype=float)
    M = iteration_matrix(w, delay)
    if M.shape[0] > MAX_RATE_STATES:
        return float("nan")
    rows, cols = np.nonzero(w > 0)
    parts = len(np.unique(islands(w.shape[0], rows.astype(np.intp), cols.astype(np.intp))))
    z = np.linalg.eigvals(M)
    rest = np.sort(np.abs(z[np.argsort(np.abs(z - 1.0))[parts:]]))
    return float(rest[-1]) if rest.size else 0.0
