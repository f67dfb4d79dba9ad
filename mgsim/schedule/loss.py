"""Packet loss on the primary consensus term, drawn once and compiled to loss switches.

Each control sample every DG sends its voltage error (and, for 'analytic', its rate) to each
neighbour; every direction of every link with a loss model (``communication.edges[].loss``,
else ``communication.loss``) draws whether that sample's message arrives
(:func:`mgsim.physics.packet_loss.delivered`, one chain per direction). The draws come from
``SeedSequence(communication.seed, spawn_key=(0,))``, directions in sorted order of their
names. A :class:`~mgsim.schedule.network.LossSwitch` marks every sample where the set of
lost messages changes, so a run with rare losses keeps long segments on cached maps.
"""

from __future__ import annotations

import numpy as np

from mgsim.physics.packet_loss import LossChains, delivered
from mgsim.scenario.delays import lossy_directions
from mgsim.scenario.impairments import Bernoulli, GilbertElliott, chain_parameters
from mgsim.scenario.scenario import Scenario
from mgsim.schedule.network import LossSwitch


def _chains(models: list[Bernoulli | GilbertElliott]) -> LossChains:
    p = np.array([chain_parameters(m) for m in models], dtype=float).reshape(-1, 4)
    return LossChains(p[:, 0], p[:, 1], p[:, 2], p[:, 3])


def primary_losses(sc: Scenario, n_samples: int) -> list[LossSwitch]:
    """The loss switches of samples ``0 .. n_samples - 1`` (none without a loss model)."""
    directions = lossy_directions(sc)
    if not directions or n_samples < 1:
        return []
    names = list(directions)
    rng = np.random.default_rng(np.random.SeedSequence(sc.communication.seed, spawn_key=(0,)))
    lost = ~delivered(_chains(list(directions.values())), n_samples, rng)
    changed = np.flatnonzero(np.any(lost[1:] != lost[:-1], axis=1)) + 1
    starts = ([0] if lost[0].any() else []) + changed.tolist()
    return [
        LossSwitch(int(k), frozenset(n for n, gone in zip(names, lost[k], strict=True) if gone))
        for k in starts
    ]
