"""Loads of a scenario: per-sample schedule of (P, Q) per bus and the load-current model.

Events arrive compiled to the sample grid (:mod:`mgsim.schedule.compile`): a step at time
``t`` takes effect from sample ``round(t / T_s)``; a ramp is a per-sample staircase whose
value at sample ``k`` is the ramp evaluated at ``t_k`` and held over ``[t_k, t_k+1)``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.physics import loads as ph
from mgsim.scenario.scenario import Scenario
from mgsim.schedule.compile import LoadChange

Array = NDArray[np.float64]

MODELS = ("constant_impedance", "constant_current", "constant_power")
"""Load model names; a bus's model code is its index here."""


@dataclass(frozen=True)
class LoadSet:
    """The loads of all buses (bus order == DG order) and their schedule.

    Attributes
    ----------
    model
        Model code per bus (index into :data:`MODELS`); a bus without load has code 0 and
        zero power.
    knots_k
        Per bus, sample indices of the piecewise-linear schedule knots.
    knots_p, knots_q
        Per bus, P and Q [pu] at the knots.
    s_base, v_rated
        Power base [VA] and rated phase peak voltage [V].
    """

    model: NDArray[np.intp]
    knots_k: tuple[Array, ...]
    knots_p: tuple[Array, ...]
    knots_q: tuple[Array, ...]
    s_base: float
    v_rated: float
    branch: NDArray[np.bool_] | None = None
    """Per bus: its constant-impedance load is a series branch with states (switch level,
    ``Q != 0``: :mod:`mgsim.model.load_branches`) and is left out of the static laws here."""

    @property
    def branches(self) -> NDArray[np.bool_]:
        """Per bus, whether its load is a branch with states (all False if none)."""
        if self.branch is None:
            return np.zeros(len(self.model), dtype=bool)
        return self.branch

    @property
    def static_impedance(self) -> NDArray[np.bool_]:
        """Per bus, whether it has a static constant-impedance load (not a branch)."""
        out: NDArray[np.bool_] = (self.model == 0) & ~self.branches
        return out

    @property
    def nonlinear(self) -> bool:
        """Whether any bus has a constant-power load."""
        return bool(np.any(self.model == 2))

    def powers(self, k: NDArray[np.int64]) -> tuple[Array, Array]:
        """``(P, Q)`` [pu], each of shape ``(len(k), n)``, in effect over samples ``k``."""
        kf = np.asarray(k, dtype=float)
        p = np.stack(
            [np.interp(kf, kk, pp) for kk, pp in zip(self.knots_k, self.knots_p, strict=True)], -1
        )
        q = np.stack(
            [np.interp(kf, kk, qq) for kk, qq in zip(self.knots_k, self.knots_q, strict=True)], -1
        )
        return p, q

    def linear_terms(self, p: Array, q: Array, angle: Array) -> tuple[Array, Array]:
        """Affine load current ``i_L = Y v + i_0`` for one sample (no constant-power loads).

        Parameters
        ----------
        p, q
            Powers [pu] per bus, shape ``(n,)``.
        angle
            Bus-voltage reference angles [rad] (phase of constant-current loads).

        Returns
        -------
        tuple
            ``Y`` of shape ``(2n, 2n)`` [S] acting on ``[v_d; v_q]`` and ``i_0`` [A].
        """
        if self.nonlinear:
            raise ValueError("constant-power loads are not linear")
        return self._affine_part(p, q, angle)

    def linear_part(self, p: Array, q: Array, angle: Array) -> tuple[Array, Array]:
        """``Y, i_0`` of the constant-impedance and constant-current loads only (the
        constant-power ones left out), as :meth:`linear_terms` gives them."""
        return self._affine_part(p, q, angle)

    def affine_parts(self, p: Array, q: Array, angle: Array) -> tuple[Array, Array, Array]:
        """Per-bus ``g, b`` [S] and ``i_0 = [i_0d; i_0q]`` [A] of the constant-impedance and
        constant-current loads: ``i_L = Y v + i_0`` with ``Y = [[g, b], [-b, g]]`` (diagonal
        blocks) for powers ``p, q`` [pu] and reference angles [rad], each of shape ``(n,)``."""
        z, c = self.static_impedance, self.model == 1
        g, b = ph.admittance(
            np.where(z, p, 0.0) * self.s_base, np.where(z, q, 0.0) * self.s_base, self.v_rated
        )
        i_d, i_q = ph.constant_current(
            np.where(c, p, 0.0) * self.s_base,
            np.where(c, q, 0.0) * self.s_base,
            self.v_rated,
            angle,
        )
        return g, b, np.concatenate([i_d, i_q])

    def _affine_part(self, p: Array, q: Array, angle: Array) -> tuple[Array, Array]:
        """``Y, i_0`` of the constant-impedance and constant-current loads only."""
        n = len(self.model)
        g, b, i0 = self.affine_parts(p, q, angle)
        Y = np.zeros((2 * n, 2 * n))
        idx = np.arange(n)
        Y[idx, idx], Y[idx, n + idx] = g, b
        Y[n + idx, idx], Y[n + idx, n + idx] = -b, g
        return Y, i0

    def current_at(self, p: Array, q: Array, angle: Array) -> Callable[[Array], Array]:
        """:meth:`current` for one sample's load settings, as a fast function of ``v`` [V].

        The settings' constants are computed once; the returned function gives ``[i_Ld;
        i_Lq]`` [A] for a bus-voltage vector ``v = [v_d; v_q]`` of shape ``(2n,)`` (the inner
        loop of the constant-power path calls it many times per sample).
        """
        n = len(self.model)
        Y, i0 = self._affine_part(p, q, angle)
        w = np.flatnonzero(self.model == 2)
        sp, sq = p[w] * self.s_base, q[w] * self.s_base

        def current(v: Array) -> Array:
            out: Array = Y @ v + i0
            if w.size:
                pd, pq = ph.constant_power(sp, sq, v[w], v[n + w])
                out[w] += pd
                out[n + w] += pq
            return out

        return current

    def current(self, v: Array, p: Array, q: Array, angle: Array) -> Array:
        """Load currents ``[i_Ld; i_Lq]`` [A] for bus voltages ``v = [v_d; v_q]`` [V].

        Batched: ``v`` has shape ``(..., 2n)``, ``p, q, angle`` shape ``(..., n)``.
        """
        n = len(self.model)
        vd, vq = v[..., :n], v[..., n:]
        sp, sq = p * self.s_base, q * self.s_base
        z, c, w = self.static_impedance, self.model == 1, self.model == 2
        g, b = ph.admittance(sp, sq, self.v_rated)
        cd, cq = ph.constant_current(sp, sq, self.v_rated, angle)
        safe_d = np.where(w, vd, 1.0)
        safe_q = np.where(w, vq, 0.0)
        pd, pq = ph.constant_power(sp, sq, safe_d, safe_q)
        i_d = np.where(z, g * vd + b * vq, 0.0) + np.where(c, cd, 0.0) + np.where(w, pd, 0.0)
        i_q = np.where(z, g * vq - b * vd, 0.0) + np.where(c, cq, 0.0) + np.where(w, pq, 0.0)
        out: Array = np.concatenate([i_d, i_q], axis=-1)
        return out

    def current_rate(self, v: Array, vdot: Array, p: Array, q: Array) -> Array:
        """``d i_L/dt = (d i_L/d v) dv/dt`` [A/s] at constant load settings, batched like
        :meth:`current` (a constant-current load's rate is zero)."""
        n = len(self.model)
        vd, vq, ad, aq = v[..., :n], v[..., n:], vdot[..., :n], vdot[..., n:]
        sp, sq = p * self.s_base, q * self.s_base
        z, w = self.static_impedance, self.model == 2
        g, b = ph.admittance(sp, sq, self.v_rated)
        dd, dq, qd, qq = ph.constant_power_jacobian(
            sp, sq, np.where(w, vd, 1.0), np.where(w, vq, 0.0)
        )
        r_d = np.where(z, g * ad + b * aq, 0.0) + np.where(w, dd * ad + dq * aq, 0.0)
        r_q = np.where(z, g * aq - b * ad, 0.0) + np.where(w, qd * ad + qq * aq, 0.0)
        out: Array = np.concatenate([r_d, r_q], axis=-1)
        return out

    def jacobian(self, v: Array, p: Array, q: Array) -> Array:
        """``d i_L / d v`` [S], shape ``(2n, 2n)``, for one sample."""
        n = len(self.model)
        vd, vq = v[:n], v[n:]
        sp, sq = p * self.s_base, q * self.s_base
        z, w = self.static_impedance, self.model == 2
        g, b = ph.admittance(sp, sq, self.v_rated)
        dd, dq, qd, qq = ph.constant_power_jacobian(
            sp, sq, np.where(w, vd, 1.0), np.where(w, vq, 0.0)
        )
        J = np.zeros((2 * n, 2 * n))
        idx = np.arange(n)
        J[idx, idx] = np.where(z, g, 0.0) + np.where(w, dd, 0.0)
        J[idx, n + idx] = np.where(z, b, 0.0) + np.where(w, dq, 0.0)
        J[n + idx, idx] = np.where(z, -b, 0.0) + np.where(w, qd, 0.0)
        J[n + idx, n + idx] = np.where(z, g, 0.0) + np.where(w, qq, 0.0)
        return J


