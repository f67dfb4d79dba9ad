"""The exact sampled-data engine against scipy's solve_ivp (Radau, rtol 1e-10).

Errors are compared in per unit of the scenario base.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from support import (
    ANALYTIC,
    PI,
    STEP,
    closed_loop_measurements,
    fake_secondary,
    fbl_continuous_rhs,
    fbl_inverter_voltage,
    fbl_reference_current,
    load_current,
    plant_rhs,
    restarted_pi_error,
    scenario,
    simulated,
)

from mgsim.assembly import build_model
from mgsim.control.base import MeasurementIndex
from mgsim.engine.closed_loop import closed_loop_map
from mgsim.engine.linear import scaled_map
from mgsim.engine.propagate import advance_constant, advance_varying, chebyshev_family
from mgsim.engine.run import simulate
from mgsim.physics.discretize import zoh

Array = NDArray[np.float64]
RTOL = 1e-10


def _radau(f: object, x0: Array, T: float, scale: Array) -> Array:
    sol = solve_ivp(f, (0.0, T), x0, method="Radau", rtol=RTOL, atol=RTOL * scale)
    assert sol.success
    out: Array = sol.y[:, -1]
    return out


@pytest.mark.slow
def test_open_loop_plant_with_held_inputs() -> None:
    sc = scenario()
    model = build_model(sc, secondary=fake_secondary())
    pl = model.plant
    f = plant_rhs(sc)
    rng = np.random.default_rng(3)
    K = 40
    u = rng.normal(size=(K, 2 * pl.n)) * 0.2 * pl.pu.v_base
    p, q = np.array([0.51, 0.51, 0.60]), np.zeros(3)
    Y, _ = model.loads.linear_terms(p, q, np.zeros(3))
    A = pl.net.A.copy()
    A[:, 2 * pl.n : 4 * pl.n] += pl.net.B_L @ Y
    Ad, Bd = zoh(A, pl.net.B_u, model.T_s)
    phis = np.zeros((K, pl.nx + 1, pl.nx + 1))
    phis[:, : pl.nx, : pl.nx] = Ad
    phis[:, : pl.nx, -1] = u @ Bd.T
    phis[:, -1, -1] = 1.0
    x0 = rng.normal(size=pl.nx) * 0.3 * pl.scale
    stored = np.arange(K + 1, dtype=np.int64)
    deltas = phis - np.eye(pl.nx + 1)  # the engine advances X + (Phi - I) X
    ours, _ = advance_varying(lambda a, b: deltas[a:b], np.append(x0, 1.0), 0, K, stored, chunk=16)
    x = x0
    worst = 0.0
    for k in range(K):
        x = _radau(lambda t, y, k=k: f(y, u[k], load_current(sc, y, p, q)), x, model.T_s, pl.scale)
        worst = max(worst, float(np.max(np.abs(ours[k, :-1] - x) / pl.scale)))
    assert worst < 1e-7, worst


@pytest.mark.slow
def test_closed_loop_with_continuous_time_controller() -> None:
    """Eqs (14)/(17) applied continuously (analytic d i*/dt): the engine's exact propagator
    on the composed matrix against Radau on the per-component implementation."""
    sc = scenario(controller=ANALYTIC)
    model = build_model(sc, secondary=fake_secondary())
    pl, law = model.plant, model.law
    nx = pl.nx
    mi = MeasurementIndex(nx, pl.n)
    p, q = np.array([0.51, 0.51, 0.60]), np.zeros(3)
    ref = model.references(np.array([0]))[0]
    A_cl, My = closed_loop_measurements(model, p, q)
    Dr = law.D[:, mi.ref] @ ref
    Ac = A_cl + pl.net.B_u @ law.D @ My
    bc = pl.net.B_u @ Dr
    M = np.zeros((nx + 1, nx + 1))
    M[:nx, :nx], M[:nx, nx] = Ac, bc
    phi = scipy.linalg.expm(M * model.T_s)
    a = pl.topology.a_ij * sc.controller.K_v  # type: ignore[union-attr]
    closed = fbl_continuous_rhs(sc, a, lambda t: (p, q), lambda t: ref)
    # start from the closed loop's equilibrium, perturbed by 0.02 pu
    xe = np.linalg.solve(Ac, -bc)
    rng = np.random.default_rng(4)
    x0 = xe + rng.normal(size=nx) * 0.02 * pl.scale
    K, stride = 200, 7
    stored = np.arange(0, K + 1, stride, dtype=np.int64)
    ours, _ = advance_constant(phi - np.eye(nx + 1), np.append(x0, 1.0), 0, K, stored)
    sol = solve_ivp(
        closed,
        (0.0, K * model.T_s),
        x0,
        method="Radau",
        rtol=RTOL,
        atol=RTOL * pl.scale,
        t_eval=stored[1:] * model.T_s,
    )
    assert sol.success
    err = np.max(np.abs(ours[:, :-1] - sol.y.T) / pl.scale)
    assert err < 1e-7, err


@pytest.mark.slow
def test_sampled_closed_loop_fbl_matches_restarted_radau() -> None:
    sc = scenario(events=STEP, horizon=0.008)
    model, res = simulated(sc)
    pl, n, f = model.plant, model.plant.n, plant_rhs(sc)
    a = pl.topology.a_ij * sc.controller.K_v  # type: ignore[union-attr]
    x = res.x[0].copy()
    iL0 = load_current(sc, x, np.array([0.51, 0.51, 0.6]), np.zeros(3))
    prev = fbl_reference_current(sc, x, iL0, model.references(np.array([0]))[0], a)
    worst_x = worst_u = 0.0
    for k in range(model.n_samples):
        p = np.array([0.61 if k >= 30 else 0.51, 0.51, 0.6])
        ref = model.references(np.array([k]))[0]
        iL = load_current(sc, x, p, np.zeros(3))
        i_star = fbl_reference_current(sc, x, iL, ref, a)
        va = fbl_inverter_voltage(sc, x, i_star, (i_star - prev) / model.T_s)
        prev = i_star
        worst_u = max(worst_u, float(np.max(np.abs(va - res.u[k])) / pl.pu.v_base))
        x = _radau(
            lambda t, y, va=va, p=p: f(y, va, load_current(sc, y, p, np.zeros(3))),
            x,
            model.T_s,
            pl.scale,
        )
        worst_x = max(worst_x, float(np.max(np.abs(x - res.x[k + 1]) / pl.scale)))
    assert n == 3
    assert worst_x < 1e-7, worst_x
    assert worst_u < 1e-7, worst_u


@pytest.mark.slow
def test_sampled_closed_loop_pi_matches_restarted_radau() -> None:
    sc = scenario(controller=PI, events=STEP, horizon=0.008)
    model, res = simulated(sc)
    plant = plant_rhs(sc)
    worst = restarted_pi_error(
        model, res, lambda k: np.array([0.61 if k >= 30 else 0.51, 0.51, 0.6]), lambda k: plant
    )
    assert worst < 1e-7, worst


@pytest.mark.slow
def test_ramp_interpolant_matches_direct_exponentials() -> None:
    events = "[{kind: load_ramp, start: 1 ms, end: 6 ms, bus: B2, P_from: 0.51, P_to: 0.9}]"
    sc = scenario(events=events, horizon=0.008)
    model = build_model(sc, secondary=fake_secondary())
    ref = model.references(np.array([10]))[0]
    k0, k1 = 10, 60
    fam = chebyshev_family(lambda s: scaled_map(model, k0 + s * (k1 - k0), ref))
    ks = np.arange(k0, k1)
    got = fam((ks - k0) / (k1 - k0))
    worst = 0.0
    for j, k in enumerate(ks):
        direct = scaled_map(model, float(k), ref)
        worst = max(worst, float(np.max(np.abs(got[j] - direct))))
    assert worst < 1e-12, worst
    # and the whole run against a per-sample loop of direct maps
    res = simulate(model)
    X = np.append(np.concatenate([res.x[0], res.z[0]]) / model.scale, 1.0)
    sc_full = np.append(model.scale, 1.0)
    worst_run = 0.0
    for kk in range(model.n_samples):
        p, q = model.loads.powers(np.array([kk]))
        phi = closed_loop_map(model, p[0], q[0], model.references(np.array([kk]))[0])
        X = (phi * (sc_full[None, :] / sc_full[:, None])) @ X
        err = np.max(np.abs(X[: model.plant.nx] - res.x[kk + 1] / model.plant.scale))
        worst_run = max(worst_run, float(err))
    assert worst_run < 1e-11, worst_run


def test_no_events_stays_put() -> None:
    for ctl in (scenario().controller, None):
        sc = (
            scenario(horizon=0.5, stride=10)
            if ctl is not None
            else scenario(controller=PI, horizon=0.5, stride=10)
        )
        res = simulate(build_model(sc, secondary=fake_secondary()))
        dev = np.max(np.abs(res.x - res.x[0]) / res.model.plant.scale)
        assert dev < 1e-10, dev
