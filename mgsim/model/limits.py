"""The inverter limits of a scenario as arrays: current and voltage magnitudes per DG."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.per_unit import PerUnit
from mgsim.scenario.scenario import Scenario


@dataclass(frozen=True)
class Limits:
    """Per DG, in DG order: the largest current reference magnitude [A] and the largest
    inverter voltage magnitude [V] (dq, phase peak; ``inf``: no limit)."""

    current: NDArray[np.float64]
    voltage: NDArray[np.float64]


def build_limits(sc: Scenario, pu: PerUnit) -> Limits | None:
    """The limits of ``sc``'s DGs (``dgs[].limits``, in pu of I_base and V_base), or None
    when no DG has one."""
    current = np.full(len(sc.dgs), np.inf)
    voltage = np.full(len(sc.dgs), np.inf)
    for i, dg in enumerate(sc.dgs):
        if dg.limits is not None:
            if dg.limits.current is not None:
                current[i] = dg.limits.current * pu.i_base
            if dg.limits.voltage is not None:
                voltage[i] = dg.limits.voltage * pu.v_base
    if np.all(np.isinf(current)) and np.all(np.isinf(voltage)):
        return None
    return Limits(current, voltage)
