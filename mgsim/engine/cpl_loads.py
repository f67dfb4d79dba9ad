"""Per-sample load parameters of the constant-power path, and the load current and its
Jacobian written with numpy (:mod:`mgsim.engine.nonlinear`).

Every bus's load current is ``i = Y v + i_0 + i_P(v)`` with the constant-impedance part
``Y = [[g, b], [-b, g]]`` [S], the constant-current part ``i_0`` [A] and the constant-power
part ``i_P = (2/3) conj(S) / conj(v)`` (zero at buses without a constant-power load); the
settings change from sample to sample (events, ramps, reference angles), so they are given
per sample as arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import ref_angle
from mgsim.physics import loads as ph

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LoadParams:
    """Load settings of ``K`` samples, each array of shape ``(K, n)``.

    Attributes
    ----------
    g, b
        Conductance and susceptance [S] of the constant-impedance loads (0 elsewhere).
    i0d, i0q
        dq current [A] of the constant-current loads (0 elsewhere).
    sp, sq
        Active [W] and reactive [var] power of the constant-power loads (0 elsewhere).
    """

    g: Array
    b: Array
    i0d: Array
    i0q: Array
    sp: Array
    sq: Array

    def stacked(self) -> Array:
        """All six as one C-contiguous ``(K, 6, n)`` array (the compiled kernel's input)."""
        out: Array = np.ascontiguousarray(
            np.stack([self.g, self.b, self.i0d, self.i0q, self.sp, self.sq], axis=1)
        )
        return out


def load_params(model: Model, P: Array, Q: Array, R: Array) -> LoadParams:
    """The load settings of samples with powers ``P, Q`` [pu] and references ``R`` [V]
    (shapes ``(K, n)``, ``(K, n)``, ``(K, 2n)``)."""
    loads = model.loads
    z, c, w = loads.model == 0, loads.model == 1, loads.model == 2
    sp, sq = P * loads.s_base, Q * loads.s_base
    g, b = ph.admittance(np.where(z, sp, 0.0), np.where(z, sq, 0.0), loads.v_rated)
    i0d, i0q = ph.constant_current(
        np.where(c, sp, 0.0), np.where(c, sq, 0.0), loads.v_rated, ref_angle(model, R)
    )
    return LoadParams(g=g, b=b, i0d=i0d, i0q=i0q, sp=np.where(w, sp, 0.0), sq=np.where(w, sq, 0.0))


def current(v: Array, prm: LoadParams, k: int, cpl: NDArray[np.bool_]) -> Array:
    """Load currents ``[i_d; i_q]`` [A] at bus voltages ``v = [v_d; v_q]`` [V] (shape
    ``(..., 2n)``) with the settings of sample ``k`` of ``prm``; ``cpl`` marks the buses with
    constant-power loads."""
    n = cpl.size
    vd, vq = v[..., :n], v[..., n:]
    g, b = prm.g[k], prm.b[k]
    den = np.where(cpl, 1.5 * (vd * vd + vq * vq), 1.0)
    i_d = g * vd + b * vq + prm.i0d[k] + (prm.sp[k] * vd + prm.sq[k] * vq) / den
    i_q = g * vq - b * vd + prm.i0q[k] + (prm.sp[k] * vq - prm.sq[k] * vd) / den
    out: Array = np.concatenate([i_d, i_q], axis=-1)
    return out


def jacobian_blocks(
    v: Array, prm: LoadParams, k: int, cpl: NDArray[np.bool_]
) -> tuple[Array, Array, Array, Array]:
    """``(di_d/dv_d, di_d/dv_q, di_q/dv_d, di_q/dv_q)`` [S] of :func:`current`, per bus
    (each of shape ``v.shape[:-1] + (n,)``)."""
    n = cpl.size
    vd, vq = v[..., :n], v[..., n:]
    dd, dq, qd, qq = ph.constant_power_jacobian(
        prm.sp[k], prm.sq[k], np.where(cpl, vd, 1.0), np.where(cpl, vq, 0.0)
    )
    g, b = prm.g[k], prm.b[k]
    return g + dd, b + dq, qd - b, g + qq
