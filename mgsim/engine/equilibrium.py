"""The operating point of a closed loop with linear loads, from the continuous-time
equilibrium: with the inverter voltage held (rotating-frame hold) nothing moves within a
sample at a fixed point of the sampled map, so the fixed point is the equilibrium of the plant
with the control held, ``A_cl x + B_u u + e = 0``, ``u = D y + D_z z``, ``z = F y + F_z z``,
``u`` kept as an unknown: eliminating it (the law closed into the plant rows, ``J`` of
:meth:`mgsim.engine.sparse.SparseModelTerms.jacobian`, whose products ``B_u K`` carry the
law's rounding into them) was measured 2e-10 pu off on three_dg, against 3e-14 here.
That system has the scenario's exact coefficients (no matrix exponential), so one sparse LU
solve refined with extended-precision residuals gives the operating point to round-off of its
data, even where the closed loop's slow sharing mode makes it ill-conditioned (condition 1e7 on
three_dg): the solve of ``(I - Phi) X = c`` with the computed map is off by up to 1e-9 pu
there.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.refinement import refined
from mgsim.engine.sparse import Sparse, SparseModelTerms

Array = NDArray[np.float64]


def operating_point(model: Model, k: int = 0, terms: SparseModelTerms | None = None) -> Array:
    """Closed-loop steady state ``[x; z]`` [SI] of the loads and references in effect at
    sample ``k`` (linear loads, sampled control, the rotating-frame hold; dense or sparse
    matrices): the equilibrium of the module docstring with ``y = M_y x + m_y``, unknowns in
    per unit, rows scaled to 1. ``terms`` may be shared between calls on one model.

    Raises
    ------
    ArithmeticError
        If the system is singular (no unique operating point).
    """
    terms = SparseModelTerms(model) if terms is None else terms
    law, nx, n = model.law, terms.nx, terms.n
    nz, nu = law.nz, 2 * n
    p, q = model.loads.powers(np.array([k]))
    ref = model.references(np.array([k]))[0]
    Yx, i0, A_cl, e = terms.closed_loads(p[0], q[0], ref)
    My, my = terms.measurements(Yx, i0, A_cl, e, ref)
    lhs = sp.block_array(
        [
            [A_cl, None, terms.B_u],
            [-(law.F @ My), sp.eye_array(nz) - law.F_z, Sparse((nz, nu))],
            [-(law.D @ My), -law.D_z, sp.eye_array(nu)],
        ],
        format="csc",
    )
    rhs = np.concatenate([-e, law.F @ my, law.D @ my])
    sc = np.concatenate([model.scale, np.full(nu, terms.v_base)])
    cols = sp.csc_array(lhs @ sp.diags_array(sc))  # unknowns in per unit
    row_scale = 1.0 / np.maximum(abs(cols).max(axis=1).toarray().ravel(), 1e-300)
    sol = _refined_solve(sp.csc_array(sp.diags_array(row_scale) @ cols), row_scale * rhs)
    out: Array = (sol * sc)[: nx + nz]
    return out


def _refined_solve(lhs: sp.csc_array, rhs: Array) -> Array:
    """``lhs^-1 rhs`` by sparse LU, refined with extended-precision residuals
    (:func:`mgsim.engine.refinement.refined`).

    Raises
    ------
    ArithmeticError
        If the matrix is singular (no unique operating point).
    """
    try:
        lu = spla.splu(lhs)
    except RuntimeError:  # "Factor is exactly singular"
        raise ArithmeticError("the closed loop has no unique operating point (singular)") from None
    coo = lhs.tocoo()
    data = coo.data.astype(np.longdouble)
    b = rhs.astype(np.longdouble)

    def residual(x: Array) -> NDArray[np.longdouble]:
        r = b.copy()
        np.subtract.at(r, coo.row, data * x[coo.col].astype(np.longdouble))
        return r

    x = refined(lu.solve, residual, rhs)
    if not np.all(np.isfinite(x)):
        raise ArithmeticError("the closed loop has no unique operating point (singular)")
    return x
