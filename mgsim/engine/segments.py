"""The engine driver: one walk over the schedule's segments for every path.

The engine sees the model's segments (:meth:`mgsim.schedule.Schedule.segments`) and its
state layout, never the scenario. Each segment applies its state reset on entry, then
advances by the path its system needs:

* linear, constant: the deviation from the segment's fixed point is advanced sample by
  sample by the increment ``Phi - I`` of the exact one-sample map (``X + (Phi - I) X``,
  :mod:`mgsim.engine.propagate`; increments and fixed points are cached by loads and
  references, so chunks of one segment and repeated settings share them);
* linear, ramp: the maps of the samples come from a Chebyshev interpolant of the family;
* sparse (large networks, ``simulation.engine``): :class:`mgsim.engine.sparse.SparsePath`,
  the action of the exact one-sample map on the state, sample by sample;
* per sample (constant-power loads): :class:`mgsim.engine.nonlinear.PerSamplePath`, one
  sample at a time;
* gensets: :class:`mgsim.engine.genset_path.GensetPath`, an exponential method with a frozen
  Jacobian, one sample at a time;
* switch level (``simulation.model: switching``): :class:`mgsim.engine.switching.SwitchingPath`,
  the controllers on PWM bridges, exact between switching instants, one sample at a time.

Every path returns the scaled homogeneous state ``[X / scale; 1]`` at the stored samples;
the same bound check, progress and Ctrl-C handling (the check is called after every chunk)
apply to all of them.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import fixed_point
from mgsim.engine.limited import LimitedPath
from mgsim.engine.propagate import advance_constant, advance_varying, chebyshev_family
from mgsim.engine.rest_point import refined_fixed_point
from mgsim.engine.switching import SwitchingPath
from mgsim.schedule import Segment

if TYPE_CHECKING:
    from mgsim.engine.genset_path import GensetPath
    from mgsim.engine.sparse_path import SparsePath

Array = NDArray[np.float64]
SegmentMap = Callable[[Model, float, Array], Array]
"""``segment_map(model, k, ref)``: the increment ``Phi~ - I`` of the homogeneous scaled map of
one sample at (fractional) sample ``k`` with the references ``ref`` [V]
(:func:`mgsim.engine.linear.scaled_increment`)."""
Check = Callable[[int, int, Array], None]
Sink = Callable[[int, Array], None]
"""``sink(k, X)``: the scaled states ``X`` ``(rows, size)`` of the samples ``k, k + 1, ...``
(a streamed run: nothing is kept)."""

CHUNK_SAMPLES = 5000
"""Constant linear segments are advanced (and checked, and progress reported) in chunks of
at most this many samples; the maps and fixed points are shared between chunks."""

PER_SAMPLE_CHUNK = 512
"""Per-sample segments are checked (and progress reported) every this many samples."""
CHUNK_BYTES = 32 << 20
"""Large systems: a chunk holds at most this many bytes of states (at least one sample) [B]."""


def chunk_samples(size: int, most: int = CHUNK_SAMPLES) -> int:
    """Samples per chunk of a closed loop of ``size`` states: ``most``, fewer for large
    systems (at most :data:`CHUNK_BYTES` of states per chunk)."""
    return max(1, min(most, CHUNK_BYTES // (8 * (size + 1))))


def segments(model: Model) -> list[tuple[int, int, bool]]:
    """``(k0, k1, ramp)`` of each segment of the model's schedule."""
    return [(s.first, s.last, s.ramp) for s in model.schedule.segments()]


def split(segs: list[Segment], size: int | None, per_sample: bool = False) -> list[Segment]:
    """Segments cut into chunks of at most ``size`` samples (ramps kept whole unless
    ``per_sample``); only the first chunk keeps the segment's reset."""
    out: list[Segment] = []
    for seg in segs:
        if size is None or (seg.ramp and not per_sample):
            out.append(seg)
            continue
        edges = [*range(seg.first, seg.last, size), seg.last]
        out.extend(
            dataclasses.replace(seg, first=a, last=b, reset=seg.reset if a == seg.first else None)
            for a, b in itertools.pairwise(edges)
        )
    return out


