"""Inverter limits (dgs[].limits): the limited law written out per DG, against the engine.

References written here: the cascaded PI per DG with its current reference scaled down to
the limit (the outer integrator held while limited) and its voltage scaled down to its
limit, the plant integrated by Radau restarted at every sample with that voltage held; the
FBL law per DG (eqs (14)/(17), backward difference of the limited reference) on the run's
own states. Limits that never act leave the run as it was; an operating point beyond a
limit at the start is refused with a message.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from support import (
    FBL,
    PI,
    clip_magnitude,
    fake_secondary,
    fbl_inverter_voltage,
    fbl_reference_current,
    load_current,
    pi_step,
    plant_rhs,
    scenario,
)

from mgsim.assembly import Model, build_model
from mgsim.engine.run import SimulationError, simulate
from mgsim.results import Results
from mgsim.scenario.errors import InputError
from mgsim.scenario.loader import load_scenario
from mgsim.scenario.scenario import Scenario

STEP = "[{kind: load_step, time: 2 ms, bus: B1, P: 1.5}]"
"""A load step at B1 that drives DG1's current past 3.3 pu (it starts at 3.1 pu: the stand-in
secondary's angles drive currents between the DGs) and the inverter voltages past 1.3 pu."""


def _limited(sc: Scenario, current: float | None, voltage: float | None) -> Scenario:
    limits = {"current": current, "voltage": voltage}
    dgs = tuple(dg.model_copy(update={"limits": dg.limits or None}) for dg in sc.dgs)
    data = sc.model_dump(by_alias=True)
    data["dgs"] = [{**d.model_dump(by_alias=True), "limits": limits} for d in dgs]
    return Scenario.model_validate(data)


def _restarted_limited(
    model: Model, res: Results, i_max: float, v_max: float
) -> tuple[float, int, bool]:
    """Against the limited PI per DG (tests/support.py) and Radau (rtol 1e-11) restarted at
    every sample, with :data:`STEP`'s loads: the worst state error [pu], the samples where
    an outer integrator held, and whether the limits changed a voltage. The voltages must
    be the run's at every sample."""
    sc, lay, pl = model.scenario, model.layout, model.plant
    f, nx = plant_rhs(sc), pl.nx
    x = res.x[0].copy()
    zv = res.z[0, lay.indices("pi_v_int_d", "pi_v_int_q") - nx].copy()
    zi = res.z[0, lay.indices("pi_i_int_d", "pi_i_int_q") - nx].copy()
    q, worst, hits, limited = np.zeros(3), 0.0, 0, False
    for k in range(model.n_samples):
        p = np.array([1.5 if k >= 20 else 0.51, 0.51, 0.6])
        ref = model.references(np.array([k]))[0]
        i_l = load_current(sc, x, p, q)
        plain = pi_step(sc, x, i_l, ref, zv, zi, 1e-4)[0]
        va, zv_next, zi = pi_step(sc, x, i_l, ref, zv, zi, 1e-4, i_max, v_max)
        limited = limited or bool(np.any(np.abs(va - plain) > 1e-6))
        hits += int(np.any(zv_next == zv))
        zv = zv_next
        np.testing.assert_allclose(va, res.u[k], rtol=0, atol=1e-7 * pl.pu.v_base)

        def g(t: float, y: np.ndarray, va: np.ndarray = va, p: np.ndarray = p) -> np.ndarray:
            return f(y, va, load_current(sc, y, p, q))

        sol = solve_ivp(g, (0.0, model.T_s), x, method="Radau", rtol=1e-11, atol=1e-11 * pl.scale)
        x = sol.y[:, -1]
        worst = max(worst, float(np.max(np.abs(x - res.x[k + 1]) / pl.scale)))
    return worst, hits, limited


@pytest.mark.slow
@pytest.mark.parametrize(("i_max", "v_max"), [(3.3, 10.0), (10.0, 1.3), (3.3, 1.3)])
def test_limited_pi_matches_restarted_radau(i_max: float, v_max: float) -> None:
    sc = _limited(scenario(PI, events=STEP, horizon=0.008), i_max, v_max)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    worst, hits, _ = _restarted_limited(model, res, i_max, v_max)
    assert worst < 1e-8, worst
    plain = simulate(
        build_model(scenario(PI, events=STEP, horizon=0.008), secondary=fake_secondary())
    )
    assert np.max(np.abs(plain.u - res.u)) > 1e-3 * model.plant.pu.v_base  # the limits act
    if i_max < 10:
        assert hits > 0  # the outer integrator held on some samples


def test_limited_pi_with_constant_power_loads_matches_restarted_radau() -> None:
    """Limits with a constant-power load at B3 (the per-sample path applies the limited
    law): the limited PI of tests/support.py and the exact load law, Radau restarted at
    every sample. The collocation of the load currents is accurate to about 1e-7 pu
    (docs/engine.md). (With the 1.5 pu step on a constant-power load at B1 the limited DG1
    cannot hold it: the load iteration finds no solution, a voltage collapse.)"""
    models = ("constant_impedance", "constant_impedance", "constant_power")
    sc = _limited(scenario(PI, events=STEP, horizon=0.004, models=models), 3.3, 1.3)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    assert res.engine_path == "constant_power"
    worst, _, limited = _restarted_limited(model, res, 3.3, 1.3)
    assert limited  # a limiter acts
    assert worst < 1e-6, worst  # measured 9.3e-9


