"""The rules of the inverter limiters (``dgs[].limits``): where they are modelled.

A limiter makes the control law piecewise linear; the engine runs it on the per-sample
limited path (:mod:`mgsim.engine.limited`). It covers the FBL law (any ``di_ref_dt``) and
the PI, alone or in controller groups, with link delays and packet loss, with sampled
control; with constant-power loads the per-sample path of :mod:`mgsim.engine.nonlinear`,
on the sparse engine :mod:`mgsim.engine.sparse`, applies the limited law at each sample.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

from mgsim.scenario.base import Loc

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario


def limited_dgs(sc: Scenario) -> list[int]:
    """Indices of the DGs with a current or a voltage limit."""
    return [
        i
        for i, dg in enumerate(sc.dgs)
        if dg.limits is not None and (dg.limits.current or dg.limits.voltage)
    ]


def limit_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Limits where the limited path does not run yet, each located at the first limit."""
    limited = limited_dgs(sc)
    if not limited:
        return
    loc: Loc = ("dgs", limited[0], "limits")
    reasons = [
        (sc.simulation.control == "continuous", "continuous control (use 'sampled')"),
    ]
    for applies, what in reasons:
        if applies:
            yield loc, f"inverter limits are not modelled with {what} yet"
