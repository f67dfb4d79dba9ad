"""The sparse path of a model: :class:`SparsePath` steps the closed loop through the
schedule's segments with :func:`mgsim.engine.sparse.step`, one sample at a time, each constant
setting's samples as deviations from its operating point
(:func:`mgsim.engine.equilibrium.operating_point`), so a run at rest stays there exactly and
every engine rests at the same point."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.equilibrium import operating_point
from mgsim.engine.sparse import SampleSystem, SparseModelTerms, step
from mgsim.schedule import Segment

Array = NDArray[np.float64]


def _with_rest(model: Model, terms: SparseModelTerms, system: SampleSystem, k: int) -> SampleSystem:
    """``system`` (the setting of sample ``k``) with its operating point, where it has a
    unique one."""
    try:
        rest = operating_point(model, k, terms)[:, None]
    except ArithmeticError:
        return system
    return dataclasses.replace(system, rest=rest)


def _always(system: SampleSystem) -> Callable[[int], SampleSystem]:
    """The system of every sample of a constant segment."""
    return lambda k: system


def _cost(system: SampleSystem) -> tuple[int, int]:
    """Cost of a system's action, then its steps (the costlier of two ramp ends)."""
    return system.action.cost, system.action.s


class SparsePath:
    """The sparse path of one model: :meth:`advance` steps the scaled homogeneous state
    ``[X / scale; 1]`` through a segment, as :class:`mgsim.engine.segments.LinearPath` does."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.terms = SparseModelTerms(model)
        self.systems: dict[bytes, SampleSystem] = {}

    def system_at(self, k: int) -> SampleSystem:
        """The (cached) sample system in effect at sample ``k``."""
        ref = self.model.references(np.array([k]))[0]
        p, q = self.model.loads.powers(np.array([k]))
        key = p.tobytes() + q.tobytes() + ref.tobytes()
        hit = self.systems.get(key)
        if hit is None:
            system = self.terms.system(p[0], q[0], ref)
            hit = self.systems[key] = _with_rest(self.model, self.terms, system, k)
        return hit

    def _ramp_system(self, k0: int, k1: int) -> Callable[[int], SampleSystem]:
        """The system of sample ``k`` of the ramp ``k0 .. k1``, built when asked (with the
        degree and scaling of the costlier end)."""
        like = max(self.system_at(k0), self.system_at(k1 - 1), key=_cost).action
        ref = self.model.references(np.array([k0]))[0]

        def at(k: int) -> SampleSystem:
            p, q = self.model.loads.powers(np.array([k]))
            return self.terms.system(p[0], q[0], ref, like)

        return at

    def advance_block(
        self, X: Array, k0: int, k1: int, ramp: bool, stored: NDArray[np.int64]
    ) -> tuple[Array, Array]:
        """SI states ``X`` ``(N, p)`` from sample ``k0`` to ``k1``: the states at the stored
        samples in ``(k0, k1]``, ``(stored, N, p)``, and the state at ``k1``."""
        lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
        want = stored[lo:hi]
        out = np.empty((len(want), *X.shape))
        fixed = None if ramp and k1 > k0 else self.system_at(k0)
        system_of = self._ramp_system(k0, k1) if fixed is None else _always(fixed)
        pos = 0
        for k in range(k0, k1):
            X = step(self.terms, system_of(k), X)
            if pos < len(want) and want[pos] == k + 1:
                out[pos] = X
                pos += 1
        return out, X

    def advance(self, X: Array, seg: Segment, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the scaled homogeneous state through one segment (or chunk of one)."""
        scale = self.model.scale
        si = (X[:-1] * scale)[:, None]
        rec, X1 = self.advance_block(si, seg.first, seg.last, seg.ramp, stored)
        scaled = np.append(X1[:, 0] / scale, 1.0)
        rows = np.empty((len(rec), len(scale) + 1))
        np.divide(rec[:, :, 0], scale, out=rows[:, :-1])
        rows[:, -1] = 1.0
        return rows, scaled