def test_limits_on_the_sparse_engine_follow_the_dense_limited_path() -> None:
    """The sparse engine applies the limited law at every sample (its Taylor action for the
    plant): the run matches the dense limited path's while the current and voltage limiters
    act after the load step."""
    from mgsim.engine.limited import limiter_flags

    sc = _limited(scenario(PI, events=STEP, horizon=0.006), 3.3, 1.3)
    data = sc.model_dump(by_alias=True)
    data["simulation"]["engine"] = "sparse"
    sparse_sc = Scenario.model_validate(data)
    dense = simulate(build_model(sc, secondary=fake_secondary()))
    sparse = simulate(build_model(sparse_sc, secondary=fake_secondary()))
    assert sparse.engine_path == "sparse" and dense.engine_path == "linear"
    current, voltage = limiter_flags(dense.model, dense.sample, np.hstack([dense.x, dense.z]))
    assert current.any() and voltage.any()
    scale = dense.model.plant.scale
    assert np.max(np.abs(sparse.x - dense.x) / scale) < 1e-10  # measured 6.5e-14


def test_limited_fbl_law_matches_the_per_dg_equations() -> None:
    sc = _limited(scenario(FBL, events=STEP, horizon=0.008), 3.3, 1.3)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    refs = model.references(np.arange(len(res.x)))
    a = (np.ones((3, 3)) - np.eye(3)) * 0.7 * sc.controller.K_v  # type: ignore[union-attr]
    vb, ib = model.plant.pu.v_base, model.plant.pu.i_base
    prev, limited = None, 0
    for k in range(model.n_samples):
        x = res.x[k]
        p = np.array([1.5 if k >= 20 else 0.51, 0.51, 0.6])
        i_star = fbl_reference_current(sc, x, load_current(sc, x, p, np.zeros(3)), refs[k], a)
        for i in range(3):
            clipped, hit = clip_magnitude(np.array([i_star[i], i_star[3 + i]]), 3.3 * ib)
            i_star[i], i_star[3 + i] = clipped
            limited += hit
        rate = np.zeros(6) if prev is None else (i_star - prev) / model.T_s
        prev = i_star
        v = fbl_inverter_voltage(sc, x, i_star, rate)
        for i in range(3):
            v[i], v[3 + i] = clip_magnitude(np.array([v[i], v[3 + i]]), 1.3 * vb)[0]
        np.testing.assert_allclose(v, res.u[k], rtol=0, atol=1e-9 * vb)
    assert limited > 10


def test_limits_that_never_act_leave_the_run_alone() -> None:
    plain = simulate(
        build_model(scenario(FBL, events=STEP, horizon=0.01), secondary=fake_secondary())
    )
    sc = _limited(scenario(FBL, events=STEP, horizon=0.01), 50.0, 50.0)
    res = simulate(build_model(sc, secondary=fake_secondary()))
    scale = np.max(np.abs(plain.x), axis=0) + 1e-30
    assert np.max(np.abs(res.x - plain.x) / scale) < 1e-12


def test_the_limited_fixed_point_solves_the_limited_equilibrium() -> None:
    """A start beyond the limit: the run starts at the fixed point of the limited loop. The
    reference: the plant's equilibrium f(x, v_a(x)) = 0 with the FBL law written per DG, its
    current references clipped."""
    sc = _limited(scenario(FBL, horizon=0.01), 2.5, None)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    plain = simulate(build_model(scenario(FBL, horizon=0.01), secondary=fake_secondary()))
    f, pl = plant_rhs(sc), model.plant
    ref = model.references(np.array([0]))[0]
    a = (np.ones((3, 3)) - np.eye(3)) * 0.7 * sc.controller.K_v  # type: ignore[union-attr]
    p = np.array([0.51, 0.51, 0.6])
    i_max = 2.5 * pl.pu.i_base

    def law(x: np.ndarray) -> np.ndarray:
        i_star = fbl_reference_current(sc, x, load_current(sc, x, p, np.zeros(3)), ref, a)
        for i in range(3):
            i_star[i], i_star[3 + i] = clip_magnitude(np.array([i_star[i], i_star[3 + i]]), i_max)[
                0
            ]
        return i_star

    def gap(s: np.ndarray) -> np.ndarray:
        x = s * pl.scale
        va = fbl_inverter_voltage(sc, x, law(x), np.zeros(6))
        out: np.ndarray = f(x, va, load_current(sc, x, p, np.zeros(3))) * model.T_s / pl.scale
        return out

    # the run's start solves the limited equilibrium written out here (the residual over one
    # sample, in pu); the unlimited operating point does not
    assert np.max(np.abs(gap(res.x[0] / pl.scale))) < 1e-10
    assert np.max(np.abs(gap(plain.x[0] / pl.scale))) > 1e-3
    direct = res.x[0]
    ia = np.hypot(res.dg_i_a_dq[0, :, 0], res.dg_i_a_dq[0, :, 1])
    assert ia[0] == pytest.approx(2.5, rel=1e-9) and ia[2] < 2.5  # DG1 (and DG2) limited
    assert np.max(np.abs(res.x - res.x[0]) / pl.scale) < 1e-9  # and it stays there
    np.testing.assert_allclose(res.z[0], law(direct), rtol=0, atol=1e-9 * pl.pu.i_base)


