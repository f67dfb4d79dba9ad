"""The linear path: loads are constant impedance or constant current, so the sampled closed
loop is an affine map between breakpoints, advanced exactly.

Between two breakpoints (load steps, ramp starts and ends, reference updates) the map is
either constant (advanced by cached powers, one product per stored sample) or, during a ramp,
an analytic function of the ramp parameter: its Chebyshev interpolant (to round-off) gives
every sample's map without a matrix exponential per sample. All maps act on the scaled
state ``X / scale`` (per unit), which keeps them well conditioned.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mgsim.engine.closed_loop import closed_loop_map
from mgsim.engine.propagate import advance_constant, advance_varying, chebyshev_family
from mgsim.model.model import Model

Array = NDArray[np.float64]


def scaled_map(model: Model, k: float, ref: Array) -> Array:
    """``Phi~`` on the scaled state for the loads at (possibly fractional) sample ``k``."""
    p, q = model.loads.powers(np.array([k]))
    phi = closed_loop_map(model, p[0], q[0], ref)
    sc = np.append(model.scale, 1.0)
    out: Array = phi * (sc[None, :] / sc[:, None])
    return out


def _with_fixed_point(phi: Array) -> tuple[Array, Array | None]:
    """The map and its fixed point ``X* = Phi X* + c`` (None if ``I - Phi`` is singular)."""
    N = phi.shape[0] - 1
    try:
        xs: Array = np.asarray(
            np.linalg.solve(np.eye(N) - phi[:N, :N], phi[:N, N]), dtype=np.float64
        )
    except np.linalg.LinAlgError:
        return phi, None
    return phi, xs


def segments(model: Model) -> list[tuple[int, int, bool]]:
    """``(k0, k1, ramp)`` for each stretch between breakpoints; ``ramp`` if the loads vary."""
    bps = model.breakpoints()
    out = []
    for k0, k1 in itertools.pairwise(bps):
        p, q = model.loads.powers(np.array([k0, k1 - 1]))
        ramp = bool(np.any(p[0] != p[1]) or np.any(q[0] != q[1]))
        out.append((k0, k1, ramp))
    return out


CHUNK_SAMPLES = 5000
"""Constant segments are advanced (and checked, and progress reported) in chunks of at most
this many samples; the maps and fixed points are shared between chunks."""


def _split(segs: list[tuple[int, int, bool]], size: int) -> list[tuple[int, int, bool]]:
    out: list[tuple[int, int, bool]] = []
    for k0, k1, ramp in segs:
        if ramp:
            out.append((k0, k1, ramp))
            continue
        edges = [*range(k0, k1, size), k1]
        out.extend((a, b, False) for a, b in itertools.pairwise(edges))
    return out


def run_linear(
    model: Model,
    X0: Array,
    stored: NDArray[np.int64],
    check: Callable[[int, int, Array], None],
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
        ``check(k_a, k_b, X)`` is called after each segment with the stored states ``X`` of
        samples ``k_a .. k_b`` and raises to stop the run.
    """
    out = np.empty((len(stored), len(X0) + 1))
    out[0] = np.append(X0, 1.0)
    X = out[0]
    pos = 1
    cache: dict[bytes, tuple[Array, Array | None]] = {}
    power_cache: dict[bytes, dict[int, Array]] = {}
    for k0, k1, ramp in _split(segments(model), CHUNK_SAMPLES):
        ref = model.references(np.array([k0]))[0]
        if not ramp:
            key = model.loads.powers(np.array([k0]))[0].tobytes() + ref.tobytes()
            key += model.loads.powers(np.array([k0]))[1].tobytes()
            entry = cache.get(key)
            if entry is None:
                entry = cache[key] = _with_fixed_point(scaled_map(model, k0, ref))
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
        else:

            def node_map(s: float, k0: int = k0, k1: int = k1, ref: Array = ref) -> Array:
                return scaled_map(model, k0 + s * (k1 - k0), ref)

            family = chebyshev_family(node_map)

            def maps(
                a: int,
                b: int,
                k0: int = k0,
                k1: int = k1,
                family: Callable[[Array], Array] = family,
            ) -> Array:
                return family((np.arange(a, b) - k0) / (k1 - k0))

            rec, X = advance_varying(maps, X, k0, k1, stored)
        out[pos : pos + len(rec)] = rec
        check(pos, pos + len(rec), out[pos : pos + len(rec), :-1])
        pos += len(rec)
    return out[:, :-1]
