"""Graphs of the network: the bus-line incidence matrix, the communication graph, and
whether a graph is connected."""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray


def incidence_matrix(
    n_nodes: int, from_idx: NDArray[np.intp], to_idx: NDArray[np.intp]
) -> NDArray[np.float64]:
    """Node-by-branch incidence matrix ``E`` with ``E[from, k] = +1`` and ``E[to, k] = -1``.

    ``E @ i_branch`` is the net current leaving each node through the branches, and
    ``E.T @ v_node`` the voltage drop ``v_from - v_to`` along each branch.
    """
    m = len(from_idx)
    e = np.zeros((n_nodes, m))
    e[from_idx, np.arange(m)] = 1.0
    e[to_idx, np.arange(m)] = -1.0
    return e


def weighted_adjacency(
    n_nodes: int,
    a_idx: NDArray[np.intp],
    b_idx: NDArray[np.intp],
    weights: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Symmetric adjacency matrix of an undirected graph with the given edge weights."""
    adj = np.zeros((n_nodes, n_nodes))
    adj[a_idx, b_idx] = weights
    adj[b_idx, a_idx] = weights
    return adj


def laplacian(adjacency: NDArray[np.float64]) -> NDArray[np.float64]:
    """Graph Laplacian ``L = diag(A 1) - A``."""
    out: NDArray[np.float64] = np.diag(adjacency.sum(axis=1)) - adjacency
    return out


N = TypeVar("N", bound=Hashable)


def is_connected(nodes: set[N], edges: Iterable[tuple[N, N]]) -> bool:
    """Whether every node is reached from every other over ``edges`` (depth-first, linear in
    nodes and edges; edges to nodes outside ``nodes`` are ignored; an empty graph is
    connected)."""
    if not nodes:
        return True
    adjacency: dict[N, set[N]] = {n: set() for n in nodes}
    for a, b in edges:
        if a in adjacency and b in adjacency:
            adjacency[a].add(b)
            adjacency[b].add(a)
    start = next(iter(nodes))
    seen = {start}
    stack = [start]
    while stack:
        for nxt in adjacency[stack.pop()] - seen:
            seen.add(nxt)
            stack.append(nxt)
    return seen == nodes


def islands(n: int, line_from: NDArray[np.intp], line_to: NDArray[np.intp]) -> NDArray[np.intp]:
    """The island of each of ``n`` buses joined by the lines ``line_from -> line_to``: the
    smallest bus index of its connected part."""
    part = np.arange(n)

    def root(k: int) -> int:
        while part[k] != k:
            part[k] = part[part[k]]
            k = int(part[k])
        return k

    for a, b in zip(line_from.tolist(), line_to.tolist(), strict=True):
        ra, rb = root(a), root(b)
        part[max(ra, rb)] = min(ra, rb)
    out: NDArray[np.intp] = np.array([root(k) for k in range(n)], dtype=np.intp)
    return out
