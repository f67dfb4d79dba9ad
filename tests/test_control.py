"""The primary control laws: structure, designed eigenvalues, and the open points."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support import closed_loop_measurements, fake_secondary, scenario

from mgsim.analysis.eigen import spectrum
from mgsim.api import build_model, load_scenario
from mgsim.assembly import Model
from mgsim.control.base import MeasurementIndex
from mgsim.engine.linear import scaled_map

ROOT = Path(__file__).resolve().parent.parent


def _continuous_closed_loop(model: Model) -> np.ndarray:
    p, q = model.loads.powers(np.array([0]))
    A_cl, My = closed_loop_measurements(model, p[0], q[0])
    out: np.ndarray = A_cl + model.plant.net.B_u @ model.law.D @ My
    return out


@pytest.mark.parametrize("sign", ["plus", "minus"])
def test_fbl_applied_continuously_has_the_designed_eigenvalues(sign: str) -> None:
    """Eqs (14)-(17) with exact d i*/dt: error dynamics -K_v + s Lap(a) and -K_i exactly;
    the line currents keep their own modes -r_l/L_l +- j w."""
    ctl = f"{{kind: consensus_fbl, a_ij: 0.2, di_ref_dt: analytic, consensus_sign: {sign}}}"
    sc = scenario(controller=ctl)
    model = build_model(sc, secondary=fake_secondary())
    ev = np.sort_complex(np.linalg.eigvals(_continuous_closed_loop(model)))
    s = 1.0 if sign == "plus" else -1.0
    lap = np.linalg.eigvalsh(np.diag(model.plant.topology.a_ij.sum(1)) - model.plant.topology.a_ij)
    lap = lap * 250.0  # relative_to_K_v
    expected_v = np.repeat(-250.0 + s * lap, 2)
    expected_i = np.full(6, -25.0)
    got_real = np.sort(ev.real[np.abs(ev.imag) < 1e-6])
    assert np.allclose(got_real, np.sort(np.concatenate([expected_v, expected_i])), atol=1e-6)
    line = ev[np.abs(ev.imag) > 1.0]
    assert np.allclose(np.abs(line.imag), 2 * np.pi * 60, atol=1e-6)


def _spectral_radius(model: Model) -> float:
    if model.plant.gensets is not None:  # the machines linearized at the operating point
        return spectrum(model, 0.0).radius
    phi = scaled_map(model, 0, model.references(np.array([0]))[0])
    N = phi.shape[0] - 1
    return float(np.abs(np.linalg.eigvals(phi[:N, :N])).max())


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_has_a_stable_sampled_loop(path: Path) -> None:
    assert _spectral_radius(build_model(load_scenario(path))) < 1.0


def test_printed_plus_sign_is_unstable_with_strong_consensus() -> None:
    ctl = "{kind: consensus_fbl, a_ij: 0.7, di_ref_dt: analytic, consensus_sign: plus}"
    model = build_model(scenario(controller=ctl), secondary=fake_secondary())
    assert _spectral_radius(model) > 1.0
    ctl = ctl.replace("plus", "minus")
    model = build_model(scenario(controller=ctl), secondary=fake_secondary())
    assert _spectral_radius(model) < 1.0


def test_pi_gains_per_unit_and_si() -> None:
    pu = build_model(scenario(controller="{kind: pi}"), secondary=fake_secondary())
    si = build_model(scenario(controller="{kind: pi, gain_units: si}"), secondary=fake_secondary())
    mi = MeasurementIndex(pu.plant.nx, pu.plant.n)
    b = pu.plant.pu
    # d v_ad / d v_od* = kp_i * kp_v (gain chain from the voltage reference)
    assert pu.law.D[0, mi.ref][0] == pytest.approx(1.0 * 0.5)
    assert si.law.D[0, mi.ref][0] == pytest.approx(1.0 * 0.5)
    assert pu.law.D_z[0, 0] == pytest.approx(1.0 * 10.0)  # kp_i ki_v, pu
    assert si.law.D_z[0, 0] == pytest.approx(1.0 * 10.0)
    assert pu.law.D_z[0, 2 * 3] == pytest.approx(25.0 * b.v_base / b.i_base)
    assert si.law.D_z[0, 2 * 3] == pytest.approx(25.0)


# --- d i*/dt by a two-sample difference (the report's variant) ------------------------------

TWO_SAMPLE = "controller.di_ref_dt=two_sample_difference"
FBL_SCENARIOS = [
    p for p in sorted((ROOT / "scenarios").glob("*.yaml")) if "kind: consensus_fbl" in p.read_text()
]


def _fbl_model(di_ref_dt: str) -> Model:
    """The 3-DG test scenario with consensus_fbl (a_ij 0.7, sign -) and this d i*/dt."""
    ctl = f"{{kind: consensus_fbl, a_ij: 0.7, di_ref_dt: {di_ref_dt}, consensus_sign: minus}}"
    return build_model(scenario(controller=ctl), secondary=fake_secondary())


def _iref_by_hand(model: Model, y: np.ndarray) -> np.ndarray:
    """Eq (14) written out per DG and axis (sign -, a_ij relative to K_v): ``[i*_d; i*_q]``."""
    pl, n = model.plant, model.plant.n
    mi = MeasurementIndex(pl.nx, n)
    lay, w, K_v = pl.layout, pl.pu.omega, 250.0
    x, i_load, ref = y[mi.x], y[mi.i_load], y[mi.ref]
    E = pl.topology.incidence
    a = pl.topology.a_ij * K_v
    lap = np.diag(a.sum(1)) - a
    v_d, v_q = x[lay["v_od"]], x[lay["v_oq"]]
    e_d, e_q = v_d - ref[:n], v_q - ref[n:]
    C = pl.C_f
    i_d = E @ x[lay["i_ld"]] + i_load[:n] - w * C * v_q - C * K_v * e_d - C * (lap @ e_d)
    i_q = E @ x[lay["i_lq"]] + i_load[n:] + w * C * v_d - C * K_v * e_q - C * (lap @ e_q)
    return np.concatenate([i_d, i_q])


def _outputs(model: Model, ys: list[np.ndarray], z0: np.ndarray) -> list[np.ndarray]:
    """Run the law's u_k = D y_k + D_z z_k, z_(k+1) = F y_k + F_z z_k over ``ys``."""
    law, z, out = model.law, z0, []
    for y in ys:
        out.append(law.D @ y + law.D_z @ z)
        z = law.F @ y + law.F_z @ z
    return out


