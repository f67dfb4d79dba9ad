"""The initial state: the operating point of plant + controllers for the references and loads
at ``t = 0`` (the paper's runs "start from the steady state").

Linear loads: the fixed point of the sampled closed loop, ``(I - Phi) X = c``, solved
directly, so that a run without events stays put to round-off on the dense path; on the sparse
path (no map is formed) the continuous-time equilibrium of the plant with the control held
(:mod:`mgsim.engine.equilibrium`). Constant-power
loads: Newton's method on the equilibrium of the plant with the control held,
``A x + B_u u + B_L i_L(v) = 0`` together with ``u = D y + D_z z`` and ``z = F y + F_z z``
(at a fixed point ``di_L/dt = 0``), started from the solution with the constant-power loads
replaced by constant impedances of the same rating. At a fixed point the state does not move
within a sample, so this equilibrium is also the fixed point of the sampled map.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.control.base import MeasurementIndex
from mgsim.engine.closed_loop import affine_load_increment, fixed_point, ref_angle
from mgsim.engine.limited import LimitedStartError, active, limited_fixed_point
from mgsim.engine.linear import scaled_increment
from mgsim.engine.rest_point import refined_fixed_point
from mgsim.physics.errors import SteadyStateError as SteadyStateError  # re-exported

Array = NDArray[np.float64]


def steady_state(model: Model, tol: float = 1e-13, max_iter: int = 50) -> Array:
    """Closed-loop steady state ``[x; z]`` [SI] at sample 0.

    Raises
    ------
    SteadyStateError
        If the sampled closed loop has an eigenvalue at 1 (no unique fixed point) or the
        Newton iteration for constant-power loads does not converge.
    """
    ref = model.references(np.array([0]))[0]
    if model.plant.gensets is not None:
        from mgsim.engine.genset_start import genset_operating_point

        return _unlimited(model, genset_operating_point(model))
    if not model.loads.nonlinear:
        X0 = _linear_fixed_point(model, ref)
        if model.plant.sparse:  # no limited fixed point on the sparse engine
            return _unlimited(model, X0)
        if model.limits is not None and model.law.stage is not None:
            return limited_fixed_point(model, X0)
        return X0
    linear = dataclasses.replace(
        model,
        loads=dataclasses.replace(
            model.loads, model=np.where(model.loads.model == 2, 0, model.loads.model)
        ),
    )
    X = _linear_fixed_point(linear, ref)
    pl, law, n, nx = model.plant, model.law, model.plant.n, model.plant.nx
    mi = MeasurementIndex(nx, n)
    p, q = model.loads.powers(np.array([0]))
    p0, q0 = p[0], q[0]
    ang = ref_angle(model, ref)
    N = nx + law.nz
    sc = model.scale
    last = np.inf
    sv = pl.layout.span("v_od", "v_oq")
    for _ in range(max_iter):
        x, z = X[:nx], X[nx:]
        v = x[sv]
        iL = model.loads.current(v, p0, q0, ang)
        Jg = model.loads.jacobian(v, p0, q0)
        y = np.concatenate([x, iL, np.zeros(2 * n), ref])
        dy = np.zeros((mi.size, nx))
        dy[mi.x] = np.eye(nx)
        dy[mi.i_load, sv] = Jg
        u = law.D @ y + law.D_z @ z
        res = np.concatenate(
            [pl.net.A @ x + pl.net.B_u @ u + pl.net.B_L @ iL, law.F @ y + law.F_z @ z - z]
        )
        jac = np.zeros((N, N))
        jac[:nx, :nx] = pl.net.A + pl.net.B_u @ law.D @ dy
        jac[:nx, sv] += pl.net.B_L @ Jg
        jac[:nx, nx:] = pl.net.B_u @ law.D_z
        jac[nx:, :nx] = law.F @ dy
        jac[nx:, nx:] = law.F_z - np.eye(law.nz)
        # Newton step on the per-unit scaled system (far better conditioned than SI)
        step = np.linalg.solve(jac * (sc[None, :] / sc[:, None]), -res / sc) * sc
        X = X + step
        size = float(np.max(np.abs(step) / sc))
        if size <= tol or (size <= 1e-8 and size >= 0.5 * last):
            return _unlimited(model, _polish(model, X, ref, p0, q0))
        last = size
    raise SteadyStateError("Newton's method found no steady state for the constant-power loads")


def _unlimited(model: Model, X: Array) -> Array:
    """``X`` if no limiter acts there.

    Raises
    ------
    LimitedStartError
        If one does: with constant-power loads or on the sparse engine the limited
        equilibrium is not computed.
    """
    limited = model.limits is not None and model.law.stage is not None
    if limited and active(model, np.array([0], dtype=np.int64), X[None])[0]:
        raise LimitedStartError(
            "the initial operating point is beyond an inverter limit; with "
            "constant-power loads or the sparse engine mgsim does not compute the limited "
            "operating point: raise the limit or lower the initial load"
        )
    return X


def linearized_step(model: Model, X: Array, ref: Array, p: Array, q: Array) -> tuple[Array, Array]:
    """One Newton step on the sampled map itself: the loads linearized at the voltages of
    ``X`` [SI] (``i_L ~ g(v0) + J (v - v0)``, exact at the fixed point), the fixed point of
    that map (far better conditioned than the continuous-time equations). Returns ``(the
    fixed point [SI], the map's scaled increment Phi~ - I)``."""
    v = X[model.plant.layout.span("v_od", "v_oq")]
    J = model.loads.jacobian(v, p, q)
    i0 = model.loads.current(v, p, q, ref_angle(model, ref)) - J @ v
    sc = np.append(model.scale, 1.0)
    delta = affine_load_increment(model, J, i0, ref) * (sc[None, :] / sc[:, None])
    return fixed_point(delta) * model.scale, delta


def _polish(model: Model, X: Array, ref: Array, p: Array, q: Array, steps: int = 2) -> Array:
    """``steps`` of :func:`linearized_step` from ``X`` [SI]."""
    for _ in range(steps):
        X, _ = linearized_step(model, X, ref, p, q)
    return X


def _linear_fixed_point(model: Model, ref: Array) -> Array:
    if model.plant.sparse:
        from mgsim.engine.equilibrium import operating_point  # scipy.sparse.linalg on demand

        try:
            return operating_point(model)
        except ArithmeticError:
            raise SteadyStateError(
                "the closed loop has no unique operating point (a singular equilibrium)"
            ) from None
    try:
        Xs = fixed_point(scaled_increment(model, 0, ref))
    except np.linalg.LinAlgError:
        raise SteadyStateError(
            "the sampled closed loop has no unique fixed point (an eigenvalue at 1)"
        ) from None
    return refined_fixed_point(model, 0, Xs * model.scale)
