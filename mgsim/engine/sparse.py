"""The large-system path: every matrix sparse, each sample advanced by the action of the exact
one-sample map on the state, never forming the map.

Over sample ``[t_k, t_k+1)`` the plant with the linear loads closed in is
``dx/dt = A_cl x + B_u u + e`` with the inverter voltage ``u`` held (and, with
``simulation.hold: stationary_frame``, turning as ``du/dt = W u``). The state at the end of
the sample is the first block of ``exp(T_s M) [x; u; 1]`` with the augmented generator
``M = [[A_cl, B_u, e], [0, W, 0], [0, 0, 0]]`` in per unit, computed by the truncated Taylor
series of :mod:`mgsim.physics.expm_action` (Al-Mohy and Higham 2011): its degree and scaling
are chosen once per segment from the 1-norms of the balanced ``M``, for a backward error
below the unit round-off (``||Delta M|| <= 2^-53 ||M||``). The control law acts at the
sample with its sparse matrices, ``u = D y + D_z z``, ``z+ = F y + F_z z``, on the
measurements ``y = [x; i_L; di_L/dt; r]`` with ``i_L = Y v + i_0``.

:func:`step` takes the states as columns of a block. Load ramps rebuild the sample system at
every sample (one at a time, never the ramp's all at once) and keep the degree and scaling
chosen for the larger of the ramp's two ends (``A_cl`` is affine in the load, so its norm is
bounded by the ends').
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import ref_angle
from mgsim.engine.limiter_law import limited_output, limited_update
from mgsim.physics.csr_column import column_product
from mgsim.physics.discretize import dq_rotation, dq_rotation_generator
from mgsim.physics.expm_action import TaylorAction, taylor_action

Array = NDArray[np.float64]
Sparse: TypeAlias = sp.csr_array


@dataclass(frozen=True)
class SampleSystem:
    """The plant + loads of one setting (loads, references) in the form one sample needs.

    Attributes
    ----------
    A_cl
        ``dx/dt = A_cl x + B_u u + e`` [1/s] (the plant with the loads closed in).
    action
        ``exp(T_s M)`` of the augmented per-unit generator, as an action on blocks.
    G, g
        The control law on the closed-loop state: ``[u; z+] = G [x; z] + g`` [V, SI], from
        ``u = D y + D_z z``, ``z+ = F y + F_z z`` and ``y = M_y x + m_y`` (the inverter voltage
        with the hold's angle advance).
    """

    A_cl: Sparse
    action: TaylorAction
    G: Sparse
    g: Array
    My: Sparse | None = None
    """The measurements ``y = M_y x + m_y`` (kept for the limited law)."""
    my: Array | None = None
    rest: Array | None = None
    """The operating point ``[x; z]`` [SI] of a constant setting, column ``(N, 1)``: the
    unlimited samples advance the deviation from it (None: a ramp's sample)."""


class SparseModelTerms:
    """The pieces of a sparse model shared by every sample: selectors, scales, the hold."""

    def __init__(self, model: Model) -> None:
        pl = model.plant
        n, nx = pl.n, pl.nx
        self.model = model
        self.n, self.nx = n, nx
        sv = np.arange(nx)[pl.layout.span("v_od", "v_oq")]
        self.S_v = Sparse((np.ones(2 * n), (np.arange(2 * n), sv)), shape=(2 * n, nx))
        self.A = Sparse(pl.net.A)
        self.B_u = Sparse(pl.net.B_u)
        self.B_L = Sparse(pl.net.B_L)
        self.scale = np.asarray(model.scale[:nx], dtype=np.float64)
        self.v_base = float(pl.pu.v_base)
        sim = model.scenario.simulation
        stationary = sim.hold == "stationary_frame"
        self.W = Sparse(dq_rotation_generator(n, pl.pu.omega)) if stationary else None
        angle = 0.5 * pl.pu.omega * model.T_s if sim.hold_compensation == "half_sample" else 0.0
        self.R = Sparse(dq_rotation(n, angle)) if stationary and angle != 0.0 else None
        self.limited = model.limits is not None and model.law.stage is not None

    def loads(self, p: Array, q: Array, ref: Array) -> tuple[Sparse, Array]:
        """``(Yx, i0)`` of load powers ``p, q`` [pu] at references ``ref`` [V]."""
        n = self.n
        g, b, i0 = self.model.loads.affine_parts(p, q, ref_angle(self.model, ref))
        idx = np.arange(n)
        rows = np.concatenate([idx, idx, n + idx, n + idx])
        cols = np.concatenate([idx, n + idx, idx, n + idx])
        Y = Sparse((np.concatenate([g, b, -b, g]), (rows, cols)), shape=(2 * n, 2 * n))
        return Sparse(Y @ self.S_v), i0

    def generator(self, A_cl: Sparse, e: Array) -> Sparse:
        """The augmented generator ``M`` of ``[x / scale; u / v_base; 1]`` [1/s]."""
        nx, nu = self.nx, 2 * self.n
        W = self.W if self.W is not None else Sparse((nu, nu))
        M = sp.block_array(
            [
                [A_cl, self.B_u, Sparse(e[:, None])],
                [None, W, None],
                [Sparse((1, nx)), None, Sparse((1, 1))],
            ],
            format="csr",
        )
        sc = np.concatenate([self.scale, np.full(nu, self.v_base), [1.0]])
        return Sparse(sp.diags_array(1.0 / sc) @ M @ sp.diags_array(sc))

    def closed_loads(self, p: Array, q: Array, ref: Array) -> tuple[Sparse, Array, Sparse, Array]:
        """``(Yx, i0, A_cl, e)``: the loads of powers ``p, q`` [pu] at references ``ref`` [V]
        closed into the plant, ``i_L = Yx x + i0``, ``dx/dt = A_cl x + B_u u + e``."""
        Yx, i0 = self.loads(p, q, ref)
        A_cl = Sparse(self.A + self.B_L @ Yx)
        return Yx, i0, A_cl, np.asarray(self.B_L @ i0, dtype=np.float64)

    def measurements(
        self, Yx: Sparse, i0: Array, A_cl: Sparse, e: Array, ref: Array
    ) -> tuple[Sparse, Array]:
        """``(M_y, m_y)`` of the measurements ``y = [x; i_L; di_L/dt; r] = M_y x + m_y`` (the
        rate exact: ``v`` does not depend on ``u`` directly)."""
        nx, nu = self.nx, 2 * self.n
        My = sp.vstack([sp.eye_array(nx), Yx, Yx @ A_cl, Sparse((nu, nx))], format="csr")
        return My, np.concatenate([np.zeros(nx), i0, Yx @ e, ref])

    def system(
        self, p: Array, q: Array, ref: Array, like: TaylorAction | None = None
    ) -> SampleSystem:
        """The sample system of one setting; its action's parameters chosen here, or those of
        ``like`` (a ramp's samples)."""
        Yx, i0, A_cl, e = self.closed_loads(p, q, ref)
        M = self.generator(A_cl, e)
        T = self.model.T_s
        if like is None:
            action = taylor_action(M, T, balance=True)
        else:
            action = TaylorAction(M, T, like.m, like.s, like.shift, like.tol, like.d)
        My, my = self.measurements(Yx, i0, A_cl, e, ref)
        G, g = self.law_on_state(My, my)
        return SampleSystem(A_cl, action, G, g, My, my)

    def law_on_state(self, My: Sparse, my: Array) -> tuple[Sparse, Array]:
        """``G, g`` of :class:`SampleSystem`: the measurements closed into the law once per
        setting, so a sample costs one sparse product."""
        law = self.model.law
        D, D_z = Sparse(law.D @ My), Sparse(law.D_z)
        d0 = np.asarray(law.D @ my, dtype=np.float64)
        if self.R is not None:  # the hold's angle advance of the command
            D, D_z, d0 = Sparse(self.R @ D), Sparse(self.R @ D_z), self.R @ d0
        G = sp.block_array([[D, D_z], [Sparse(law.F @ My), Sparse(law.F_z)]], format="csr")
        return Sparse(G), np.concatenate([d0, np.asarray(law.F @ my, dtype=np.float64)])

    def jacobian(self, A_cl: Sparse, G: Sparse) -> sp.csc_array:
        """``J = [[A_cl + B_u K_x, B_u K_z], [F_x, F_z - I]]`` of the law ``G = [[K_x, K_z],
        [F_x, F_z]]`` held over the sample: ``J [x; z] + [e + B_u g_u; g_z]`` is the rate
        of the plant and the controller states' change over a sample (zero at an operating
        point; ``Phi - I = diag(T phi_1(A_cl T), I) J`` for the rotating-frame hold)."""
        nx, nu = self.nx, 2 * self.n
        K, F = G[:nu], G[nu:]
        return sp.csc_array(
            sp.vstack(
                [
                    sp.hstack([A_cl + self.B_u @ K[:, :nx], self.B_u @ K[:, nx:]]),
                    sp.hstack([F[:, :nx], F[:, nx:] - sp.eye_array(F.shape[0])]),
                ],
                format="csc",
            )
        )


def limited_law(terms: SparseModelTerms, sys: SampleSystem, X: Array) -> Array:
    """``[u; z+]`` of the limited law (:mod:`mgsim.engine.limiter_law`) at the SI states
    ``X`` (columns): the current references and voltages scaled down to their limits."""
    model, nx = terms.model, terms.nx
    assert sys.My is not None and sys.my is not None
    y = (sys.My @ X[:nx] + sys.my[:, None]).T
    z = X[nx:].T
    out = limited_output(model, y, z)
    u = out.u if terms.R is None else out.u @ terms.R.T
    uz: Array = np.hstack([u, limited_update(model, y, z, out)]).T
    return uz


def step(terms: SparseModelTerms, sys: SampleSystem, X: Array) -> Array:
    """One sample of the SI closed-loop states ``X = [x; z]``, columns of ``(N, p)`` (with
    inverter limits, the limited law). Without limits, a constant setting advances the
    deviation from its operating point, ``X+ = X* + Phi (X - X*)`` (the action on
    ``[dx; du; 0]``), so a run at rest stays there whatever the action's rounding."""
    if terms.limited or sys.rest is None:
        uz = limited_law(terms, sys, X) if terms.limited else sys.G @ X + sys.g[:, None]
        return _advance(terms, sys, X, uz, 1.0)
    dX = X - sys.rest  # its series truncated on its own scale (docs/engine.md, "Large networks")
    uz = column_product(sys.G, dX) if dX.shape[1] == 1 else sys.G @ dX
    out: Array = sys.rest + _advance(terms, sys, dX, uz, 0.0)
    return out


def action_input(terms: SparseModelTerms, X: Array, uz: Array, one: float) -> Array:
    """The action's input ``[x / scale; u / V_base; one]`` of the states ``X`` and the
    law's ``[u; z+]`` (columns)."""
    nx, nu = terms.nx, 2 * terms.n
    return np.vstack(
        [X[:nx] / terms.scale[:, None], uz[:nu] / terms.v_base, np.full((1, X.shape[1]), one)]
    )


def _advance(terms: SparseModelTerms, sys: SampleSystem, X: Array, uz: Array, one: float) -> Array:
    """``[x+; z+]`` from the states ``X``, the law's ``[u; z+]`` and the affine entry ``one``
    (0 for deviations)."""
    nx, nu = terms.nx, 2 * terms.n
    w = action_input(terms, X, uz, one)
    out: Array = np.vstack([sys.action.apply(w)[:nx] * terms.scale[:, None], uz[nu:]])
    return out
