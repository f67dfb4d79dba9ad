"""Protection: relays that watch a run's sampled measurements and report when they would
operate (IEC 60255-151 overcurrent curves on lines, voltage ride-through bands of DGs).

:func:`protection_scan` builds the scan of a scenario's relays; feed it the samples in order
(:meth:`ProtectionScan.advance`), then read :meth:`ProtectionScan.trips`.
"""

from __future__ import annotations

import numpy as np

from mgsim.model.topology import Topology
from mgsim.physics.pll import Pll, pll_gains
from mgsim.protection.elements import Element, build_elements
from mgsim.protection.scan import Margin, ProtectionScan, Trip, nearest_margin
from mgsim.scenario.protection import FrequencyRideThrough
from mgsim.scenario.scenario import Scenario

__all__ = ["Element", "Margin", "ProtectionScan", "Trip", "nearest_margin", "protection_scan"]


def protection_scan(sc: Scenario, topo: Topology, T_s: float) -> ProtectionScan:
    """The scan of the relays of ``sc`` (none: a scan that reports nothing); ``T_s`` [s].
    Frequency elements read the bus PLLs of ``metrics.pll``."""
    dg_bus = np.arange(len(topo.dg_ids), dtype=np.intp)  # bus_ids[k] is the bus of DG k
    pll = None
    if any(isinstance(r, FrequencyRideThrough) for r in sc.protection.relays):
        settings = sc.metrics.pll
        pll = Pll(*pll_gains(settings.bandwidth, settings.damping), T_s, sc.base.f_nominal)
    return ProtectionScan(build_elements(sc, topo), T_s, dg_bus, pll)
