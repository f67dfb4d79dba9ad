"""The genset path: each control sample integrated by a second-order exponential method
with a frozen Jacobian, exact on the linear network.

Over a sample the inverter voltages are held (ZOH) and the plant is ``dx/dt = G(x) + b``,
``G(x) = A_cl x + N(x)`` (:mod:`mgsim.engine.genset_field`), ``b = B_u u_k + e_k``. With a
frozen linear operator ``L = A_cl + dN/dx`` taken at a refresh (every :data:`REFRESH_SAMPLES`
samples and at every segment's start) and the remainder ``r(x) = G(x) - L x``, each of the
``substeps`` steps of ``h = T_s / substeps`` is the two-step exponential Adams-Bashforth
(ETD2, S. M. Cox and P. C. Matthews, J. Comput. Phys. 176, 2002)::

    x+ = x + h phi_1(h L) (G(x) + b) + h phi_2(h L) (r(x) - r(x-)),

``x-`` the state one step back (a segment's first step drops the last term: exponential
Euler). It is exact where the field is linear (``r`` constant), whatever ``L``, and second
order in the remainder's change; ``phi_1, phi_2`` come from one exponential of order ``3 nx``
per refresh (:func:`mgsim.physics.expm.expm`), so a sample costs matrix-vector products and
one evaluation of the machines. At rest ``G(x) + b = 0`` and the state does not move.
docs/engine.md gives the error against ``solve_ivp`` Radau by substeps and refresh interval.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import load_terms, ref_angle
from mgsim.engine.genset_field import GensetField
from mgsim.engine.nonlinear import limited_control
from mgsim.model.gensets import PREFIX
from mgsim.physics.backend import dense
from mgsim.physics.expm import expm
from mgsim.schedule import Segment

Array = NDArray[np.float64]

SUBSTEPS = 1
"""Steps per control sample."""

REFRESH_SAMPLES = 200
"""Samples between refreshes of the frozen Jacobian (and of its exponentials)."""


def phi_functions(L: Array, h: float) -> tuple[Array, Array]:
    """``(h phi_1(h L), h phi_2(h L))`` from the exponential of the block matrix
    ``[[h L, I, 0], [0, 0, I], [0, 0, 0]]`` (its first block row is ``e^{hL}, phi_1,
    phi_2``)."""
    size = len(L)
    first, second, third = (slice(j * size, (j + 1) * size) for j in range(3))
    M = np.zeros((3 * size, 3 * size))
    M[first, first] = h * L
    M[first, second] = np.eye(size)
    M[second, third] = np.eye(size)
    E = expm(M)
    return h * E[first, second], h * E[first, third]


def dispatch_steps(model: Model) -> Callable[[int, Array], Array]:
    """``step(k, x)``: the plant state ``x`` [SI] at sample ``k`` with each genset's power
    reference moved by the change of its ``P_G*`` at a secondary update applied there (the
    governor follows the secondary's dispatch; ``x`` unchanged elsewhere)."""
    rotors = model.plant.gensets
    assert rotors is not None
    lay = model.plant.layout
    at = np.array([lay.index(PREFIX + "P_ref", d) for d in rotors.ids], dtype=np.intp)
    shares = np.stack([u.P_ref[rotors.at] for u in model.updates])  # [pu of s_base]
    per_machine = model.plant.pu.s_base / rotors.s_rated
    applies = {int(k): j for j, k in enumerate(model.apply_k) if j > 0}

    def step(k: int, x: Array) -> Array:
        j = applies.get(k)
        if j is None:
            return x
        out = x.copy()
        out[at] += (shares[j] - shares[j - 1]) * per_machine
        return out

    return step


class GensetPath:
    """The genset path of one model (one network): :meth:`advance` steps the scaled
    homogeneous state ``[X / scale; 1]`` through a segment, sample by sample."""

    def __init__(
        self, model: Model, substeps: int = SUBSTEPS, refresh: int = REFRESH_SAMPLES
    ) -> None:
        self.model = model
        self.field = GensetField(model)
        self.control = limited_control(model)
        self.h = model.T_s / substeps
        self.substeps = substeps
        self.refresh = refresh
        self.B_u = np.asarray(dense(model.plant.net.B_u))
        self._loads: dict[bytes, tuple[Array, Array, Array, Array]] = {}
        self._frozen: tuple[Array, Array, Array] | None = None  # L, h phi_1, h phi_2 [SI]
        self._age = 0
        self._last: tuple[Array, int, Array, Array | None] | None = None
        self._starts = {s.first for s in model.schedule.segments()}
        self._dispatch = dispatch_steps(model)

    def _load_terms(self, p: Array, q: Array, ref: Array) -> tuple[Array, Array, Array, Array]:
        """``(A_cl, e, M_y, m_y)`` of one load setting and references (cached)."""
        key = p.tobytes() + q.tobytes() + ref.tobytes()
        found = self._loads.get(key)
        if found is None:
            Y, i0 = self.model.loads.linear_terms(p, q, ref_angle(self.model, ref))
            A_cl, e, My, my = load_terms(self.model, Y, i0, ref)
            found = self._loads[key] = (np.asarray(dense(A_cl)), e, My, my)
        return found

    def _freeze(self, A_cl: Array, x: Array) -> None:
        """A new frozen operator ``L`` at ``x`` [SI] and its phi-functions, computed on the
        per-unit scaled operator (far better conditioned than SI)."""
        s = self.field.scale
        L = A_cl + self.field.jacobian(x)
        P1, P2 = phi_functions(L * (s[None, :] / s[:, None]), self.h)
        back = s[:, None] / s[None, :]
        self._frozen = (L, P1 * back, P2 * back)
        self._age = 0

    def _control(self, y: Array, z: Array) -> tuple[Array, Array]:
        law = self.model.law
        if self.control is not None:
            return self.control(y, z)
        return law.D @ y + law.D_z @ z, law.F @ y + law.F_z @ z

    def advance(self, X: Array, seg: Segment, stored: NDArray[np.int64]) -> tuple[Array, Array]:
        """Advance the scaled homogeneous state through one segment (or chunk of one)."""
        model, k0, k1 = self.model, seg.first, seg.last
        sc, nx = model.scale, model.plant.nx
        carried = self._last is not None and self._last[0] is X and self._last[1] == k0
        carried = carried and k0 not in self._starts  # a new segment: a new operator
        si = X[:-1] * sc
        x, z = si[:nx], si[nx:]
        prev: Array | None = None  # [x; G(x)] one step back, within a segment only
        if carried and self._last is not None:
            x, z, prev = self._last[2][:nx], self._last[2][nx:], self._last[3]
        ks = np.arange(k0, k1)
        P, Q = model.loads.powers(ks)
        R = model.references(ks)
        out = np.empty((k1 - k0, len(si)))
        for i in range(k1 - k0):
            x = self._dispatch(k0 + i, x)
            A_cl, e, My, my = self._load_terms(P[i], Q[i], R[i])
            if self._frozen is None or self._age >= self.refresh or (i == 0 and not carried):
                self._freeze(A_cl, x)
                if i == 0 and not carried:
                    prev = None
            u, z = self._control(My @ x + my, z)
            x, prev = self._sample(A_cl, self.B_u @ u + e, x, prev)
            self._age += 1
            out[i, :nx], out[i, nx:] = x, z
        X1 = np.append(out[-1] / sc, 1.0) if len(out) else X
        self._last = (X1, k1, out[-1].copy() if len(out) else si, prev)
        lo, hi = np.searchsorted(stored, [k0 + 1, k1 + 1])
        rec = out[stored[lo:hi] - k0 - 1] / sc
        return np.hstack([rec, np.ones((len(rec), 1))]), X1

    def _sample(self, A_cl: Array, b: Array, x: Array, prev: Array | None) -> tuple[Array, Array]:
        """The ``substeps`` ETD2 steps of one sample from ``x`` [SI] with the held input
        ``b``; ``prev`` is ``[x; G(x)]`` one step back (None: none), so the remainder's change
        is taken with the operator frozen now. Returns the state and ``[x; G(x)]`` of its
        last step."""
        assert self._frozen is not None
        L, P1, P2 = self._frozen
        for _ in range(self.substeps):
            G = A_cl @ x + self.field(x)
            step = P1 @ (G + b)
            if prev is not None:
                step += P2 @ ((G - prev[1]) - L @ (x - prev[0]))
            prev = np.stack([x, G])
            x = x + step
        assert prev is not None
        return x, prev
