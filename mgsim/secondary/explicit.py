"""The secondary consensus of a scenario explicit in time: its links' delays, losses and draws.

Reads ``secondary.consensus`` (iteration period, delays, loss, per-link settings) and
``communication.seed``, and runs :func:`mgsim.secondary.timed.timed_consensus` for one update.
The draws of the update that starts at ``t`` come from :func:`secondary_stream` (``seed``, and
``t`` in ns as its spawn key): a run's losses do not depend on the order its updates are
computed in, nor on the executor, and never share a stream with the primary term's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.topology import Topology
from mgsim.physics.packet_loss import LossChains, delivered
from mgsim.scenario import Scenario
from mgsim.scenario.consensus_timing import delay_iterations, iteration_count, secondary_links
from mgsim.scenario.impairments import chain_parameters
from mgsim.secondary.timed import (
    TimedConsensus,
    directed_links,
    disagreement_rate,
    timed_consensus,
)


def secondary_stream(seed: int, time: float) -> np.random.SeedSequence:
    """The seed sequence of the secondary update that starts at ``time`` [s]: ``seed`` with
    spawn key ``(1, time in ns)`` (the primary term's losses draw from key ``(0,)``)."""
    return np.random.SeedSequence(seed, spawn_key=(1, round(time * 1e9)))


@dataclass(frozen=True)
class ExplicitConsensus:
    """The timed secondary consensus of one scenario, arrays in DG order.

    Attributes
    ----------
    period
        Iteration period [s].
    iterations
        Iterations of every update, ``floor(secondary.delay / period)`` [-].
    delay
        ``(n, n)`` delay of the messages from ``j`` to ``i`` [iterations].
    chain
        ``(n, n, 4)`` loss chain ``(p_gb, p_bg, loss_good, loss_bad)`` of each directed pair.
    lossy
        Whether any link loses packets.
    hold
        A lost message is replaced by the last one received (else its term is dropped).
    seed
        ``communication.seed``.
    tolerance
        The consensus tolerance: ``converged`` when the last iteration moved less [pu].
    """

    period: float
    iterations: int
    delay: NDArray[np.int64]
    chain: NDArray[np.float64]
    lossy: bool
    hold: bool
    seed: int
    tolerance: float

    @classmethod
    def of(cls, sc: Scenario, topology: Topology) -> ExplicitConsensus | None:
        """The timed consensus of ``sc``, or None when it is iterated to convergence."""
        cons = sc.secondary.consensus
        if cons.iteration_period is None:
            return None
        n = len(topology.dg_ids)
        index = {d: k for k, d in enumerate(topology.dg_ids)}
        delay = np.zeros((n, n), dtype=np.int64)
        chain = np.tile(np.array(chain_parameters(None)), (n, n, 1))
        for name, (seconds, loss) in secondary_links(sc).items():
            i, j = (index[d] for d in name.split("-"))
            delay[i, j] = delay[j, i] = delay_iterations(seconds, cons.iteration_period)
            chain[i, j] = chain[j, i] = chain_parameters(loss)
        return cls(
            period=cons.iteration_period,
            iterations=iteration_count(sc),
            delay=delay,
            chain=chain,
            lossy=bool(np.any(chain[..., 2:] > 0)),
            hold=cons.on_loss == "hold",
            seed=sc.communication.seed,
            tolerance=cons.tolerance,
        )

    def run(
        self, time: float, values: NDArray[np.float64], weights: NDArray[np.float64]
    ) -> TimedConsensus:
        """The consensus of the update that starts at ``time`` [s] on ``weights``."""
        arrives = None
        if self.lossy:
            rx, tx = directed_links(weights)
            p = self.chain[rx, tx]
            chains = LossChains(p[:, 0], p[:, 1], p[:, 2], p[:, 3])
            rng = np.random.default_rng(secondary_stream(self.seed, time))
            arrives = delivered(chains, self.iterations, rng)
        return timed_consensus(
            values, weights, self.iterations, self.delay, arrives, self.hold, self.tolerance
        )

    def rate(self, weights: NDArray[np.float64]) -> float:
        """Per iteration, the factor by which the disagreement shrinks in the long run without
        losses on ``weights`` (:func:`mgsim.secondary.timed.disagreement_rate`; >= 1: it
        does not converge)."""
        return disagreement_rate(weights, self.delay)
