"""``simulation.control: continuous``: the exact LTI engine against solve_ivp (Radau) on
per-component implementations of eqs (1)-(6), (14), (17) and the PI (tests/test_engine_support)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from test_engine_support import (
    PI,
    fake_secondary,
    fbl_inverter_voltage,
    fbl_reference_current,
    load_current,
    pi_step,
    plant_rhs,
    scenario,
)

from mgsim.engine.run import SimulationError, simulate
from mgsim.model.model import build_model
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]
ANALYTIC = (
    "{kind: consensus_fbl, a_ij: 0.7, di_ref_dt: analytic, consensus_sign: minus,"
    " a_ij_scale: relative_to_K_v}"
)
STEP = "[{kind: load_step, time: 3 ms, bus: B1, P: 0.61}]"


def _continuous(sc: Scenario) -> Scenario:
    return sc.model_copy(
        update={"simulation": sc.simulation.model_copy(update={"control": "continuous"})}
    )


def _loads(t: float) -> Array:
    return np.array([0.61 if t >= 3e-3 else 0.51, 0.51, 0.6])


def _integrate(f: object, y0: Array, scale: Array, t_eval: Array) -> Array:
    """Radau in two pieces, restarted at the step (3 ms)."""
    out = []
    y = y0
    for a, b in ((0.0, 3e-3), (3e-3, float(t_eval[-1]))):
        ts = t_eval[(t_eval > a + 1e-12) & (t_eval <= b + 1e-12)]
        sol = solve_ivp(
            f,
            (a, b),
            y,
            method="Radau",
            rtol=1e-10,
            atol=1e-10 * scale,
            t_eval=ts,
            dense_output=True,
        )
        assert sol.success
        out.append(sol.y.T)
        y = sol.sol(b)
    return np.vstack(out)


def test_continuous_fbl_matches_radau() -> None:
    sc = _continuous(scenario(controller=ANALYTIC, events=STEP, horizon=0.008))
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    pl, n = model.plant, model.plant.n
    f = plant_rhs(sc)
    a = pl.topology.a_ij * 250.0
    q = np.zeros(3)

    def closed(t: float, x: Array) -> Array:
        p = _loads(t)
        ref = model.references(np.array([int(np.floor(t / model.T_s))]))[0]
        iL = load_current(sc, x, p, q)
        i_star = fbl_reference_current(sc, x, iL, ref, a)
        fx = f(x, np.zeros(2 * n), iL)  # v_a does not enter the rows i* depends on
        h = 1e-6
        xp, xm = x + h * fx, x - h * fx
        dis = (
            fbl_reference_current(sc, xp, load_current(sc, xp, p, q), ref, a)
            - fbl_reference_current(sc, xm, load_current(sc, xm, p, q), ref, a)
        ) / (2 * h)
        return f(x, fbl_inverter_voltage(sc, x, i_star, dis), iL)

    ref_x = _integrate(closed, res.x[0], pl.scale, res.time[1:])
    err = float(np.max(np.abs(res.x[1:] - ref_x) / pl.scale))
    assert err < 1e-7, err
    # the designed error dynamics are kept: the voltage error after the step is large
    assert float(np.max(np.abs(res.bus_v_dq - res.bus_v_ref_dq))) > 0.01


def test_continuous_pi_matches_radau() -> None:
    sc = _continuous(scenario(controller=PI, events=STEP, horizon=0.008))
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    n, nx = model.plant.n, model.plant.nx
    f = plant_rhs(sc)
    q = np.zeros(3)

    def closed(t: float, y: Array) -> Array:
        x, zv, zi = y[:nx], y[nx : nx + 2 * n], y[nx + 2 * n :]
        ref = model.references(np.array([int(np.floor(t / model.T_s))]))[0]
        iL = load_current(sc, x, _loads(t), q)
        va, zv1, zi1 = pi_step(sc, x, iL, ref, zv, zi, model.T_s)
        # forward-Euler integrators read as ODEs: dz/dt = (z_next - z) / T_s
        return np.concatenate([f(x, va, iL), (zv1 - zv) / model.T_s, (zi1 - zi) / model.T_s])

    y0 = np.concatenate([res.x[0], res.z[0]])
    ref_y = _integrate(closed, y0, model.scale, res.time[1:])
    err = float(np.max(np.abs(np.hstack([res.x[1:], res.z[1:]]) - ref_y) / model.scale))
    assert err < 1e-7, err


def test_continuous_run_at_rest_stays_put() -> None:
    sc = _continuous(scenario(controller=ANALYTIC, horizon=0.01))
    res = simulate(build_model(sc, secondary=fake_secondary()))
    drift = np.max(np.abs(res.x - res.x[0]) / res.model.plant.scale)
    # the sampled-map fixed point (initial state) and the continuous one agree to round-off
    # amplified by the conditioning of I - Phi (slow modes)
    assert drift < 1e-8, drift


def test_continuous_with_constant_power_loads_is_refused() -> None:
    sc = _continuous(scenario(controller=ANALYTIC, models=("constant_power",) * 3))
    with pytest.raises(SimulationError, match="constant-power"):
        simulate(build_model(sc, secondary=fake_secondary()))