@pytest.mark.parametrize("path", FBL_SCENARIOS, ids=lambda p: p.stem)
def test_two_sample_difference_is_stable_on_every_shipped_scenario(path: Path) -> None:
    from mgsim.scenario.loader import parse_override

    model = build_model(load_scenario(path, overrides=(parse_override(TWO_SAMPLE),)))
    fbl = tuple(
        b.split("[")[0] for b in model.law.blocks if not b.startswith(("pi_", "rx_"))
    )  # rx_: the link-delay registers (six_dg_comm)
    assert fbl == ("iref_d_prev", "iref_q_prev", "iref_d_prev2", "iref_q_prev2")
    assert _spectral_radius(model) < 1.0


def test_two_sample_difference_fixes_six_dg_where_backward_difference_diverges() -> None:
    from mgsim.scenario.loader import parse_override

    path = ROOT / "scenarios" / "six_dg_inverter.yaml"
    bd = parse_override("controller.di_ref_dt=backward_difference")
    assert _spectral_radius(build_model(load_scenario(path, overrides=(bd,)))) > 1.1
    ts = parse_override(TWO_SAMPLE)
    assert _spectral_radius(build_model(load_scenario(path, overrides=(ts,)))) < 1.0


def test_two_sample_output_is_the_formula_on_a_measured_sequence() -> None:
    """u_k = (eq 17 without d i*/dt) + L_f (i*_k - i*_(k-2)) / (2 T_s), with i* from eq (14)
    computed by hand, on an arbitrary measurement sequence."""
    model, omit = _fbl_model("two_sample_difference"), _fbl_model("omit")
    pl, n, T_s = model.plant, model.plant.n, model.T_s
    mi = MeasurementIndex(pl.nx, n)
    rng = np.random.default_rng(7)
    scale = np.concatenate([pl.scale, np.full(4 * n, pl.pu.i_base), np.full(2 * n, pl.pu.v_base)])
    scale[mi.di_load] /= T_s
    ys = [rng.standard_normal(mi.size) * scale for _ in range(8)]  # y_-2, y_-1, y_0 ... y_5
    iref = [_iref_by_hand(model, y) for y in ys]
    z0 = np.concatenate([iref[1], iref[0]])  # [i*_-1; i*_-2]
    got = _outputs(model, ys[2:], z0)
    L = np.tile(pl.L_f, 2)
    for k, u in enumerate(got, start=2):
        want = omit.law.D @ ys[k] + L * (iref[k] - iref[k - 2]) / (2 * T_s)
        assert np.allclose(u, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_two_sample_difference_feeds_half_a_step_in_each_of_the_two_samples_after_it() -> None:
    """A step of i* at sample 0, held afterwards: the d i*/dt term of eq (17) carries
    L_f Delta i* / (2 T_s) at samples 0 and 1 and nothing from sample 2 on; backward
    difference carries all of it, L_f Delta i* / T_s, at sample 0."""
    omit = _fbl_model("omit")
    pl, n, T_s = omit.plant, omit.plant.n, omit.T_s
    mi = MeasurementIndex(pl.nx, n)
    rng = np.random.default_rng(3)
    y_a = np.zeros(mi.size)
    y_a[mi.x] = rng.standard_normal(pl.nx) * pl.scale
    y_b = y_a.copy()
    y_b[mi.i_load] += pl.pu.i_base * rng.uniform(0.05, 0.1, 2 * n)  # a load-current step
    step = _iref_by_hand(omit, y_b) - _iref_by_hand(omit, y_a)
    assert np.allclose(step, y_b[mi.i_load] - y_a[mi.i_load])  # eq (14): i* steps with i_L
    ys = [y_b] * 4
    L = np.tile(pl.L_f, 2)
    for kind, fed in (
        ("two_sample_difference", [0.5, 0.5, 0.0, 0.0]),
        ("backward_difference", [1.0, 0.0, 0.0, 0.0]),
    ):
        model = _fbl_model(kind)
        i_a = _iref_by_hand(model, y_a)
        z0 = np.concatenate([i_a] * (model.law.nz // (2 * n)))  # at rest before the step
        for k, u in enumerate(_outputs(model, ys, z0)):
            term = (u - omit.law.D @ y_b) * T_s / L  # the d i*/dt term times T_s / L_f
            tol = 1e-9 * np.abs(step).max()
            assert np.allclose(term, fed[k] * step, rtol=1e-9, atol=tol), (kind, k)


def test_variant_scenario_is_three_dg_with_the_option_set() -> None:
    from mgsim.scenario.loader import parse_override

    variant = load_scenario(ROOT / "scenarios" / "three_dg_variant.yaml")
    base = load_scenario(
        ROOT / "scenarios" / "three_dg.yaml", overrides=(parse_override(TWO_SAMPLE),)
    )
    skip = {"name", "description"}
    assert variant.model_dump(exclude=skip) == base.model_dump(exclude=skip)
    text = (ROOT / "scenarios" / "three_dg_variant.yaml").read_text()
    assert "NOT from the paper" in text and "docs/reproduction.md section 7" in text