def with_fixed_point(delta: Array) -> tuple[Array, Array | None]:
    """The increment ``Phi~ - I`` and its map's fixed point ``X* = Phi X* + c``
    (:func:`mgsim.engine.closed_loop.fixed_point`; None if ``I - Phi`` is singular)."""
    try:
        return delta, fixed_point(delta)
    except np.linalg.LinAlgError:
        return delta, None


DIRECT_RAMP_SAMPLES = 8
"""A ramp segment of at most this many samples (one cut short by packet-loss switches)
takes each sample's exact map; a longer one the Chebyshev interpolant (at least 8 nodes)."""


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
    if k1 - k0 <= DIRECT_RAMP_SAMPLES:  # fewer maps than the interpolant's nodes: exact ones
        return advance_varying(
            lambda a, b: np.stack([segment_map(model, k, ref) for k in range(a, b)]),
            X, k0, k1, stored,
        )  # fmt: skip
    family = chebyshev_family(lambda s: segment_map(model, k0 + s * (k1 - k0), ref))
    return advance_varying(
        lambda a, b: family((np.arange(a, b) - k0) / (k1 - k0)), X, k0, k1, stored
    )


class LinearPath:
    """The exact linear path: cached one-sample maps (as increments,
    :mod:`mgsim.engine.propagate`) and fixed points.

    ``segment_map(model, k, ref)`` gives the increment of the homogeneous scaled map of one
    sample at (possibly fractional) sample ``k`` (:data:`SegmentMap`).
    """

    def __init__(self, model: Model, segment_map: SegmentMap) -> None:
        self.model = model
        self.segment_map = segment_map
        self.maps: dict[bytes, tuple[Array, Array | None]] = {}
        self.stacks: dict[bytes, dict[str, Array]] = {}

    def _map_and_fixed_point(self, k0: int, ref: Array) -> tuple[Array, Array | None]:
        """The scaled increment at sample ``k0`` and its scaled fixed point: the operating
        point where it is the map's (:func:`mgsim.engine.rest_point.refined_fixed_point`),
        the increment then that of the deviation from it (no homogeneous row)."""
        delta, xs = with_fixed_point(self.segment_map(self.model, k0, ref))
        if xs is None:
            return delta, None
        scale = self.model.scale  # the deviation's increment, contiguous for the products
        deviation = np.ascontiguousarray(delta[:-1, :-1])
        return deviation, refined_fixed_point(self.model, k0, xs * scale) / scale

    def advance(self, X: Array, seg: Segment, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the scaled homogeneous state through one segment (or chunk of one)."""
        model, k0, k1 = self.model, seg.first, seg.last
        if seg.ramp:
            return ramp_segment(model, self.segment_map, X, k0, k1, stored)
        ref = model.references(np.array([k0]))[0]
        p, q = model.loads.powers(np.array([k0]))
        key = p.tobytes() + ref.tobytes() + q.tobytes()
        entry = self.maps.get(key)
        if entry is None:
            entry = self.maps[key] = self._map_and_fixed_point(k0, ref)
        delta, xs = entry
        stack = self.stacks.setdefault(key, {})
        if xs is None:
            return advance_constant(delta, X, k0, k1, stored, stack)
        # propagate the deviation from the segment's fixed point: a run at rest stays
        # exactly at rest, and round-off scales with the deviation
        rec, dX = advance_constant(delta, X[:-1] - xs, k0, k1, stored, stack)
        return np.hstack([rec + xs, np.ones((len(rec), 1))]), np.append(dX + xs, 1.0)


class ScaledPerSample:
    """:class:`mgsim.engine.nonlinear.PerSamplePath` on the scaled homogeneous state."""

    def __init__(self, model: Model) -> None:
        from mgsim.engine.nonlinear import PerSamplePath

        self.scale = model.scale
        self.path = PerSamplePath(model)
        self.last: tuple[Array, Array] | None = None

    def advance(self, X: Array, seg: Segment, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the scaled homogeneous state through one segment (or chunk of one); the
        SI state carries over between chunks unless a reset changed it (no round trip)."""
        si = self.last[1] if self.last is not None and self.last[0] is X else X[:-1] * self.scale
        rec, X1 = self.path.advance(si, seg.first, seg.last, stored)
        scaled = np.append(X1 / self.scale, 1.0)
        self.last = (scaled, X1)
        return np.hstack([rec / self.scale, np.ones((len(rec), 1))]), scaled


def apply_reset(model: Model, X: Array, seg: Segment) -> Array:
    """The scaled homogeneous state after the segment's state reset (if any)."""
    if seg.reset is None:
        return X
    out = X.copy()
    out[seg.reset.indices] = seg.reset.values / model.scale[seg.reset.indices]
    return out


class _Paths:
    """The path of each network (lines out or not), built on first use, so chunks and
    repeated settings share their caches."""

    def __init__(self, segment_map: SegmentMap) -> None:
        self.segment_map = segment_map
        self.linear: dict[object, LinearPath | SparsePath] = {}
        self.per_sample: dict[object, ScaledPerSample] = {}
        self.limited: dict[object, LimitedPath] = {}
        self.switching: dict[object, SwitchingPath] = {}
        self.gensets: dict[object, GensetPath] = {}

    def of(
        self, model: Model, seg: Segment
    ) -> LinearPath | SparsePath | ScaledPerSample | LimitedPath | SwitchingPath | GensetPath:
        """The path of ``seg`` on ``model`` (the model of the segment's network)."""
        key = seg.network
        if model.switching:
            if key not in self.switching:
                self.switching[key] = SwitchingPath(model)
            return self.switching[key]
        if model.limits is not None and not (model.per_sample(seg) or model.plant.sparse):
            if key not in self.limited:
                self.limited[key] = LimitedPath(model, LinearPath(model, self.segment_map))
            return self.limited[key]
        if model.plant.gensets is not None:
            if key not in self.gensets:
                from mgsim.engine.genset_path import GensetPath

                self.gensets[key] = GensetPath(model)
            return self.gensets[key]
        if model.per_sample(seg):
            if key not in self.per_sample:
                self.per_sample[key] = ScaledPerSample(model)
            return self.per_sample[key]
        if key not in self.linear:
            if model.plant.sparse:
                from mgsim.engine.sparse_path import SparsePath  # scipy.sparse on demand

                self.linear[key] = SparsePath(model)
            else:
                self.linear[key] = LinearPath(model, self.segment_map)
        return self.linear[key]


def run_segments(
    model: Model,
    X0: Array,
    stored: NDArray[np.int64],
    check: Check,
    segment_map: SegmentMap,
    chunk: int | None = CHUNK_SAMPLES,
    sink: Sink | None = None,
) -> Array | None:
    """Advance the scaled closed-loop state from sample 0 and return it at ``stored``.

    Parameters
    ----------
    model
        The model.
    X0
        Scaled initial state ``X_0 / scale``, shape ``(N,)``.
    stored
        Sorted samples to return (must include 0; every sample when ``sink`` is given).
    check
        ``check(k_a, k_b, X)`` is called after each segment (or chunk) with the stored
        states ``X`` of the stored samples ``k_a .. k_b`` and raises to stop the run.
    segment_map
        The map of one sample on the linear path (see :data:`SegmentMap`).
    chunk
        Linear constant segments are cut into chunks of at most this many samples (None:
        whole; fewer for large systems, :func:`chunk_samples`); per-sample segments always
        into :data:`PER_SAMPLE_CHUNK`, and so are the ramps of the sparse path.
    sink
        When given, each chunk's states go to ``sink`` (after ``check``) and are not kept:
        None is returned.
    """
    size = len(X0)
    out = np.empty((len(stored) if sink is None else 1, size + 1))
    out[0] = np.append(X0, 1.0)
    X = out[0]
    if sink is not None:
        sink(0, out[:1, :-1])
    pos = 1
    paths = _Paths(segment_map)
    for seg in model.schedule.segments():
        path = paths.of(model.in_network(seg.network), seg)
        X = apply_reset(model, X, seg)
        one_by_one = isinstance(path, ScaledPerSample | SwitchingPath)
        step = PER_SAMPLE_CHUNK if one_by_one or model.plant.gensets is not None else chunk
        if step is not None:
            step = chunk_samples(size, step)
        for part in split([seg], step, not isinstance(path, LinearPath | LimitedPath)):
            rec, X = path.advance(X, part, stored)
            check(pos, pos + len(rec), rec[:, :-1])
            if sink is None:
                out[pos : pos + len(rec)] = rec
            else:
                sink(pos, rec[:, :-1])
            pos += len(rec)
    return out[:, :-1] if sink is None else None
