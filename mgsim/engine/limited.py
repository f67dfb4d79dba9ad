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


def limited_step(
    model: Model, si: Array, k: int, cache: dict[bytes, PlantTerms] | None = None
) -> Array:
    """One exact limited sample ``[x; z]`` [SI] -> the next, at sample ``k`` (its loads and
    references); ``cache`` keeps the plant terms of each load setting."""
    nx = model.plant.nx
    ks = np.array([k], dtype=np.int64)
    p, q = model.loads.powers(ks)
    ref = model.references(ks)
    y = measure(model, si[None, :nx], p, q, ref)
    out = limited_output(model, y, si[None, nx:])
    z1 = limited_update(model, y, si[None, nx:], out)[0]
    key = p.tobytes() + q.tobytes() + ref.tobytes()
    terms = None if cache is None else cache.get(key)
    if terms is None:
        Y, i0 = model.loads.linear_terms(p[0], q[0], ref_angle(model, ref[0]))
        terms = plant_terms(model, Y, i0, ref[0])
        if cache is not None:
            cache[key] = terms
    x1 = terms.step(si[:nx], out.u[0])
    return np.concatenate([x1, z1])


def limited_fixed_point(model: Model, X: Array) -> Array:
    """The fixed point ``[x; z]`` [SI] of the limited sampled loop at sample 0, from the
    linear one ``X`` when a limiter acts there (else ``X`` itself).

    The states that a limited DG holds (its outer integrator) keep their values of the
    start: with the limiter active they do not move, so they are not unknowns. The others
    solve ``step(X) = X`` (scipy ``root``, in per-unit scaled states). When a solve fails,
    or ends with other limiters active than it started with, the limited loop itself runs
    :data:`RELAX_SAMPLES` samples from the start and the solve starts again from there.

    Raises
    ------
    LimitedStartError
        When no fixed point is found, or the limiters active there are not those it
        assumed.
    """
    ks = np.zeros(1, dtype=np.int64)
    if not active(model, ks, X[None])[0]:
        return X
    stage = model.law.stage
    assert stage is not None
    nx = model.plant.nx
    cache: dict[bytes, PlantTerms] = {}
    start = X
    for _ in range(MAX_ATTEMPTS):
        limited = limiter_flags(model, ks, start[None])[0][0]
        held = np.zeros(len(X), dtype=bool)
        held[nx:] = (stage.windup >= 0) & limited[np.maximum(stage.windup, 0)]
        fixed, ok = _solve(model, start, ~held, cache)
        again = limiter_flags(model, ks, fixed[None])[0][0]
        if ok and np.array_equal(again, limited):
            return fixed
        for _ in range(RELAX_SAMPLES):  # not there: let the limited loop itself move closer
            start = limited_step(model, start, 0, cache)
    raise LimitedStartError(
        "the initial operating point is beyond an inverter limit and no limited fixed point "
        "was found: raise the limit or lower the load"
    )


MAX_ATTEMPTS = 6
"""Root solves tried for the limited fixed point."""
RELAX_SAMPLES = 1000
"""Limited samples run from one failed solve's start to the next start."""


def _solve(
    model: Model, X: Array, free: NDArray[np.bool_], cache: dict[bytes, PlantTerms]
) -> tuple[Array, bool]:
    """``step(X) = X`` for the ``free`` states from ``X`` (the others kept); the solution and
    whether it holds to 1e-10 in per-unit scaled states."""
    from scipy.optimize import root

    scale = model.scale

    def gap(s: Array) -> Array:
        si = X.copy()
        si[free] = s * scale[free]
        out: Array = (limited_step(model, si, 0, cache) - si)[free] / scale[free]
        return out

    sol = root(gap, X[free] / scale[free], method="hybr", options={"xtol": 1e-14})
    fixed = X.copy()
    fixed[free] = sol.x * scale[free]
    return fixed, bool(np.max(np.abs(gap(sol.x))) < 1e-10)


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
        si = limited_step(self.model, X[:-1] * self.model.scale, k, self.terms)
        X1: Array = np.append(si, 1.0) / self.scale
        return X1

    def _active(self, k: int, X: Array) -> bool:
        return bool(
            active(self.model, np.array([k], dtype=np.int64), X[None, :-1] * self.model.scale)[0]
        )

    def advance(self, X: Array, seg: Segment, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the scaled homogeneous state through ``seg``; the states at the samples of
        ``stored`` inside it, and the state at its end."""
        k, k1 = seg.first, seg.last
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
