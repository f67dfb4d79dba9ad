"""The limited control law at a batch of samples: the current reference scaled down to its
limit, its effect on the output and the state update, then the voltage scaled down to its
limit (:mod:`mgsim.engine.limited` advances it; :func:`mgsim.engine.closed_loop.control_output`
reports it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Limited:
    """The limited law at a batch of samples."""

    u: Array
    """``(k, 2n)`` inverter voltages [V]."""
    delta: Array
    """``(k, 2n)`` limited minus unlimited current reference [A]."""
    current: NDArray[np.bool_]
    """``(k, n)`` whose current reference is limited."""
    voltage: NDArray[np.bool_]
    """``(k, n)`` whose voltage is limited."""


def _scale(vectors: Array, limit: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Per DG, the factor ``min(1, limit / |v|)`` of dq vectors ``[d...; q...]``."""
    n = limit.size
    mag = np.hypot(vectors[:, :n], vectors[:, n:])
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(mag > limit, limit / mag, 1.0)
    return factor, factor < 1.0


def limited_output(model: Model, y: Array, z: Array) -> Limited:
    """The law's output at samples with measurements ``y`` and controller states ``z``."""
    law, limits = model.law, model.limits
    assert law.stage is not None and limits is not None
    stage = law.stage
    u = y @ law.D.T + z @ law.D_z.T
    s = y @ stage.R.T + z @ stage.R_z.T
    factor, current = _scale(s, limits.current)
    delta = s * (np.tile(factor, 2) - 1.0)
    u = u + delta @ stage.D_s.T
    if current.any():
        ff = y @ stage.D_r.T if stage.D_r_z is None else y @ stage.D_r.T + z @ stage.D_r_z.T
        u = u - np.tile(current, 2) * ff
    vfactor, voltage = _scale(u, limits.voltage)
    return Limited(u * np.tile(vfactor, 2), delta, current, voltage)


def limited_update(model: Model, y: Array, z: Array, out: Limited) -> Array:
    """The controller states of the next sample under the limited law."""
    law = model.law
    assert law.stage is not None
    z1: Array = y @ law.F.T + z @ law.F_z.T + out.delta @ law.stage.F_s.T
    windup = law.stage.windup
    held = windup >= 0
    if held.any() and out.current.any():
        frozen = out.current[:, windup[held]]
        cols = np.flatnonzero(held)
        z1[:, cols] = np.where(frozen, z[:, cols], z1[:, cols])
    return z1
