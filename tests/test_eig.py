"""Small-signal analysis (``mgsim.analysis.eigen``, ``mgsim eig``) against eigenvalues computed
independently: an LC filter with a resistive load in open loop (closed-form quadratic), and the
continuous FBL loop, whose designed error dynamics give -K_i, -K_v - a lambda(Lap) and the
lines' own -r/L +- j w."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from typer.testing import CliRunner

from mgsim.analysis.eigen import participation, spectrum
from mgsim.assembly import build_model
from mgsim.cli import app
from mgsim.scenario.loader import load_scenario, parse_override

runner = CliRunner()
ROOT = Path(__file__).resolve().parent.parent
THREE = ROOT / "scenarios" / "three_dg.yaml"

ONE_DG = """
schema_version: 1
name: one
base: {s_base: 10 kVA, v_ll_rms: 380 V, f_nominal: 60 Hz}
simulation: {horizon: 0.01 s, T_s: 100 us, control: %s}
dgs:
  - {id: DG1, bus: B1, P_max: 1.0, filter: {r: 0.50 ohm, L: 4.21 mH, C: 20 uF}}
buses:
  - {id: B1, load: {model: constant_impedance, P: 0.5}}
controller: %s
"""
OPEN_LOOP = (
    "{kind: pi, voltage: {kp: 0, ki: 0}, current: {kp: 0, ki: 0}, feedforward: 0,"
    " decoupling: false}"
)


def _lc_poles() -> np.ndarray:
    """Poles of the L-C filter with load R in the dq frame: the stationary-frame quadratic
    L C s^2 + (r C + L/R) s + (1 + r/R) = 0, shifted by -+ j w."""
    r, L, C = 0.5, 4.21e-3, 20e-6
    vb = np.sqrt(2 / 3) * 380.0
    R = 1.5 * vb**2 / (0.5 * 10e3)  # P = 3/2 v^2 / R at 1 pu
    roots = np.roots([L * C, r * C + L / R, 1 + r / R])
    w = 2 * np.pi * 60
    return np.concatenate([roots + 1j * w, roots - 1j * w])


def test_open_loop_lc_filter_has_the_analytic_poles() -> None:
    for control in ("sampled", "continuous"):
        sc = load_scenario("one.yaml", ONE_DG % (control, OPEN_LOOP))
        spec = spectrum(build_model(sc))
        s = spec.s_values()
        plant = s[np.abs(s) > 1.0]
        expected = _lc_poles()
        err = max(float(np.min(np.abs(plant - e)) / abs(e)) for e in expected)
        assert len(plant) == 4 and err < 1e-9, (control, err)
        # the four (zero-gain) integrators sit at s = 0: not asymptotically stable
        assert np.sum(np.abs(s) < 1e-9) == 4
        assert not spec.stable
        # the integrator modes live in the integrator states only
        for m in spec.modes:
            if abs(m.s) < 1e-9:
                assert "pi_" in m.participation[0][0] and m.participation[0][1] > 0.99


def test_participation_factors_are_normalized() -> None:
    rng = np.random.default_rng(1)
    A = rng.normal(size=(6, 6))
    _, vl, vr = scipy.linalg.eig(A, left=True, right=True)
    P = participation(vl, vr)
    assert np.allclose(P.sum(axis=0), 1.0)
    assert np.all(P >= 0)


def test_continuous_fbl_has_the_designed_eigenvalues() -> None:
    ov = tuple(
        parse_override(o)
        for o in (
            "simulation.control=continuous",
            "controller.a_ij=0.2",
            "controller.consensus_sign=minus",
        )
    )
    model = build_model(load_scenario(THREE, overrides=ov))
    s = np.sort_complex(spectrum(model).s_values())
    lap = 0.2 * 250.0 * np.array([0.0, 3.0, 3.0])  # triangle Laplacian, relative to K_v
    expected_real = np.sort(np.concatenate([np.repeat(-250.0 - lap, 2), np.full(6, -25.0)]))
    real = s[np.abs(s.imag) < 1e-6]
    assert np.allclose(np.sort(real.real), expected_real, rtol=1e-9, atol=1e-7)
    lines = s[np.abs(s.imag) > 1.0]
    pl = model.plant
    expected_lines = np.concatenate(
        [-pl.r_l / pl.L_l + 1j * pl.pu.omega, -pl.r_l / pl.L_l - 1j * pl.pu.omega]
    )
    for e in expected_lines:
        assert float(np.min(np.abs(lines - e))) < 1e-6 * abs(e)


def test_sampled_spectrum_matches_the_map_and_flags_instability() -> None:
    model = build_model(load_scenario(THREE))
    spec = spectrum(model)
    assert spec.stable and 0.999 < spec.radius < 1.0
    assert abs(spec.slowest - np.log(spec.radius) / model.T_s) < 1e-6
    plus = build_model(
        load_scenario(THREE, overrides=(parse_override("controller.consensus_sign=plus"),))
    )
    assert not spectrum(plus).stable


def test_cli_prints_table_and_verdict() -> None:
    res = runner.invoke(app, ["eig", str(THREE), "--at", "1.0", "--modes", "4"])
    assert res.exit_code == 0, res.output
    assert "Re s [1/s]" in res.output and "participating states" in res.output
    assert "stable: max |lambda| = 0.9998" in res.output


def test_cli_sweep_writes_loci(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(
        app,
        ["eig", str(THREE), "--aij", "0:1:0.5", "--param", "controller.K_i=25,50", "-o", "."],
    )
    assert res.exit_code == 0, res.output
    png = tmp_path / "three_dg_eig.png"
    assert png.is_file() and png.stat().st_size > 1000
    assert res.output.count("stable") == 6


def test_cli_bad_input_exit_2(tmp_path: Path) -> None:
    assert runner.invoke(app, ["eig", str(THREE), "--at", "-1"]).exit_code == 2
    assert runner.invoke(app, ["eig", str(THREE), "--aij", "1:0:0.1"]).exit_code == 2
    assert runner.invoke(app, ["eig", str(THREE), "--set", "controller.K_v=-3"]).exit_code == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\nname: x\n", encoding="utf-8")
    assert runner.invoke(app, ["eig", str(bad)]).exit_code == 2


def test_cli_rejects_a_time_past_the_horizon() -> None:
    res = runner.invoke(app, ["eig", str(THREE), "--at", "100"])
    assert res.exit_code == 2
    assert "past the scenario's horizon (2.5 s)" in res.output


def test_cli_sweep_is_planned_like_mgsim_sweep() -> None:
    pi = ROOT / "scenarios" / "three_dg_pi.yaml"
    res = runner.invoke(app, ["eig", str(pi), "--aij", "0:1:0.5"])
    assert res.exit_code == 2
    assert res.output.startswith("--aij 0:1:0.5: the scenario's controller is 'pi'")
    res = runner.invoke(app, ["eig", str(THREE), "--param", "controller.K_i=-5"])
    assert res.exit_code == 2 and res.output.startswith("--param controller.K_i=-5:")


def test_sign_plus_threshold_is_the_designed_one() -> None:
    """Sign +, a_ij relative to K_v: the difference modes sit at -K_v (1 - 3 a_ij) on the
    triangle, so the loop turns unstable at a_ij = 1/3 (sampling moves it little)."""
    from mgsim.analysis.cases import Case
    from mgsim.analysis.experiments import stability_threshold

    case = Case("plus", "three_dg.yaml", ("controller.consensus_sign=plus",))
    assert abs(stability_threshold(case, 0.0, 1.0) - 1 / 3) < 0.01
