"""The segment driver shared by the linear engines (sampled and continuous control).

Between two breakpoints (load steps, ramp starts and ends, reference updates) the closed
loop's map is either constant or, during a ramp, an analytic function of the ramp parameter.
:func:`run_segments` walks the segments with the map that ``segment_map(model, k, ref)``
gives for the loads at (possibly fractional) sample ``k``:

* constant segment: the deviation from the segment's fixed point is advanced by cached
  powers of the map (maps, fixed points and powers are cached by loads and references, so
  chunks of one segment and repeated settings share them);
* ramp segment: the maps of the samples come from a Chebyshev interpolant of the family.

Every map acts on the scaled state ``X / scale`` (per unit), written homogeneously.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mgsim.engine.propagate import advance_constant, advance_varying, chebyshev_family
from mgsim.model.model import Model

Array = NDArray[np.float64]
SegmentMap = Callable[[Model, float, Array], Array]
"""``segment_map(model, k, ref)``: the homogeneous scaled map of one sample at (fractional)
sample ``k`` with the references ``ref`` [V]."""
Check = Callable[[int, int, Array], None]

CHUNK_SAMPLES = 5000
"""Constant segments are advanced (and checked, and progress reported) in chunks of at most
this many samples; the maps and fixed points are shared between chunks."""


def segments(model: Model) -> list[tuple[int, int, bool]]:
    """``(k0, k1, ramp)`` for each stretch between breakpoints; ``ramp`` if the loads vary."""
    bps = model.breakpoints()
    out = []
    for k0, k1 in itertools.pairwise(bps):
        p, q = model.loads.powers(np.array([k0, k1 - 1]))
        ramp = bool(np.any(p[0] != p[1]) or np.any(q[0] != q[1]))
        out.append((k0, k1, ramp))
    return out


def split(segs: list[tuple[int, int, bool]], size: int) -> list[tuple[int, int, bool]]:
    """Constant segments cut into chunks of at most ``size`` samples (ramps kept whole)."""
    out: list[tuple[int, int, bool]] = []
    for k0, k1, ramp in segs:
        if ramp:
            out.append((k0, k1, ramp))
            continue
        edges = [*range(k0, k1, size), k1]
        out.extend((a, b, False) for a, b in itertools.pairwise(edges))
    return out


def with_fixed_point(phi: Array) -> tuple[Array, Array | None]:
    """The map and its fixed point ``X* = Phi X* + c`` (None if ``I - Phi`` is singular)."""
    N = phi.shape[0] - 1
    try:
        xs: Array = np.asarray(
            np.linalg.solve(np.eye(N) - phi[:N, :N], phi[:N, N]), dtype=np.float64
        )
    except np.linalg.LinAlgError:
        return phi, None
    return phi, xs


def ramp_segment(
    model: Model, segment_map: SegmentMap, X: Array, k0: int, k1: int, stored: NDArray[np.int64]
) -> tuple[Array, Array]:
    """Advance ``X~`` through the ramp segment ``k0 .. k1``: the maps of its samples from the
    Chebyshev interpolant of ``segment_map`` over the ramp (references of sample ``k0``).

    Raises
    ------
    ValueError
        If the Chebyshev interpolant does not converge.
    """
    ref = model.references(np.array([k0]))[0]
    family = chebyshev_family(lambda s: segment_map(model, k0 + s * (k1 - k0), ref))
    return advance_varying(
        lambda a, b: family((np.arange(a, b) - k0) / (k1 - k0)), X, k0, k1, stored
    )


def run_segments(
    model: Model,
    X0: Array,
    stored: NDArray[np.int64],
    check: Check,
    segment_map: SegmentMap,
    chunk: int | None = CHUNK_SAMPLES,
) -> Array:
    """Advance the scaled closed-loop state from sample 0 and return it at ``stored``.

    Parameters
    ----------
    model
        A model without constant-power loads.
    X0
        Scaled initial state ``X_0 / scale``, shape ``(N,)``.
    stored
        Sorted samples to return (must include 0).
    check
        ``check(k_a, k_b, X)`` is called after each segment (or chunk) with the stored
        states ``X`` of the stored samples ``k_a .. k_b`` and raises to stop the run.
    segment_map
        The map of one sample, see :data:`SegmentMap`.
    chunk
        Constant segments are cut into chunks of at most this many samples (None: whole).
    """
    out = np.empty((len(stored), len(X0) + 1))
    out[0] = np.append(X0, 1.0)
    X = out[0]
    pos = 1
    cache: dict[bytes, tuple[Array, Array | None]] = {}
    power_cache: dict[bytes, dict[int, Array]] = {}
    segs = segments(model)
    for k0, k1, ramp in segs if chunk is None else split(segs, chunk):
        if ramp:
            rec, X = ramp_segment(model, segment_map, X, k0, k1, stored)
        else:
            ref = model.references(np.array([k0]))[0]
            p, q = model.loads.powers(np.array([k0]))
            key = p.tobytes() + ref.tobytes() + q.tobytes()
            entry = cache.get(key)
            if entry is None:
                entry = cache[key] = with_fixed_point(segment_map(model, k0, ref))
            phi, xs = entry
            powers = power_cache.setdefault(key, {})
            if xs is None:
                rec, X = advance_constant(phi, X, k0, k1, stored, powers)
            else:
                # propagate the deviation from the segment's fixed point: a run at rest
                # stays exactly at rest, and round-off scales with the deviation
                rec, dX = advance_constant(phi[:-1, :-1], X[:-1] - xs, k0, k1, stored, powers)
                rec = np.hstack([rec + xs, np.ones((len(rec), 1))])
                X = np.append(dX + xs, 1.0)
        out[pos : pos + len(rec)] = rec
        check(pos, pos + len(rec), out[pos : pos + len(rec), :-1])
        pos += len(rec)
    return out[:, :-1]
