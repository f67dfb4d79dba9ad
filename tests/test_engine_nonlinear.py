"""The general path for constant-power loads against solve_ivp with the exact nonlinear load."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from support import (
    fake_secondary,
    fbl_inverter_voltage,
    fbl_reference_current,
    load_current,
    plant_rhs,
    scenario,
)

from mgsim.assembly import build_model
from mgsim.engine.run import simulate

Array = NDArray[np.float64]
MODELS = ("constant_power", "constant_impedance", "constant_power")


def _reference_run(horizon: float, T_s_factor: int = 1) -> tuple[float, float]:
    events = "[{kind: load_step, time: 3 ms, bus: B1, P: 0.81}]"
    sc = scenario(events=events, horizon=horizon, models=MODELS, q=(0.2, 0.1))
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    pl = model.plant
    f = plant_rhs(sc)
    a = pl.topology.a_ij * sc.controller.K_v  # type: ignore[union-attr]
    qs = np.array([0.2, 0.0, 0.1])
    x = res.x[0].copy()
    p0 = np.array([0.51, 0.51, 0.6])
    prev = fbl_reference_current(
        sc, x, load_current(sc, x, p0, qs), model.references(np.array([0]))[0], a
    )
    worst = peak = 0.0
    for k in range(model.n_samples):
        p = np.array([0.81 if k >= 30 else 0.51, 0.51, 0.6])
        ref = model.references(np.array([k]))[0]
        iL = load_current(sc, x, p, qs)
        i_star = fbl_reference_current(sc, x, iL, ref, a)
        va = fbl_inverter_voltage(sc, x, i_star, (i_star - prev) / model.T_s)
        prev = i_star
        sol = solve_ivp(
            lambda t, y, va=va, p=p: f(y, va, load_current(sc, y, p, qs)),
            (0.0, model.T_s),
            x,
            method="Radau",
            rtol=1e-11,
            atol=1e-11 * pl.scale,
        )
        assert sol.success
        x = sol.y[:, -1]
        worst = max(worst, float(np.max(np.abs(x - res.x[k + 1]) / pl.scale)))
        peak = max(peak, float(np.max(np.abs(x - res.x[0]) / pl.scale)))
    return worst, peak


@pytest.mark.slow
def test_constant_power_path_matches_solve_ivp() -> None:
    worst, peak = _reference_run(0.008)
    # a 0.3 pu constant-power step swings bus B1 by ~0.3 pu within a few samples; collocation
    # at five Lobatto nodes per sample stays within 1.2e-8 pu of Radau (docs/engine.md)
    assert peak > 0.2
    assert worst < 5e-8, (worst, peak)


def test_constant_power_steady_state_draws_rated_power() -> None:
    sc = scenario(models=MODELS, q=(0.2, 0.1), horizon=0.05, stride=50)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    assert np.allclose(res.load_p[0], [0.51, 0.51 * np.sum(res.bus_v_dq[0, 1] ** 2), 0.6])
    assert np.allclose(res.load_q[0, [0, 2]], [0.2, 0.1])
    assert np.allclose(res.bus_v_dq[0], res.bus_v_ref_dq[0], rtol=0, atol=1e-10)
    # stays put to round-off: the fixed-point iteration (tolerance 1e-13 of the current base)
    # amplifies last-bit differences of the maps; perturbing scipy's expm by one ulp at random
    # moved this drift between 1.1e-10 and 3.0e-10 pu (scipy's own rounding: 6e-11)
    assert np.max(np.abs(res.x - res.x[0]) / model.plant.scale) < 1e-9
