"""The limited path: inverter current and voltage limiters, exact sample by sample.

With limits (``dgs[].limits``) the sampled law is piecewise linear. At each sample the
current reference ``i* = R y + R_z z`` of every limited DG is scaled down to its limit
(direction kept), the output and the state update take the limited reference
(:class:`mgsim.control.base.ReferenceStage`), a limited DG drops its analytic ``di*/dt``
feedforward and holds its outer integrator; then the inverter voltage is scaled down to its
limit. The plant is propagated exactly over the sample with that voltage held.

Where no limiter acts, the limited law is the linear law, so the path advances with the
exact cached maps of :class:`mgsim.engine.segments.LinearPath` in chunks, checks every sample
of a chunk, and keeps it up to the first sample where a limiter acts; from there it steps
sample by sample until no limiter acts, then goes back to the maps.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import PlantTerms, measure, network_groups, plant_terms, ref_angle
from mgsim.engine.limiter_law import limited_output, limited_update
from mgsim.schedule.schedule import Segment

if TYPE_CHECKING:
    from mgsim.engine.segments import LinearPath

Array = NDArray[np.float64]

CHECK_CHUNK = 256
"""Samples the maps advance before the limiters are checked."""


class LimitedStartError(ValueError):
    """The initial operating point is beyond a limit (its limited fixed point is not
    computed)."""


def active(model: Model, ks: NDArray[np.int64], X: Array) -> NDArray[np.bool_]:
    """Whether any limiter acts at each sample ``ks`` with SI states ``X = [x; z]``."""
    nx = model.plant.nx
    p, q = model.loads.powers(ks)
    y = measure(model, X[:, :nx], p, q, model.references(ks))
    out = limited_output(model, y, X[:, nx:])
    flags: NDArray[np.bool_] = np.asarray(out.current.any(axis=1) | out.voltage.any(axis=1))
    return flags


def limiter_flags(
    model: Model, ks: NDArray[np.int64], X: Array
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Per sample ``ks`` (SI states ``X = [x; z]``) and DG: whether its current reference,
    and whether its voltage, is limited (each sample by the law of its network)."""
    n, nx = model.plant.n, model.plant.nx
    current = np.zeros((len(ks), n), dtype=bool)
    voltage = np.zeros((len(ks), n), dtype=bool)
    for there, rows in network_groups(model, ks):
        p, q = there.loads.powers(ks[rows])
        y = measure(there, X[rows, :nx], p, q, there.references(ks[rows]))
        out = limited_output(there, y, X[rows, nx:])
        current[rows], voltage[rows] = out.current, out.voltage
    return current, voltage


class LimitedPath:
    """The limited path of one network: the linear maps where no limiter acts, exact
    limited samples where one does (see the module docstring)."""

    def __init__(self, model: Model, linear: LinearPath) -> None:
        self.model = model
        self.linear = linear
        self.terms: dict[bytes, PlantTerms] = {}
        self.scale = np.append(model.scale, 1.0)

    def _step(self, X: Array, k: int) -> Array:
        """One limited sample from the scaled homogeneous state ``X`` at sample ``k``."""
        model, nx = self.model, self.model.plant.nx
        si = X[:-1] * model.scale
        ks = np.array([k], dtype=np.int64)
        p, q = model.loads.powers(ks)
        ref = model.references(ks)
        y = measure(model, si[None, :nx], p, q, ref)
        out = limited_output(model, y, si[None, nx:])
        z1 = limited_update(model, y, si[None, nx:], out)[0]
        key = p.tobytes() + q.tobytes() + ref.tobytes()
        terms = self.terms.get(key)
        if terms is None:
            Y, i0 = model.loads.linear_terms(p[0], q[0], ref_angle(model, ref[0]))
            terms = self.terms[key] = plant_terms(model, Y, i0, ref[0])
        Ad, Bu, bd, _, _ = terms
        x1 = Ad @ si[:nx] + Bu @ out.u[0] + bd
        X1: Array = np.append(np.concatenate([x1, z1]), 1.0) / self.scale
        return X1

    def _active(self, k: int, X: Array) -> bool:
        return bool(
            active(self.model, np.array([k], dtype=np.int64), X[None, :-1] * self.model.scale)[0]
        )

    def advance(self, X: Array, seg: Segment, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the scaled homogeneous state through ``seg``; the states at the samples of
        ``stored`` inside it, and the state at its end."""
        k, k1 = seg.first, seg.last
        if k == 0 and self._active(0, X):
            raise LimitedStartError(
                "the initial operating point is beyond an inverter limit (its limited fixed "
                "point is not computed): raise the limit or lower the load"
            )
        rows: list[Array] = []
        keep = set(int(s) for s in stored[(stored > k) & (stored <= k1)])
        while k < k1:
            kc = min(k1, k + CHECK_CHUNK)
            every = np.arange(k + 1, kc + 1, dtype=np.int64)
            rec, X_end = self.linear.advance(X, replace(seg, first=k, last=kc, reset=None), every)
            states = np.vstack([X[None], rec[:-1]])  # the states the control acts on: k .. kc-1
            flags = active(
                self.model, np.arange(k, kc, dtype=np.int64), states[:, :-1] * self.model.scale
            )
            if not flags.any():
                rows += [r for s, r in zip(every, rec, strict=True) if int(s) in keep]
                X, k = X_end, kc
                continue
            first = int(np.argmax(flags))  # the maps hold up to sample k + first
            rows += [r for s, r in zip(every[:first], rec[:first], strict=True) if int(s) in keep]
            X = states[first]
            k += first
            while k < k1 and (self._active(k, X)):
                X = self._step(X, k)
                k += 1
                if k in keep:
                    rows.append(X)
        out = np.array(rows).reshape(len(rows), len(X))
        return out, X
