"""The secondary control of a scenario: consensus on the utilization level, then eq (7).

This module and :mod:`~mgsim.secondary.explicit` read the pydantic scenario; the algorithms
themselves (:mod:`~mgsim.secondary.consensus`, :mod:`~mgsim.secondary.timed`,
:mod:`~mgsim.secondary.power_flow`) take plain arrays.

One update (section III-A, DESIGN.md section 5):

1. agent ``i`` holds ``P_L,i + loss_estimate / n`` (its local load plus an equal share of the
   estimated losses) and ``P_max,i``;
2. average consensus on both over the communication graph gives every agent the averages,
   hence ``K_u,i = avg(P_L)_i / avg(P_max)_i`` (equal to ``(sum P_L + losses) / sum P_max``
   once converged) and ``P_G,i* = K_u,i P_max,i``;
3. a DC power flow with injections ``P_G* - P_L`` and the slack DG's bus as angle reference
   gives ``delta*`` (the slack absorbs the mismatch, i.e. the loss estimate); the voltage
   magnitudes in its products ``V_i V_j b_ij`` are the DGs' ``V_set``;
4. eq (7) turns ``V_set`` and ``delta*`` into the dq voltage references.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.topology import Topology, build_topology
from mgsim.physics.graph import islands
from mgsim.scenario import Scenario
from mgsim.scenario.control import Periodic
from mgsim.scenario.switching import (
    dg_switchings,
    dgs_out_at,
    failed_links_at,
    link_switchings,
    open_lines_at,
    switchings,
)
from mgsim.secondary.ac_power_flow import ac_power_flow
from mgsim.secondary.consensus import average_consensus, consensus_weights
from mgsim.secondary.explicit import ExplicitConsensus
from mgsim.secondary.power_flow import branch_susceptance, dc_power_flow, voltage_references


@dataclass(frozen=True)
class SecondaryUpdate:
    """The references computed by one run of the secondary control.

    Attributes
    ----------
    time
        When the update was computed [s].
    apply_time
        When the new references take effect, ``time + delay`` [s].
    iterations
        Consensus updates performed [-].
    converged
        Whether the consensus settled within its iteration limit.
    K_u
        ``(n_dg,)`` each agent's estimate of the utilization level [-].
    P_ref
        ``(n_dg,)`` generation references ``P_G,i*`` [pu of s_base].
    delta
        ``(n_dg,)`` bus phase-angle references ``delta_i*`` [rad], zero at the slack.
    v_ref_dq
        ``(n_dg, 2)`` bus-voltage references ``(v_od*, v_oq*)`` of eq (7) [pu of the phase peak
        base].
    """

    time: float
    apply_time: float
    iterations: int
    converged: bool
    K_u: NDArray[np.float64]
    P_ref: NDArray[np.float64]
    delta: NDArray[np.float64]
    v_ref_dq: NDArray[np.float64]
    consensus_error: float = 0.0
    """Largest ``|K_u,i - K_u|`` against the exact utilization level of the agent's part of
    the communication graph [-]."""
    K_u_iterations: NDArray[np.float64] | None = None
    """``(M + 1, n_dg)`` each agent's ``K_u`` after each iteration of a consensus explicit in
    time (:mod:`mgsim.secondary.explicit`), its local ratio first; None otherwise [-]."""
    iteration_period: float = 0.0
    """Time between those iterations [s] (0: iterated to convergence at once)."""
    consensus_rate: float = float("nan")
    """Explicit in time: the factor by which the lossless delayed iteration shrinks the
    disagreement per iteration in the long run (>= 1: it does not converge) [-]; nan
    otherwise, or for a history too large to analyse."""


def slack_index(scenario: Scenario) -> int:
    """Index (DG order of :func:`~mgsim.model.topology.build_topology`) of the slack DG.

    Parameters
    ----------
    scenario
        A validated scenario; ``secondary.slack`` is ``"auto"`` or a DG id.

    Returns
    -------
    int
        For ``"auto"``, the DG with the largest ``P_max`` (the first in file order on a tie);
        otherwise the named DG [-].
    """
    slack = scenario.secondary.slack
    ids = [dg.id for dg in scenario.dgs]
    if slack == "auto":
        p_max = [dg.P_max for dg in scenario.dgs]
        return p_max.index(max(p_max))
    if slack not in ids:
        raise ValueError(f"slack DG {slack!r} is not one of {ids}")
    return ids.index(slack)


def _line_impedance(
    scenario: Scenario, topology: Topology
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(r, x = omega L)`` of the scenario's lines [pu of z_base]."""
    z_base = topology.pu.z_base
    r_pu = np.array([ln.r for ln in scenario.lines], dtype=float) / z_base
    x_pu = np.array([topology.pu.omega * ln.L for ln in scenario.lines], dtype=float) / z_base
    return r_pu, x_pu


def _line_susceptance(scenario: Scenario, topology: Topology) -> NDArray[np.float64]:
    """Branch weights of the scenario's lines [pu], with ``x = omega L`` in pu of z_base."""
    r_pu, x_pu = _line_impedance(scenario, topology)
    return branch_susceptance(r_pu, x_pu, scenario.secondary.power_flow.line_model)


