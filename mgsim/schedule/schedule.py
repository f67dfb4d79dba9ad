"""The schedule of a run: the sample grid, the compiled events and the segments.

One :class:`Schedule` owns the control sample time ``T_s``, the rounding of times to
samples, the changes every event compiles to, the samples from which secondary references
apply, the breakpoints where the closed loop changes, and the segments between them.
``--t-end`` shortens the scenario before its schedule is built
(:func:`mgsim.schedule.truncate.with_horizon`, each event kind cutting itself).
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from mgsim.scenario.scenario import Scenario
from mgsim.schedule.compile import Change, LoadChange, compile_event, sample_index
from mgsim.schedule.loss import primary_losses
from mgsim.schedule.network import (
    SWITCHES,
    NetworkState,
    Switch,
)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StateReset:
    """Values written into the state on entry to a segment (e.g. a tripped line's current).

    Attributes
    ----------
    indices
        State indices (from the :class:`~mgsim.model.layout.StateLayout`).
    values
        New values [SI].
    reason
        What the reset models, for reports.
    """

    indices: NDArray[np.intp]
    values: Array
    reason: str = ""


@dataclass(frozen=True)
class Segment:
    """Samples ``first .. last`` over which one system is in effect.

    The segment advances the state from sample ``first`` to sample ``last`` (``last`` is the
    next segment's ``first``). The system in effect is the model's at sample ``first`` (the
    loads, references and laws there, or the ramp family when ``ramp``): the model gives its
    maps and says which path it needs (:meth:`mgsim.assembly.Model.per_sample`).

    Attributes
    ----------
    first, last
        Sample indices.
    ramp
        Whether a load varies sample by sample (the linear path's Chebyshev family).
    reset
        State reset applied on entry, or None.
    network
        The switched parts in effect over the segment: lines out, faults on, links down.
    """

    first: int
    last: int
    ramp: bool = False
    reset: StateReset | None = None
    network: NetworkState = field(default_factory=NetworkState)


@dataclass(frozen=True)
class Schedule:
    """The sample grid and what happens on it.

    Attributes
    ----------
    T_s
        Control sample time [s].
    n_samples
        Samples of the run: it covers ``t_0 = 0 ... t_N`` with ``N = round(horizon / T_s)``.
    changes
        What the events change, on the grid.
    apply_k
        Sorted samples from which each secondary update's references apply (set by the
        assembly once the updates are known, :meth:`with_updates`).
    resets
        State resets by the sample they apply on.
    event_starts
        When each event starts [s] (the metrics' event windows open there).
    """

    T_s: float
    n_samples: int
    changes: tuple[Change, ...]
    apply_k: NDArray[np.int64] = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    resets: tuple[tuple[int, StateReset], ...] = ()
    event_starts: tuple[float, ...] = ()

    @property
    def horizon(self) -> float:
        """End of the run [s]: the time of the last sample."""
        return self.n_samples * self.T_s

    def sample(self, t: float) -> int:
        """The sample on which time ``t`` [s] falls (nearest sample)."""
        return sample_index(t, self.T_s)

    def time(self, k: int | NDArray[np.int64]) -> float | Array:
        """The time [s] of sample(s) ``k``."""
        out: float | Array = np.asarray(k, dtype=np.float64) * self.T_s
        return out

    def with_updates(self, apply_times: Sequence[float]) -> Schedule:
        """This schedule with the secondary updates applying at ``apply_times`` [s]."""
        apply_k = np.array([self.sample(t) for t in apply_times], dtype=np.int64)
        return dataclasses.replace(self, apply_k=apply_k)

    def breakpoints(self) -> list[int]:
        """Samples where the closed-loop map changes: 0, the end, every change and reset,
        and every reference update (inside the run)."""
        pts = {0, self.n_samples}
        for c in self.changes:
            pts.update(k for k in c.breakpoints if k < self.n_samples)
        pts.update(int(k) for k in self.apply_k if 0 < k < self.n_samples)
        pts.update(k for k, _ in self.resets if 0 < k < self.n_samples)
        return sorted(pts)

    def switches(self, kind: type[S] | tuple[type[S], ...]) -> list[S]:
        """The switches of class ``kind`` (:mod:`mgsim.schedule.network`), in sample order."""
        return sorted((c for c in self.changes if isinstance(c, kind)), key=_at)

    def network(self, k: int) -> NetworkState:
        """The switched parts in effect at sample ``k`` (every switch up to it applied)."""
        cuts, states = self._networks
        return states[bisect.bisect_right(cuts, k)]

    @functools.cached_property
    def _networks(self) -> tuple[list[int], list[NetworkState]]:
        """The samples where the network changes and the state before the first and after
        each (folded once: a run with packet loss has a switch on many samples)."""
        cuts: list[int] = []
        states = [NetworkState()]
        for c in self.switches(SWITCHES):
            if cuts and cuts[-1] == c.k:
                states[-1] = c.apply(states[-1])
            else:
                cuts.append(c.k)
                states.append(c.apply(states[-1]))
        return cuts, states

    def changes_network(self) -> bool:
        """Whether lines, faults, links or DGs switch during the run."""
        return bool(self.switches(SWITCHES))

    def _ramping(self, k0: int, k1: int) -> bool:
        """Whether a load takes more than one value over samples ``k0 .. k1 - 1``."""
        return k1 - k0 > 1 and any(
            c.k0 <= k0 < c.k1 and c.P0 is not None and c.P0 != c.P1 for c in self._load_changes
        )

    @functools.cached_property
    def _load_changes(self) -> list[LoadChange]:
        """The load changes alone (a run with packet loss has many other changes)."""
        return [c for c in self.changes if isinstance(c, LoadChange)]

    def segments(self) -> list[Segment]:
        """The segments between consecutive breakpoints, in order."""
        resets = dict(self.resets)
        return [
            Segment(k0, k1, self._ramping(k0, k1), resets.get(k0), self.network(k0))
            for k0, k1 in itertools.pairwise(self.breakpoints())
        ]


S = TypeVar("S", bound=Switch)


def _at(c: Switch) -> int:
    return c.k


def build_schedule(sc: Scenario) -> Schedule:
    """Compile a validated scenario's events to its schedule (without secondary updates)."""
    T_s = sc.simulation.T_s
    changes: list[Change] = []
    for event in sc.events:
        changes.extend(compile_event(event, lambda t: sample_index(t, T_s)))
    n_samples = sample_index(sc.simulation.horizon, T_s)
    changes.extend(primary_losses(sc, n_samples))
    return Schedule(
        T_s,
        n_samples,
        tuple(changes),
        event_starts=tuple(e.start_time for e in sc.events),
    )
