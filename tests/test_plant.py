"""The plant of eqs (1)-(6), the loads and the state layout."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import plant_rhs, scenario

from mgsim.model.layout import StateLayout
from mgsim.model.plant import build_plant
from mgsim.physics import loads as ph
from mgsim.physics.discretize import foh, zoh


def test_matrices_match_the_equations_component_by_component() -> None:
    sc = scenario()
    pl = build_plant(sc)
    f = plant_rhs(sc)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=pl.nx) * pl.scale
        u = rng.normal(size=2 * pl.n) * pl.pu.v_base
        iL = rng.normal(size=2 * pl.n) * pl.pu.i_base
        ours = pl.net.A @ x + pl.net.B_u @ u + pl.net.B_L @ iL
        ref = f(x, u, iL)
        assert np.allclose(ours, ref, rtol=1e-13, atol=1e-9 * np.abs(ref).max())


def test_layout_names_components() -> None:
    pl = build_plant(scenario())
    assert pl.layout.describe(pl.layout["i_ld"].start) == "line L12 i_ld"
    assert pl.layout.describe(pl.layout["v_oq"].start + 2) == "bus B3 v_oq"
    assert pl.nx == 18
    lay = StateLayout()
    lay.add("a", "DG", ("x",))
    with pytest.raises(ValueError, match="duplicate"):
        lay.add("a", "DG", ("y",))


def test_unforced_network_is_passive_and_decays() -> None:
    """No control (v_a = 0) and no loads: stored energy never increases and tends to 0."""
    sc = scenario()
    pl = build_plant(sc)
    Ad, _ = zoh(pl.net.A, pl.net.B_u, 1e-4)
    # energy inner product: M A + A^T M must be negative semidefinite
    lay = pl.layout
    weight = np.zeros(pl.nx)
    for d, q, c in (("i_ad", "i_aq", pl.L_f), ("v_od", "v_oq", pl.C_f), ("i_ld", "i_lq", pl.L_l)):
        weight[lay[d]] = weight[lay[q]] = c
    M = np.diag(weight)
    sym = M @ pl.net.A + pl.net.A.T @ M
    assert np.linalg.eigvalsh(sym).max() <= 1e-12 * np.abs(sym).max()
    x = x0 = np.random.default_rng(2).normal(size=pl.nx) * pl.scale
    energy = [float(pl.energy(x)[0])]
    for _ in range(2000):
        x = Ad @ x
        energy.append(float(pl.energy(x)[0]))
    e = np.array(energy)
    assert np.isclose(e[0], 0.5 * 1.5 * x0 @ M @ x0, rtol=1e-12)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 1e-6 * e[0]


@pytest.mark.slow
def test_zoh_and_foh_against_quadrature() -> None:
    A = np.array([[-1.0, 2.0], [-3.0, -0.5]])
    B = np.array([[1.0], [0.5]])
    T = 0.3
    Ad, Bd = zoh(A, B, T)
    _, G0, G1 = foh(A, B, T)
    assert np.allclose(G0, Bd, rtol=1e-14)
    # Simpson quadrature of int e^{A s} B ds and int e^{A (T-s)} B s/T ds
    import scipy.linalg

    s = np.linspace(0, T, 2001)
    vals = np.stack([scipy.linalg.expm(A * (T - si)) @ B for si in s])
    from scipy.integrate import simpson

    assert np.allclose(simpson(vals, x=s, axis=0), Bd, rtol=1e-10)
    assert np.allclose(simpson(vals * (s / T)[:, None, None], x=s, axis=0), G1, rtol=1e-10)
    assert np.allclose(Ad, scipy.linalg.expm(A * T), rtol=1e-14)


@settings(deadline=None, max_examples=50)
@given(st.floats(0.0, 2.0), st.floats(-1.0, 1.0), st.floats(0.5, 1.5), st.floats(-np.pi, np.pi))
def test_load_models_draw_their_rated_power(p: float, q: float, vm: float, ang: float) -> None:
    vr = 310.0
    s_p, s_q = p * 1e4, q * 1e4
    vd, vq = vr * np.cos(ang), vr * np.sin(ang)
    # constant impedance at rated voltage, any angle
    g, b = ph.admittance(np.array(s_p), np.array(s_q), vr)
    i_d, i_q = g * vd + b * vq, g * vq - b * vd
    assert np.isclose(1.5 * (vd * i_d + vq * i_q), s_p, atol=1e-8)
    assert np.isclose(1.5 * (vq * i_d - vd * i_q), s_q, atol=1e-8)
    # constant current with its phase reference at the voltage angle
    cd, cq = ph.constant_current(np.array(s_p), np.array(s_q), vr, np.array(ang))
    assert np.isclose(1.5 * (vd * cd + vq * cq), s_p, atol=1e-8)
    assert np.isclose(1.5 * (vq * cd - vd * cq), s_q, atol=1e-8)
    # constant power at any voltage
    wd, wq = vm * vd, vm * vq
    pd, pq = ph.constant_power(np.array(s_p), np.array(s_q), np.array(wd), np.array(wq))
    assert np.isclose(1.5 * (wd * pd + wq * pq), s_p, atol=1e-8)
    assert np.isclose(1.5 * (wq * pd - wd * pq), s_q, atol=1e-8)


def test_constant_power_jacobian_matches_finite_differences() -> None:
    p, q, vd, vq = np.array(5e3), np.array(2e3), np.array(300.0), np.array(-40.0)
    jac = np.array(ph.constant_power_jacobian(p, q, vd, vq)).reshape(2, 2)
    h = 1e-4
    fd = np.zeros((2, 2))
    for j, (dd, dq) in enumerate(((h, 0.0), (0.0, h))):
        plus = np.array(ph.constant_power(p, q, vd + dd, vq + dq))
        minus = np.array(ph.constant_power(p, q, vd - dd, vq - dq))
        fd[:, j] = (plus - minus) / (2 * h)
    assert np.allclose(jac, fd, rtol=1e-8)