def test_a_limited_pi_start_stays_put_with_its_held_integrators() -> None:
    sc = _limited(scenario(PI, horizon=0.01), 2.5, None)
    res = simulate(build_model(sc, secondary=fake_secondary()))
    states = np.hstack([res.x, res.z])
    assert np.max(np.abs(states - states[:1]) / res.model.scale) < 1e-9
    ia = np.hypot(res.dg_i_a_dq[0, :, 0], res.dg_i_a_dq[0, :, 1])
    assert ia[:2] == pytest.approx([2.5, 2.5], rel=1e-9)


def test_a_start_beyond_a_limit_without_a_fixed_point_is_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from mgsim.engine import limited

    sc = _limited(scenario(PI, horizon=0.01), 2.5, None)
    model = build_model(sc, secondary=fake_secondary())
    monkeypatch.setattr(limited, "_solve", lambda *args: (np.zeros(model.size), False))
    with pytest.raises(SimulationError, match="no limited fixed point was found"):
        simulate(model)


def test_limits_where_they_are_not_modelled_are_refused() -> None:
    text = scenario(FBL).model_dump_json()
    del text  # the YAML route: a located message
    from support import THREE_DG

    base = THREE_DG.format(
        horizon=0.01, stride=1, controller=FBL, events="[]",
        m1="constant_impedance", m2="constant_impedance", m3="constant_impedance", q1=0.0, q3=0.0,
    ).replace("P_max: 0.9,", "P_max: 0.9, limits: {current: 1.5},")  # fmt: skip
    base = base.replace("output_stride: 1}", "output_stride: 1, control: continuous}")
    with pytest.raises(InputError) as err:
        load_scenario("limits.yaml", base)
    assert "dgs[0].limits" in str(err.value) and "continuous control" in str(err.value)


@pytest.mark.slow
def test_the_shipped_limited_fault_scenario_runs_its_story() -> None:
    """scenarios/three_dg_fault_limited.yaml: limited inverters feed the fault, the relays
    act (two lines open and reclose, every bus sheds 20 %), the currents stay near 1.5 pu."""
    from support import bundled

    from mgsim.acting import acted_scenario

    acted, actions = acted_scenario(bundled("three_dg_fault_limited.yaml"))
    trips = sorted(e.line for e in acted.events if e.kind == "line_trip")
    sheds = sorted((e.bus, e.fraction) for e in acted.events if e.kind == "load_shed")
    assert trips == ["L12", "L23"] and sheds == [("B1", 0.2), ("B2", 0.2), ("B3", 0.2)]
    res = simulate(build_model(acted))
    ia = np.hypot(res.dg_i_a_dq[..., 0], res.dg_i_a_dq[..., 1])
    assert ia.max() < 1.6  # the references are held at 1.5 pu; the filter current follows
    assert np.isfinite(res.x).all() and len(actions) == 5


def test_limits_in_controller_groups_equal_the_ungrouped_law() -> None:
    """Two groups running the same FBL law are the ungrouped law, limits included."""
    one = _limited(scenario(FBL, events=STEP, horizon=0.008), 3.3, 1.3)
    data = one.model_dump(by_alias=True)
    data["controllers"] = [
        {"name": "east", "dgs": ["DG2", "DG3"], "controller": data["controller"]}
    ]
    two = Scenario.model_validate(data)
    a = simulate(build_model(one, secondary=fake_secondary()))
    b = simulate(build_model(two, secondary=fake_secondary()))
    assert len(b.model.scenario.controller_groups()) == 2
    # the same law, its matrices summed in another order: round-off of the non-normal loop
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-8 * a.model.plant.pu.v_base)
    plain = simulate(
        build_model(scenario(FBL, events=STEP, horizon=0.008), secondary=fake_secondary())
    )
    assert np.max(np.abs(plain.u - a.u)) > 1e-3 * a.model.plant.pu.v_base  # the limits act


def test_the_shipped_mixed_scenario_takes_limits() -> None:
    from support import bundled

    sets = [f"dgs[{k}].limits={{current: 1.2}}" for k in range(3)]
    sc = bundled("three_dg_mixed.yaml", "simulation.horizon=0.7", *sets)
    res = simulate(build_model(sc))
    ia = np.hypot(res.dg_i_a_dq[..., 0], res.dg_i_a_dq[..., 1])
    assert np.isfinite(res.x).all() and ia.max() < 1.3
