"""``simulation.hold``: the inverter voltage held constant in the stationary frame.

References written here, independent of the engine: the plant of eqs (1)-(6) per component
(tests/support.py) driven by the held voltage written out as a rotating dq input,
``u_dq(t_k + tau) = R(theta - omega tau) u_k`` (``theta = omega T_s / 2`` with
``hold_compensation: half_sample``, else 0), integrated by ``solve_ivp`` Radau (rtol 1e-12)
and restarted at every sample; the controllers of tests/support.py for the closed loops.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from support import (
    FBL,
    PI,
    SCENARIOS,
    STEP,
    THREE_DG,
    bundled,
    fake_secondary,
    fbl_inverter_voltage,
    fbl_reference_current,
    load_current,
    pi_step,
    plant_rhs,
    radau_interval_max,
)
from typer.testing import CliRunner

from mgsim.assembly import build_model
from mgsim.cli import app
from mgsim.engine.closed_loop import input_hold, load_terms, plant_terms, ref_angle
from mgsim.engine.run import simulate
from mgsim.physics.discretize import zoh
from mgsim.results import Results, results_metrics
from mgsim.scenario.loader import InputError, load_scenario, parse_override
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]
RTOL = 1e-12
STATIONARY = "simulation.hold=stationary_frame"
HALF = "simulation.hold_compensation=half_sample"
runner = CliRunner()


def _scenario(
    *sets: str, controller: str = FBL, events: str = "[]", horizon: float = 0.01
) -> Scenario:
    text = THREE_DG.format(
        horizon=horizon,
        stride=1,
        controller=controller,
        events=events,
        m1="constant_impedance",
        m2="constant_impedance",
        m3="constant_impedance",
        q1=0.0,
        q3=0.0,
    )
    return load_scenario("test.yaml", text, tuple(parse_override(s) for s in sets))


def _held(u: Array, omega: float, theta: float, tau: float) -> Array:
    """The held inverter voltage at ``tau`` into the sample, per DG: the command ``u``
    ``[u_d (n); u_q (n)]`` [V] rotated by ``theta - omega tau`` (d towards q)."""
    n = len(u) // 2
    phi = theta - omega * tau
    out = np.zeros_like(u)
    for k in range(n):
        out[k] = np.cos(phi) * u[k] - np.sin(phi) * u[n + k]
        out[n + k] = np.sin(phi) * u[k] + np.cos(phi) * u[n + k]
    return out


def _advance(
    sc: Scenario, x: Array, u: Array, p: Array, theta: float, T: float, scale: Array
) -> Array:
    """Radau over one sample with the stationary-frame-held voltage of command ``u`` (plant
    state scale ``scale`` [SI per pu] for the absolute tolerance)."""
    f = plant_rhs(sc)
    w = 2 * np.pi * sc.base.f_nominal
    sol = solve_ivp(
        lambda t, y: f(y, _held(u, w, theta, t), load_current(sc, y, p, np.zeros(len(p)))),
        (0.0, T),
        x,
        method="Radau",
        rtol=RTOL,
        atol=RTOL * scale,
    )
    assert sol.success
    out: Array = sol.y[:, -1]
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sets", [(STATIONARY,), (STATIONARY, HALF)])
def test_open_loop_plant_with_stationary_hold_matches_radau(sets: tuple[str, ...]) -> None:
    sc = _scenario(*sets)
    model = build_model(sc, secondary=fake_secondary())
    pl, T = model.plant, model.T_s
    theta = 0.5 * pl.pu.omega * T if HALF in sets else 0.0
    p = np.array([0.51, 0.51, 0.60])
    ref = model.references(np.array([0]))[0]
    Y, i0 = model.loads.linear_terms(p, np.zeros(3), ref_angle(model, ref))
    terms = plant_terms(model, Y, i0, ref)
    rng = np.random.default_rng(7)
    K = 12
    u = rng.normal(size=(K, 2 * pl.n)) * 0.5 * pl.pu.v_base
    x = x_ref = rng.normal(size=pl.nx) * 0.3 * pl.scale
    worst = 0.0
    for k in range(K):
        x = terms.step(x, u[k])
        x_ref = _advance(sc, x_ref, u[k], p, theta, T, pl.scale)
        worst = max(worst, float(np.max(np.abs(x - x_ref) / pl.scale)))
    assert worst < 1e-9, worst
    # and the hold matters at this size: the rotating-frame map is far off
    rotating = plant_terms(build_model(_scenario(), fake_secondary()), Y, i0, ref)
    x0 = rng.normal(size=pl.nx) * 0.3 * pl.scale
    gap = rotating.step(x0, u[0]) - terms.step(x0, u[0])
    assert np.max(np.abs(gap) / pl.scale) > 1e-4


def test_rotating_frame_default_is_the_zero_order_hold() -> None:
    """The default hold is the ZOH of ``[B_u, e]`` (one augmented exponential, to 1e-14 of
    its entries: the engine's terms are ``Psi``, ``Psi B_u`` and ``Psi e`` with
    ``exp(A_cl T) - I = Psi A_cl``); naming the default changes no bit of a run."""
    model = build_model(_scenario(), secondary=fake_secondary())
    assert input_hold(model) is None
    p, ref = np.array([0.51, 0.61, 0.6]), model.references(np.array([0]))[0]
    Y, i0 = model.loads.linear_terms(p, np.zeros(3), ref_angle(model, ref))
    A_cl, e, _, _ = load_terms(model, Y, i0, ref)
    Ad, Bd = zoh(A_cl, np.hstack([model.plant.net.B_u, e[:, None]]), model.T_s)
    got = plant_terms(model, Y, i0, ref)
    assert got.held_in_dq
    for mine, want in (
        (np.eye(len(A_cl)) + got.psi @ A_cl, Ad),
        (got.B_d, Bd[:, :-1]),
        (got.psi @ e, Bd[:, -1]),
    ):
        np.testing.assert_allclose(mine, want, rtol=0, atol=1e-14 * np.abs(want).max())
    a = simulate(build_model(bundled("three_dg_pi.yaml", "simulation.horizon=0.52")))
    b = simulate(
        build_model(
            bundled(
                "three_dg_pi.yaml",
                "simulation.horizon=0.52",
                "simulation.hold=rotating_frame",
                "simulation.hold_compensation=none",
            )
        )
    )
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    ha, hb = results_metrics(a).headline(), results_metrics(b).headline()
    assert ha.keys() == hb.keys()
    assert np.array_equal(list(ha.values()), list(hb.values()), equal_nan=True)


def _closed_loop_reference(sc: Scenario, res: Results, theta: float) -> tuple[float, float]:
    """Worst state and command differences [pu] of a run against the per-component
    controller of tests/support.py and Radau with the held voltage, restarted every sample."""
    model = res.model
    pl, n, T = model.plant, model.plant.n, model.T_s
    x = res.x[0].copy()
    fbl = sc.controller.kind == "consensus_fbl"
    a = pl.topology.a_ij * getattr(sc.controller, "K_v", 0.0)
    lay = model.layout
    if fbl:
        iL0 = load_current(sc, x, np.array([0.51, 0.51, 0.6]), np.zeros(3))
        prev = fbl_reference_current(sc, x, iL0, model.references(np.array([0]))[0], a)
    else:
        zv = res.z[0, lay.indices("pi_v_int_d", "pi_v_int_q") - pl.nx].copy()
        zi = res.z[0, lay.indices("pi_i_int_d", "pi_i_int_q") - pl.nx].copy()
    worst_x = worst_u = 0.0
    for k in range(model.n_samples):
        p = np.array([0.61 if k >= 30 else 0.51, 0.51, 0.6])
        ref = model.references(np.array([k]))[0]
        iL = load_current(sc, x, p, np.zeros(3))
        if fbl:
            i_star = fbl_reference_current(sc, x, iL, ref, a)
            va = fbl_inverter_voltage(sc, x, i_star, (i_star - prev) / T)
            prev = i_star
        else:
            va, zv, zi = pi_step(sc, x, iL, ref, zv, zi, T)
        worst_u = max(worst_u, float(np.max(np.abs(va - res.u[k])) / pl.pu.v_base))
        x = _advance(sc, x, va, p, theta, T, pl.scale)
        worst_x = max(worst_x, float(np.max(np.abs(x - res.x[k + 1]) / pl.scale)))
    assert n == 3
    return worst_x, worst_u


@pytest.mark.slow
@pytest.mark.parametrize(
    ("controller", "sets"),
    [(FBL, (STATIONARY,)), (FBL, (STATIONARY, HALF)), (PI, (STATIONARY,))],
)
def test_closed_loop_with_stationary_hold_matches_restarted_radau(
    controller: str, sets: tuple[str, ...]
) -> None:
    sc = _scenario(*sets, controller=controller, events=STEP, horizon=0.006)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    theta = 0.5 * model.plant.pu.omega * model.T_s if HALF in sets else 0.0
    worst_x, worst_u = _closed_loop_reference(sc, res, theta)
    assert worst_x < 1e-9, worst_x
    assert worst_u < 1e-9, worst_u


def _radau_interval_max(res: Results, k: int, theta: float) -> Array:
    """Largest |i_l| per line and |v - v*| per bus inside interval ``k`` (Radau, dense
    output), with the held voltage rotating over the interval."""
    w = res.model.plant.pu.omega
    return radau_interval_max(res, k, lambda u, t: _held(u, w, theta, t))


@pytest.mark.slow
@pytest.mark.parametrize("sets", [(STATIONARY,), (STATIONARY, HALF)])
def test_peaks_between_samples_follow_the_hold(sets: tuple[str, ...]) -> None:
    """The event window's peaks between samples equal the largest Radau values over all its
    intervals with the rotating held voltage (every interval evaluated)."""
    sc = bundled(
        "three_dg_pi.yaml", "simulation.horizon=0.503", "simulation.output_stride=1", *sets
    )
    res = simulate(build_model(sc))
    report = results_metrics(res)
    assert report.line_peak_continuous is not None
    assert report.v_dev_vec_continuous is not None
    assert "stationary frame" in report.continuous_method
    theta = 0.5 * res.model.plant.pu.omega * res.model.T_s if HALF in sets else 0.0
    k_event = res.model.schedule.sample(0.5)
    peaks = np.max(
        [_radau_interval_max(res, k, theta) for k in range(k_event, res.model.n_samples)], axis=0
    )
    m = res.model.plant.m
    assert np.allclose(report.line_peak_continuous[1], peaks[:m], rtol=1e-9, atol=1e-12)
    assert np.allclose(report.v_dev_vec_continuous[1], peaks[m:], rtol=1e-9, atol=1e-12)


def test_no_event_run_with_stationary_hold_stays_on_its_sampled_fixed_point() -> None:
    sc = _scenario(STATIONARY, controller=PI, horizon=0.3)
    res = simulate(build_model(sc, secondary=fake_secondary()))
    dev = np.max(np.abs(res.x - res.x[0]) / res.model.plant.scale)
    assert dev < 1e-10, dev


def test_eig_shows_the_hold() -> None:
    from mgsim.analysis.eigen import spectrum

    default = spectrum(build_model(bundled("three_dg_pi.yaml")))
    held = spectrum(build_model(bundled("three_dg_pi.yaml", STATIONARY)))
    assert default.radius != held.radius
    out = runner.invoke(app, ["eig", "three_dg_pi", "--modes", "2", "--set", STATIONARY])
    assert out.exit_code == 0, out.output
    assert "held in the stationary frame" in out.output
    plain = runner.invoke(app, ["eig", "three_dg_pi", "--modes", "2"])
    assert "stationary" not in plain.output


@pytest.mark.parametrize(
    ("sets", "where", "words"),
    [
        (("simulation.hold=abc",), "simulation.hold", "rotating_frame"),
        (("simulation.hold_compensation=full",), "simulation.hold_compensation", "half_sample"),
        ((STATIONARY, "simulation.control=continuous"), "simulation.hold", "continuous"),
        ((HALF,), "simulation.hold_compensation", "nothing to compensate"),
        ((STATIONARY, "buses[0].load.model=constant_power"), "simulation.hold", "constant-power"),
    ],
)
def test_bad_hold_input_is_located(
    sets: tuple[str, ...], where: str, words: str, tmp_path: Path
) -> None:
    with pytest.raises(InputError) as info:
        bundled("three_dg.yaml", *sets)
    text = str(info.value)
    assert where in text and words in text, text
    args = [a for s in sets for a in ("--set", s)]
    for command in (["run", "three_dg", "-o", str(tmp_path / "out")], ["eig", "three_dg"]):
        out = runner.invoke(app, [*command, *args])
        assert out.exit_code == 2, out.output
        assert where in out.output and words in out.output, out.output
    assert not (tmp_path / "out").exists()


def test_bad_hold_in_a_file_names_its_line(tmp_path: Path) -> None:
    text = (SCENARIOS / "three_dg.yaml").read_text(encoding="utf-8")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("  T_s: 100 us\n", "  T_s: 100 us\n  hold: stationary\n"))
    line = 1 + bad.read_text(encoding="utf-8").splitlines().index("  hold: stationary")
    out = runner.invoke(app, ["validate", str(bad)])
    assert out.exit_code == 2, out.output
    assert f"bad.yaml:{line}:" in out.output and "simulation.hold" in out.output, out.output
