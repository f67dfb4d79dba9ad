"""Which engine a scenario runs on (``simulation.engine``), from its sizes alone."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario

SPARSE_FROM_STATES = 2000
"""``simulation.engine: auto`` takes the sparse engine from this many plant states up."""

SHARED_NUMBERS_FROM_STATES = 500
"""From this many plant states up, a dense model's control law and operating point are
computed with sparse matrices too, so the dense and the sparse engine see the same numbers
to the last bit (below, numpy alone: a run does not pay scipy.sparse's import)."""


def plant_state_count(sc: Scenario) -> int:
    """Plant states: a dq pair per filter inductor, bus capacitor and line [-]."""
    return 2 * (len(sc.dgs) + len(sc.buses) + len(sc.lines))


def constant_power_buses(sc: Scenario) -> list[str]:
    """Ids of the buses with a constant-power load (the per-sample path's)."""
    return [b.id for b in sc.buses if b.load is not None and b.load.model == "constant_power"]


def sparse_limits(sc: Scenario) -> list[tuple[tuple[str | int, ...], str]]:
    """What keeps a scenario off the sparse engine: ``(location, reason)`` pairs."""
    sim = sc.simulation
    out: list[tuple[tuple[str | int, ...], str]] = []
    cpl = constant_power_buses(sc)
    if cpl:
        out.append(((), f"constant-power loads (at {', '.join(cpl)}) need the per-sample path"))
    if sim.control == "continuous":
        out.append((("simulation", "control"), "continuous control runs on the dense engine"))
    if sim.hold != "rotating_frame":
        out.append((("simulation", "hold"), "the stationary-frame hold runs on the dense engine"))
    if any(dg.source == "synchronous_generator" for dg in sc.dgs):
        out.append(((), "gensets run on the dense engine's genset path"))
    if sc.metrics.between_samples is True:
        out.append(
            (("metrics", "between_samples"), "the peaks between samples need the dense maps")
        )
    return out


def uses_sparse_engine(sc: Scenario) -> bool:
    """Whether the run takes the sparse engine: ``engine: sparse``, or ``auto`` from
    :data:`SPARSE_FROM_STATES` plant states up where nothing keeps it off."""
    engine = sc.simulation.engine
    if engine == "sparse":
        return True
    if engine == "dense":
        return False
    return plant_state_count(sc) >= SPARSE_FROM_STATES and not sparse_limits(sc)