def build_loads(sc: Scenario, bus_ids: tuple[str, ...], changes: Sequence[LoadChange]) -> LoadSet:
    """The loads of a scenario and their compiled changes as per-sample knots."""
    by_id = {b.id: b for b in sc.buses}
    codes, kk, kp, kq = [], [], [], []
    for bus_id in bus_ids:
        load = by_id[bus_id].load
        codes.append(0 if load is None else MODELS.index(load.model))
        p = 0.0 if load is None else load.P
        q = 0.0 if load is None else load.Q
        knots: list[tuple[float, float, float]] = [(-2.0, p, q)]
        for c in sorted((c for c in changes if c.bus == bus_id), key=lambda c: c.k0):
            knots.append((c.k0 - 1.0, p, q))
            q = q if c.Q is None else c.Q
            if c.keep is not None:  # a shed: a share of whatever the load is then
                p, q = p * c.keep, q * c.keep
                knots.append((float(c.k0), p, q))
            elif c.P0 is None:
                p = c.P1
                knots.append((float(c.k0), p, q))
            else:
                knots.append((float(c.k0), c.P0, q))
                p = c.P1
                knots.append((float(c.k1), p, q))
        knots.sort(key=lambda t: t[0])
        kk.append(np.array([t[0] for t in knots]))
        kp.append(np.array([t[1] for t in knots]))
        kq.append(np.array([t[2] for t in knots]))
    return LoadSet(
        model=np.array(codes, dtype=np.intp),
        knots_k=tuple(kk),
        knots_p=tuple(kp),
        knots_q=tuple(kq),
        s_base=sc.base.s_base,
        v_rated=float(np.sqrt(2.0 / 3.0) * sc.base.v_ll_rms),
    )
