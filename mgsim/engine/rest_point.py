"""The rest point every linear path advances deviations from: the operating point of the
equilibrium equations where it is the sampled map's fixed point.

With linear loads, sampled control and the rotating-frame hold nothing moves within a sample
at a fixed point of the sampled map, so the fixed point is the equilibrium of the plant with
the control held, ``A_cl x + B_u u + e = 0``, ``u = D y + D_z z``, ``z = F y + F_z z``
(:mod:`mgsim.engine.equilibrium`). Those equations have the scenario's exact coefficients;
solved with residuals refined in extended precision they give the operating point to the
rounding of the data, where the solve of ``(I - Phi) X = c`` with a computed map is up to
1e-9 pu off (the proposed controller's slow sharing mode, condition 1e7).

Small dense models solve them with numpy (:func:`dense_operating_point`: a run imports no
scipy); from :data:`~mgsim.scenario.engine_choice.SHARED_NUMBERS_FROM_STATES` plant states up,
and on the sparse engine, with the sparse LU of :mod:`mgsim.engine.equilibrium`, on the same
numbers as the sparse engine.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import load_terms, ref_angle
from mgsim.engine.refinement import refined
from mgsim.scenario.engine_choice import SHARED_NUMBERS_FROM_STATES

Array = NDArray[np.float64]

AGREEMENT_PU = 1e-6
"""A map's computed fixed point further than this from the operating point [pu] means the
operating point is not its fixed point (kept as a guard: it never happens where
:func:`is_fixed_point` holds)."""


def is_fixed_point(model: Model) -> bool:
    """Whether the equilibrium of the plant with the control held is the fixed point of the
    model's sampled map: linear loads, sampled control and the rotating-frame hold (with the
    stationary-frame hold the inverter voltage turns within a sample)."""
    return (
        not model.loads.nonlinear
        and model.control == "sampled"
        and model.scenario.simulation.hold == "rotating_frame"
    )


def operating_point_at(model: Model, k: int) -> Array:
    """The operating point ``[x; z]`` [SI] of the setting at sample ``k``: numpy for small
    dense models, the sparse solve otherwise (module docstring).

    Raises
    ------
    ArithmeticError
        If the equilibrium equations are singular.
    """
    if model.plant.sparse or model.plant.nx >= SHARED_NUMBERS_FROM_STATES:
        from mgsim.engine.equilibrium import operating_point  # scipy.sparse on demand

        return operating_point(model, k)
    return dense_operating_point(model, k)


def refined_fixed_point(model: Model, k: int, computed: Array) -> Array:
    """The fixed point ``[x; z]`` [SI] of the sampled map in effect at sample ``k``: the
    operating point where it is the map's fixed point, else ``computed`` (the solve of
    ``(I - Phi) X = c`` with the computed map). Propagating the deviation from this point
    (``X_k+1 = X* + Phi (X_k - X*)``) makes every path rest at the same point."""
    if not is_fixed_point(model):
        return computed
    try:
        exact = operating_point_at(model, k)
    except ArithmeticError:
        return computed
    if np.max(np.abs(exact - computed) / model.scale) > AGREEMENT_PU:
        return computed
    return exact


def dense_operating_point(model: Model, k: int = 0) -> Array:
    """The operating point ``[x; z]`` [SI] of a dense model at sample ``k``: the equilibrium
    equations with ``u`` as an unknown (:func:`equilibrium_system`), solved by
    :func:`solve_scaled`.

    Raises
    ------
    ArithmeticError
        If the system is singular.
    """
    lhs, rhs, sc = equilibrium_system(model, k)
    out: Array = solve_scaled(lhs, rhs, sc)[: model.size]
    return out


def equilibrium_system(model: Model, k: int = 0) -> tuple[Array, Array, Array]:
    """``(lhs, rhs, scale)`` of the equilibrium of the plant with the control held at sample
    ``k``: ``A_cl x + B_u u + e = 0``, ``z = F y + F_z z``, ``u = D y + D_z z``, unknowns
    ``[x; z; u]`` [SI] and their per-unit bases ``scale``."""
    pl, law = model.plant, model.law
    nx, nz, nu = pl.nx, law.nz, 2 * pl.n
    p, q = model.loads.powers(np.array([k]))
    ref = model.references(np.array([k]))[0]
    Y, i0 = model.loads.linear_terms(p[0], q[0], ref_angle(model, ref))
    A_cl, e, My, my = load_terms(model, Y, i0, ref)
    F, D = np.asarray(law.F) @ My, np.asarray(law.D) @ My
    lhs = np.block(
        [
            [A_cl, np.zeros((nx, nz)), np.asarray(pl.net.B_u)],
            [-F, np.eye(nz) - law.F_z, np.zeros((nz, nu))],
            [-D, -np.asarray(law.D_z), np.eye(nu)],
        ]
    )
    rhs = np.concatenate([-e, law.F @ my, law.D @ my])
    sc = np.concatenate([model.scale, np.full(nu, pl.pu.v_base)])
    return lhs, rhs, sc


def solve_scaled(lhs: Array, rhs: Array, sc: Array) -> Array:
    """The solution of ``lhs x = rhs``: unknowns in per unit (bases ``sc``), rows scaled to
    1, numpy's LU refined with extended-precision residuals
    (:func:`mgsim.engine.refinement.refined`).

    Raises
    ------
    ArithmeticError
        If the system is singular.
    """
    cols = lhs * sc[None, :]
    row_scale = 1.0 / np.maximum(np.abs(cols).max(axis=1), 1e-300)
    A, b = cols * row_scale[:, None], rhs * row_scale
    A_ext, b_ext = A.astype(np.longdouble), b.astype(np.longdouble)
    try:
        x = refined(
            lambda r: np.linalg.solve(A, r), lambda x: b_ext - A_ext @ x.astype(np.longdouble), b
        )
    except np.linalg.LinAlgError:
        raise ArithmeticError("the closed loop has no unique operating point (singular)") from None
    if not np.all(np.isfinite(x)):
        raise ArithmeticError("the closed loop has no unique operating point (singular)")
    out: Array = x * sc
    return out
