"""Packet loss of directed communication links: Bernoulli and Gilbert-Elliott draws.

Both models are one two-state Markov chain per directed link, advanced once per packet: in
the good state a packet is lost with probability ``loss_good``, in the bad state with
``loss_bad``; the chain goes good -> bad with ``p_gb`` and bad -> good with ``p_bg``.
Bernoulli loss with probability ``p`` is the chain that stays good and loses with ``p``.
Each chain starts in its stationary distribution, so the loss rate does not drift.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class LossChains:
    """The loss chains of ``E`` directed links, one entry per link [-].

    Attributes
    ----------
    p_gb, p_bg
        ``(E,)`` probabilities of going good -> bad and bad -> good per packet.
    loss_good, loss_bad
        ``(E,)`` loss probabilities in the good and the bad state.
    """

    p_gb: NDArray[np.float64]
    p_bg: NDArray[np.float64]
    loss_good: NDArray[np.float64]
    loss_bad: NDArray[np.float64]

    @classmethod
    def bernoulli(cls, p: NDArray[np.float64]) -> LossChains:
        """Independent losses with probability ``p`` [-] per link."""
        p = np.asarray(p, dtype=float)
        return cls(np.zeros_like(p), np.ones_like(p), p, p.copy())

    def stationary_bad(self) -> NDArray[np.float64]:
        """Long-run probability of the bad state per link [-]."""
        total = self.p_gb + self.p_bg
        out: NDArray[np.float64] = np.divide(
            self.p_gb, total, out=np.zeros_like(total), where=total > 0
        )
        return out


def delivered(chains: LossChains, packets: int, rng: np.random.Generator) -> NDArray[np.bool_]:
    """Which of ``packets`` consecutive packets of every link arrive.

    Parameters
    ----------
    chains
        The loss chains of ``E`` links.
    packets
        Packets per link [-].
    rng
        Source of the draws: one uniform per link for the initial state, then two per
        packet and link (loss, then transition), in that order.

    Returns
    -------
    NDArray
        ``(packets, E)``: True where the packet arrives.
    """
    n_links = chains.p_gb.shape[0]
    bad = rng.random(n_links) < chains.stationary_bad()
    draws = rng.random((packets, n_links, 2))
    if not np.any(bad) and not np.any(chains.p_gb > 0):  # never leaves the good state
        return draws[:, :, 0] >= chains.loss_good
    out = np.empty((packets, n_links), dtype=bool)
    for s in range(packets):
        lost = draws[s, :, 0] < np.where(bad, chains.loss_bad, chains.loss_good)
        out[s] = ~lost
        bad = np.where(bad, draws[s, :, 1] >= chains.p_bg, draws[s, :, 1] < chains.p_gb)
    return out
