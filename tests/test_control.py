"""The primary control laws: structure, designed eigenvalues, and the open points."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_engine_support import fake_secondary, scenario

from mgsim.api import build_model, load_scenario
from mgsim.control.base import MeasurementIndex
from mgsim.engine.linear import scaled_map
from mgsim.model.model import Model

ROOT = Path(__file__).resolve().parent.parent


def _continuous_closed_loop(model: Model) -> np.ndarray:
    pl, n, nx = model.plant, model.plant.n, model.plant.nx
    mi = MeasurementIndex(nx, n)
    p, q = model.loads.powers(np.array([0]))
    Y, _ = model.loads.linear_terms(p[0], q[0], np.zeros(n))
    S_v = np.zeros((2 * n, nx))
    S_v[:, 2 * n : 4 * n] = np.eye(2 * n)
    A_cl = pl.net.A + pl.net.B_L @ Y @ S_v
    My = np.zeros((mi.size, nx))
    My[mi.x] = np.eye(nx)
    My[mi.i_load] = Y @ S_v
    My[mi.di_load] = Y @ S_v @ A_cl
    out: np.ndarray = A_cl + pl.net.B_u @ model.law.D @ My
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
