"""``simulation.control: continuous``: the exact LTI engine against solve_ivp (Radau) on
per-component implementations of eqs (1)-(6), (14), (17) and the PI (tests/support.py)."""

from __future__ import annotations

import numpy as np
import pytest
import support as sup
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mgsim.engine.run import SimulationError
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]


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


@pytest.mark.slow
def test_continuous_fbl_matches_radau() -> None:
    sc = _continuous(sup.scenario(controller=sup.ANALYTIC, events=sup.STEP, horizon=0.008))
    model, res = sup.simulated(sc)
    pl = model.plant
    closed = sup.fbl_continuous_rhs(
        sc,
        pl.topology.a_ij * 250.0,
        lambda t: (_loads(t), np.zeros(3)),
        lambda t: model.references(np.array([int(np.floor(t / model.T_s))]))[0],
    )
    ref_x = _integrate(closed, res.x[0], pl.scale, res.time[1:])
    err = float(np.max(np.abs(res.x[1:] - ref_x) / pl.scale))
    assert err < 1e-7, err
    # the designed error dynamics are kept: the voltage error after the step is large
    assert float(np.max(np.abs(res.bus_v_dq - res.bus_v_ref_dq))) > 0.01


@pytest.mark.slow
def test_continuous_pi_matches_radau() -> None:
    sc = _continuous(sup.scenario(controller=sup.PI, events=sup.STEP, horizon=0.008))
    model, res = sup.simulated(sc)
    lay = model.layout
    sx = np.arange(model.plant.nx)
    sv, si = lay.indices("pi_v_int_d", "pi_v_int_q"), lay.indices("pi_i_int_d", "pi_i_int_q")
    f = sup.plant_rhs(sc)
    q = np.zeros(3)

    def closed(t: float, y: Array) -> Array:
        x, zv, zi = y[sx], y[sv], y[si]
        ref = model.references(np.array([int(np.floor(t / model.T_s))]))[0]
        iL = sup.load_current(sc, x, _loads(t), q)
        va, zv1, zi1 = sup.pi_step(sc, x, iL, ref, zv, zi, model.T_s)
        # forward-Euler integrators read as ODEs: dz/dt = (z_next - z) / T_s
        return np.concatenate([f(x, va, iL), (zv1 - zv) / model.T_s, (zi1 - zi) / model.T_s])

    y0 = np.concatenate([res.x[0], res.z[0]])
    ref_y = _integrate(closed, y0, model.scale, res.time[1:])
    err = float(np.max(np.abs(np.hstack([res.x[1:], res.z[1:]]) - ref_y) / model.scale))
    assert err < 1e-7, err


def test_continuous_run_at_rest_stays_put() -> None:
    sc = _continuous(sup.scenario(controller=sup.ANALYTIC, horizon=0.01))
    _, res = sup.simulated(sc)
    drift = np.max(np.abs(res.x - res.x[0]) / res.model.plant.scale)
    # the sampled-map fixed point (initial state) and the continuous one agree to round-off
    # amplified by the conditioning of I - Phi (slow modes)
    assert drift < 1e-8, drift


def test_continuous_with_constant_power_loads_is_refused() -> None:
    sc = _continuous(sup.scenario(controller=sup.ANALYTIC, models=("constant_power",) * 3))
    with pytest.raises(SimulationError, match="constant-power"):
        sup.simulated(sc)