class SecondaryController:
    """Secondary control of one scenario, arrays in DG order of ``build_topology``.

    Parameters
    ----------
    scenario
        A validated scenario; its ``secondary`` section sets the consensus weights rule,
        tolerance and iteration limit, the DC line model, the slack, the delay and the loss
        estimate.

    Attributes
    ----------
    topology
        Component order and graphs of the scenario.
    weights
        ``(n_dg, n_dg)`` consensus weights over the communication graph [-].
    p_max
        ``(n_dg,)`` maximum generation ``P_max,i`` [pu of s_base].
    v_set
        ``(n_dg,)`` voltage setpoints ``V*`` [pu of the phase peak base].
    b
        ``(n_lines,)`` DC power-flow branch weights [pu].
    slack
        Index of the slack DG (and bus) [-].
    """

    def __init__(self, scenario: Scenario) -> None:
        self.topology = build_topology(scenario)
        settings = scenario.secondary
        self._step = settings.consensus.step
        self.weights = self._stepped(
            consensus_weights(self.topology.comm_adjacency, settings.consensus.weights)
        )
        self.p_max = np.array([dg.P_max for dg in scenario.dgs], dtype=float)
        self.v_set = np.array([dg.V_set for dg in scenario.dgs], dtype=float)
        self.b = _line_susceptance(scenario, self.topology)
        self._ac = scenario.secondary.power_flow.kind == "ac"
        self._r, self._x = _line_impedance(scenario, self.topology)
        self._scenario = scenario
        self._switching = bool(switchings(scenario))
        self._links = bool(link_switchings(scenario))
        self._dgs = bool(dg_switchings(scenario))
        self._rule = settings.consensus.weights
        self.slack = slack_index(scenario)
        self._tolerance = settings.consensus.tolerance
        self._max_iterations = settings.consensus.max_iterations
        self._delay = settings.delay
        self._loss_estimate = settings.loss_estimate
        self.explicit = ExplicitConsensus.of(scenario, self.topology)
        self._rates: dict[bytes, float] = {}

    def update(self, time: float, p_load: NDArray[np.float64]) -> SecondaryUpdate:
        """Compute new references from the present loads.

        Parameters
        ----------
        time
            When the update runs [s].
        p_load
            ``(n_dg,)`` load setting at the bus of each DG [pu of s_base].

        Returns
        -------
        SecondaryUpdate
            Utilization estimates, generation, angle and dq voltage references, applied at
            ``time + delay``.

        Raises
        ------
        ValueError
            If ``p_load`` has the wrong shape or is not finite.
        """
        n = self.p_max.shape[0]
        load = np.asarray(p_load, dtype=float)
        if load.shape != (n,):
            raise ValueError(f"p_load must have shape ({n},), got {load.shape}")
        if not np.all(np.isfinite(load)):
            raise ValueError("p_load must be finite")
        nobody: frozenset[str] = frozenset()
        tripped, left = dgs_out_at(self._scenario, time) if self._dgs else (nobody, nobody)
        out = np.array([d in tripped for d in self.topology.dg_ids], dtype=bool)
        p_max = np.where(out, 0.0, self.p_max)
        local = np.column_stack((load + self._loss_estimate / n, p_max))
        if left:  # an agent that left takes its load and capacity with it
            gone = np.array([d in left for d in self.topology.dg_ids])
            local[gone] = 0.0
        closed = self._in_service(time)
        island = islands(n, self.topology.line_from[closed], self.topology.line_to[closed])
        weights = self._weights_at(time, left, island)
        est, iterations, converged, path = self._consensus(time, local, weights)
        k_u = _ratio(est[:, 0], est[:, 1])
        exact = _ratio(*(_part_means(local[:, c], weights) for c in (0, 1)))
        p_ref = k_u * p_max
        delta = self._angles(p_ref - load, closed, island, p_max)
        return SecondaryUpdate(
            time=float(time),
            apply_time=float(time) + self._delay,
            iterations=iterations,
            converged=converged,
            K_u=k_u,
            P_ref=p_ref,
            delta=delta,
            v_ref_dq=voltage_references(self.v_set, delta),
            consensus_error=float(np.max(np.abs(k_u - exact))) if n else 0.0,
            K_u_iterations=None if path is None else _ratio(path[..., 0], path[..., 1]),
            iteration_period=0.0 if self.explicit is None else self.explicit.period,
            consensus_rate=self._rate(weights),
        )

    def _rate(self, weights: NDArray[np.float64]) -> float:
        """The timed consensus's lossless convergence factor on ``weights``, once per set of
        weights (nan when not explicit in time)."""
        if self.explicit is None:
            return float("nan")
        key = weights.tobytes()
        if key not in self._rates:
            self._rates[key] = self.explicit.rate(weights)
        return self._rates[key]

    def _consensus(
        self, time: float, local: NDArray[np.float64], weights: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], int, bool, NDArray[np.float64] | None]:
        """Estimates, iterations, convergence and (explicit in time) the trajectory."""
        if self.explicit is None:
            result = average_consensus(local, weights, self._tolerance, self._max_iterations)
            return result.estimates, result.iterations, result.converged, None
        timed = self.explicit.run(time, local, weights)
        return timed.estimates, self.explicit.iterations, timed.converged, timed.trajectory

    def _angles(
        self,
        injection: NDArray[np.float64],
        closed: NDArray[np.bool_],
        island: NDArray[np.intp],
        p_max: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """The power flow (DC, or AC with ``kind: ac``) of each island on its lines in
        service, each with its own slack:
        the scenario's when it is in the island and in service, else the island's largest DG
        in service."""
        delta = np.zeros(len(injection))
        f, t = self.topology.line_from[closed], self.topology.line_to[closed]
        b = self.b[closed]
        for part in np.unique(island):
            buses = np.flatnonzero(island == part)
            local = {int(k): i for i, k in enumerate(buses)}
            inside = np.isin(f, buses)
            slack = self.slack if self.slack in local and p_max[self.slack] > 0 else None
            if slack is None:
                slack = int(buses[np.argmax(p_max[buses])])
            ends = (
                np.array([local[int(k)] for k in f[inside]], dtype=np.intp),
                np.array([local[int(k)] for k in t[inside]], dtype=np.intp),
            )
            if self._ac:
                r, x = self._r[closed][inside], self._x[closed][inside]
                delta[buses] = ac_power_flow(
                    injection[buses], *ends, r, x, local[slack], self.v_set[buses]
                )
            else:
                delta[buses] = dc_power_flow(
                    injection[buses], *ends, b[inside], local[slack], v_mag=self.v_set[buses]
                )
        return delta

    def _weights_at(
        self,
        time: float,
        left: frozenset[str] = frozenset(),
        island: NDArray[np.intp] | None = None,
    ) -> NDArray[np.float64]:
        """The consensus weights of the communication graph at ``time`` [s]: the failed links,
        the links of the agents that ``left`` and the links between islands (``island``: the
        island of each DG) left out; a graph split in parts reaches consensus in each part."""
        split = island is not None and len(np.unique(island)) > 1
        if not self._links and not left and not split:
            return self.weights
        adjacency = self.topology.comm_adjacency.copy()
        index = {d: k for k, d in enumerate(self.topology.dg_ids)}
        failed = failed_links_at(self._scenario, time) if self._links else frozenset()
        for link in failed:
            i, j = (index[d] for d in link.split("-"))
            adjacency[i, j] = adjacency[j, i] = 0.0
        for dg in left:
            adjacency[index[dg], :] = adjacency[:, index[dg]] = 0.0
        if split and island is not None:  # each island's agents agree among themselves
            adjacency *= island[:, None] == island[None, :]
        return self._stepped(consensus_weights(adjacency, self._rule))

    def _stepped(self, weights: NDArray[np.float64]) -> NDArray[np.float64]:
        """``I - step (I - W)``: the weights with the consensus step size applied."""
        if self._step == 1.0:
            return weights
        out: NDArray[np.float64] = self._step * weights
        out[np.diag_indices_from(out)] += 1.0 - self._step
        return out

    def _in_service(self, time: float) -> NDArray[np.bool_]:
        """Which lines are in service at ``time`` [s]: the power flow runs on the network
        that is there (tripped lines left out)."""
        out = open_lines_at(self._scenario, time) if self._switching else frozenset()
        return np.array([ident not in out for ident in self.topology.line_ids], dtype=bool)


def _ratio(num: NDArray[np.float64], den: NDArray[np.float64]) -> NDArray[np.float64]:
    """``num / den`` where ``den > 0``, else 0 (an agent without capacity) [-]."""
    out: NDArray[np.float64] = np.divide(num, den, out=np.zeros(np.shape(num)), where=den > 0)
    return out


def _part_means(values: NDArray[np.float64], weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each agent's mean of ``values`` over its connected part of the graph of ``weights``:
    what an exact average consensus gives it."""
    n = len(values)
    rows, cols = np.nonzero(weights > 0)
    part = islands(n, rows.astype(np.intp), cols.astype(np.intp))
    sums = np.bincount(part, weights=values, minlength=n)
    counts = np.bincount(part, minlength=n)
    out: NDArray[np.float64] = sums[part] / counts[part]
    return out


def update_times(scenario: Scenario) -> NDArray[np.float64]:
    """When the secondary control runs, always including ``t = 0`` (the initial references).

    Parameters
    ----------
    scenario
        A validated scenario.

    Returns
    -------
    NDArray
        Sorted, unique times [s]. ``on_events``: 0 and every event time (a load step's time,
        a load ramp's start and end) below the horizon. ``periodic``: ``0, T, 2T, ...``
        strictly below the horizon (a multiple within ``1e-9 T`` of the horizon counts as
        the horizon), and nothing else.
    """
    horizon = scenario.simulation.horizon
    update = scenario.secondary.update
    if isinstance(update, Periodic):
        count = max(1, math.ceil(horizon / update.period - 1e-9))
        return np.arange(count, dtype=float) * update.period
    times = [0.0]
    for event in scenario.events:
        times.extend(event.span())
    return np.unique(np.array([t for t in times if t < horizon], dtype=float))
