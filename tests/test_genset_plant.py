"""A genset in the plant (mgsim/model/gensets.py, mgsim/engine/genset_path.py): its start at
rest, its trajectory against an independent flux-form reference integrated by Radau, the
shaft's energy balance along the run, the AC power flow's PV bus, its small-signal mode
against the run, and what the results file holds."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from genset_reference import FluxFormReference, genset_text
from numpy.typing import NDArray
from typer.testing import CliRunner

from mgsim.analysis.eigen import spectrum
from mgsim.assembly import Model, build_model
from mgsim.cli import app
from mgsim.engine.genset_field import GensetField
from mgsim.engine.genset_path import GensetPath
from mgsim.engine.run import propagate_states, simulate
from mgsim.engine.steady import steady_state
from mgsim.model.gensets import GensetRotors
from mgsim.physics.machine import to_machine
from mgsim.scenario.loader import load_scenario

Array = NDArray[np.float64]
STEP = "[{kind: load_step, time: 5 ms, bus: B3, P: 0.4}]"


CONTROLS = {
    "tgov1, sexs, lead_lag": ("governor: {}", "exciter: {}", "pss: {}"),
    "degov1, st1a, lead_lag": ("governor: {model: degov1}", "exciter: {model: st1a}", "pss: {}"),
    "none": ("governor: null", "exciter: null", "pss: null"),
    "two_axis": ("governor: {}", "exciter: {}", "pss: {}"),
}
"""The genset's controls in the tests: the defaults, the diesel governor with the static
exciter, and none (constant torque and field)."""


def _model(
    horizon: float = 0.06, events: str = "[]", flow: str = "ac", controls: str = ""
) -> Model:
    text = genset_text(horizon, events, flow=flow)
    if controls == "two_axis":  # the lower-order machine, its transient reactances equal
        text = text.replace("H: 1.0}", "H: 1.0, model: two_axis, x_q_t: 0.302}")
    for default, chosen in zip(CONTROLS["tgov1, sexs, lead_lag"], CONTROLS.get(controls, ()),
                               strict=False):  # fmt: skip
        text = text.replace(default, chosen)
    return build_model(load_scenario("g3.yaml", text))


def _rotors(model: Model) -> GensetRotors:
    rotors = model.plant.gensets
    assert rotors is not None
    return rotors


@pytest.mark.parametrize("controls", CONTROLS)
def test_a_run_without_events_stays_at_rest(controls: str) -> None:
    """Every rate is zero at the start (the machine initialized backwards), the genset's
    e'' is the branch voltage the equilibrium solved for, and 0.1 s move nothing."""
    model = _model(0.1, controls=controls)
    X0 = steady_state(model)
    nx = model.plant.nx
    field = GensetField(model)
    rates, e = field.sub_transient(X0[:nx])[0]
    assert np.max(np.abs(rates)) < 1e-10
    X, _ = propagate_states(model)
    assert np.max(np.abs(X - X0) / model.scale) < 1e-10  # measured 1e-11 without controls
    u = simulate(model).u[0]  # the branch voltage of DG3 is its e''
    k = int(_rotors(model).at[0])
    v_b = model.plant.pu.v_base
    assert abs(complex(u[k], u[model.plant.n + k]) / v_b - e) < 1e-12


def test_the_ac_power_flow_starts_the_genset_at_its_reference() -> None:
    """With ``power_flow.kind: ac`` the genset bus is a PV bus: at t = 0 it delivers P_G*
    exactly, at |v| = V*."""
    model = _model()
    res = simulate(model)
    k = int(_rotors(model).at[0])
    p_ref = model.updates[0].P_ref[k]
    lay = model.plant.layout
    v = complex(res.x[0, lay.index("v_od", "B3")], res.x[0, lay.index("v_oq", "B3")])
    i = complex(res.x[0, lay.index("i_ad", "DG3")], res.x[0, lay.index("i_aq", "DG3")])
    pu = model.plant.pu
    assert (v * i.conjugate()).real / (pu.v_base * pu.i_base) == pytest.approx(p_ref, abs=1e-9)
    assert abs(v) / pu.v_base == pytest.approx(1.0, abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("controls", ["tgov1, sexs, lead_lag", "degov1, st1a, lead_lag"])
def test_the_run_matches_the_flux_form_under_radau(controls: str) -> None:
    """The stator-current form by ETD2 against the flux form (stator fluxes as states) by
    Radau at rtol 1e-11, through a load step: network states, rotor angle and speed. The
    error falls with the square of the step (second order)."""
    model = _model(0.03, STEP, controls=controls)
    X0 = steady_state(model)
    ref = FluxFormReference(model, X0)
    assert np.allclose([ref.refs[0][0], ref.refs[0][1]], X0[_references(model)], atol=1e-12)
    xs, machines = ref.run()
    errors = []
    for substeps in (1, 4):
        X = _run(model, substeps)
        net = _network(model)
        own = _rotors(model).indices(model.plant.layout)[0]
        errors.append(
            max(
                float(np.max(np.abs(X[:, net] - xs[:, net]) / model.scale[net])),
                float(np.max(np.abs(X[:, own[4]] - machines[:, 0, 0]))),
                float(np.max(np.abs(X[:, own[5]] - machines[:, 0, 1]))),
            )
        )
    assert errors[0] < 2e-8, errors  # measured 4.7e-9 (substeps 1, refresh 200)
    assert errors[1] < errors[0] / 8, errors  # measured 16x: second order


def _references(model) -> list[int]:  # type: ignore[no-untyped-def]
    lay = model.plant.layout
    return [lay.index("gen_P_ref", "DG3"), lay.index("gen_V_ref", "DG3")]


def _network(model) -> list[int]:  # type: ignore[no-untyped-def]
    own = set(_rotors(model).indices(model.plant.layout)[0].tolist())
    return [i for i in range(model.plant.nx) if i not in own]


def _run(model, substeps: int) -> Array:  # type: ignore[no-untyped-def]
    defaults = GensetPath.__init__.__defaults__
    try:
        GensetPath.__init__.__defaults__ = (substeps, defaults[1])  # type: ignore[index]
        X, _ = propagate_states(model)
    finally:
        GensetPath.__init__.__defaults__ = defaults
    return X


def test_the_shaft_balances_its_energy_along_the_run() -> None:
    """``2 H omega domega/dt = P_m - P_e - D (omega - 1) omega`` integrated over the run:
    ``H (omega^2 - omega_0^2)`` against the trapezoid integral of the right-hand side at the
    samples, with the air-gap power ``P_e = tau_e omega`` from the rotor's flux linkages
    (Sauer and Pai's definitions, written out here) and the stator current turned into the
    rotor frame. The trapezoid rule on the kHz network transient after the step limits the
    agreement (measured 5e-5 of the kinetic-energy change)."""
    model = _model(0.2, STEP)
    X, _ = propagate_states(model)
    unit = _rotors(model).units[0]
    m = unit.machine.data
    own = _rotors(model).indices(model.plant.layout)[0]
    lay = model.plant.layout
    i_base = float(_rotors(model).current_base()[0])
    g = X[:, own]
    e_q, e_d, p_d, p_q, delta, omega = g[:, :6].T
    g_d1 = (m.x_d_st - m.x_l) / (m.x_d_t - m.x_l)
    g_q1 = (m.x_q_st - m.x_l) / (m.x_q_t - m.x_l)
    psi_rd = g_d1 * e_q + (1 - g_d1) * p_d
    psi_rq = -g_q1 * e_d + (1 - g_q1) * p_q
    i = np.empty(len(X), dtype=np.complex128)
    i.real = X[:, lay.index("i_ad", "DG3")] / i_base
    i.imag = X[:, lay.index("i_aq", "DG3")] / i_base
    im = to_machine(i, delta)
    p_e = (psi_rd * im.imag - psi_rq * im.real) * omega
    p_m = np.array([unit.drive(row, 1.0)[0] for row in g]) * omega
    f = p_m - p_e - m.D * (omega - 1) * omega
    kinetic = m.H * (omega**2 - omega[0] ** 2)
    work = np.concatenate([[0.0], np.cumsum((f[1:] + f[:-1]) / 2 * model.T_s)])
    assert np.max(np.abs(p_m - p_m[0])) > 1e-4  # the governor acted
    assert np.max(np.abs(kinetic - work)) < 2e-4 * np.max(np.abs(kinetic))


def test_the_electromechanical_mode_is_the_runs_swing() -> None:
    """``mgsim eig``'s least-damped mode led by the rotor angle and speed has the frequency
    and decay of the rotor's swing in the run (a damped sine fitted to omega)."""
    from scipy.optimize import curve_fit

    model = _model(1.2, "[{kind: load_step, time: 10 ms, bus: B3, P: 0.4}]")
    spec = spectrum(model, 0.0)
    swing = next(
        mo
        for mo in spec.modes
        if mo.s.imag > 0 and mo.participation[0][0].split()[-1] in ("gen_omega", "gen_delta")
    )
    X, _ = propagate_states(model)
    own = _rotors(model).indices(model.plant.layout)[0]
    t: Array = np.arange(len(X), dtype=np.float64) * model.T_s
    keep = t > 0.2
    w = X[keep, own[5]] - 1.0

    def sine(t: Array, a: float, s: float, f: float, ph: float, c: float, d: float) -> Array:
        out: Array = a * np.exp(s * t) * np.cos(2 * np.pi * f * t + ph) + c + d * t
        return out

    guess = (float(np.max(np.abs(w))), swing.s.real, swing.frequency_hz, 0.0, 0.0, 0.0)
    best = None
    for ph in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        try:
            p, _ = curve_fit(sine, t[keep], w, p0=(*guess[:3], ph, 0.0, 0.0), maxfev=20000)
        except RuntimeError:
            continue
        res = float(np.sum((sine(t[keep], *p) - w) ** 2))
        if best is None or res < best[0]:
            best = (res, p)
    assert best is not None
    _, p = best
    assert p[2] == pytest.approx(swing.frequency_hz, rel=0.01)
    assert p[1] == pytest.approx(swing.s.real, rel=0.05)


def test_the_results_file_has_the_rotor(tmp_path: Path) -> None:
    """``mgsim run``: /genset holds the rotor speed and angle, the powers and the field; the
    frequency figure draws the rotor beside the buses; the genset's /dg/v_a_dq is its e''."""
    path = tmp_path / "g3.yaml"
    path.write_text(
        genset_text(0.1, STEP).replace("events:", "outputs: {figures: [frequency]}\nevents:")
    )
    result = CliRunner().invoke(app, ["run", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "out" / "g3.h5") as f:
        assert [s.decode() for s in f["genset/genset"][()]] == ["DG3"]
        omega = f["genset/omega"][()]
        assert omega.shape == (len(f["time"]), 1) and abs(omega[0, 0] - 1.0) < 1e-12
        assert np.allclose(f["genset/f_rotor"][()], 60.0 * omega)
        assert f["genset/p_e"][0, 0] == pytest.approx(f["dg/p"][0, 2], abs=1e-12)
        # at rest the shaft's power is the terminal's plus the stator's r_a losses: r_a |i|^2
        # on the machine base (r_a 0.02, 4 kVA), in pu of the scenario's 10 kVA
        i_sys = f["dg/i_a_dq"][0, 2]
        loss = 0.02 * float(i_sys @ i_sys) * 10e3 / 4e3
        assert f["genset/p_m"][0, 0] == pytest.approx(f["genset/p_e"][0, 0] + loss, abs=1e-12)
        assert np.max(np.abs(f["genset/omega"][()] - 1)) > 1e-5
        assert "gen_omega" in list(f["genset"].attrs["states"])
    assert (tmp_path / "out" / "g3_frequency.png").stat().st_size > 10_000


def test_the_governor_follows_the_secondary_dispatch() -> None:
    """A secondary update moves the genset's power reference by the change of its P_G*
    (on the machine base) at the update's apply sample, and nowhere else."""
    model = _model(0.1, STEP)
    assert len(model.updates) > 1
    X, _ = propagate_states(model)
    p_ref = X[:, model.plant.layout.index("gen_P_ref", "DG3")]
    k = int(model.apply_k[1])
    share = model.updates[1].P_ref[2] - model.updates[0].P_ref[2]
    assert abs(share) > 1e-3
    jumps = np.flatnonzero(np.diff(p_ref))
    assert jumps.tolist() == [k]  # the state after sample k carries it
    assert p_ref[k + 1] - p_ref[k] == pytest.approx(share * 10e3 / 4e3, abs=1e-15)


def test_a_sweep_of_a_genset_scenario_equals_its_runs(tmp_path: Path) -> None:
    """``mgsim sweep`` over the machine's inertia: each point's headline is what ``mgsim
    run`` reports for it."""
    path = tmp_path / "g3.yaml"
    path.write_text(genset_text(0.05, STEP))
    out = tmp_path / "sweep"
    result = CliRunner().invoke(
        app, ["sweep", str(path), "--param", "dgs.2.machine.H=0.5,2", "-o", str(out), "--no-plots"]
    )
    assert result.exit_code == 0, result.output
    with h5py.File(out / "sweep.h5") as f:
        peaks = f["metrics/peak_line_current_pu"][()]
    assert peaks[0] != peaks[1]  # the inertia shows
    for k, H in enumerate((0.5, 2.0)):
        res = simulate(build_model(load_scenario("g.yaml", genset_text(0.05, STEP, H=H))))
        line = res.metric_series().line_i_mag.max()
        assert peaks[k] == pytest.approx(line, rel=1e-12)


def test_the_network_balances_its_power_with_a_genset() -> None:
    """At every sample of a transient: the DGs' power into the buses (the genset's at its
    terminal) is the loads', the lines' losses and the rate of the energy in the capacitors
    and line inductors; the genset's branch is its stator (closed form)."""
    model = _model(0.05, STEP)
    res = simulate(model)
    pl, lay = model.plant, model.plant.layout
    xdot = res.x @ pl.net.A.T + res.u @ pl.net.B_u.T + res.i_load @ pl.net.B_L.T
    sv, sl = lay.indices("v_od", "v_oq"), lay.indices("i_ld", "i_lq")
    v, vd, il, ild = res.x[:, sv], xdot[:, sv], res.x[:, sl], xdot[:, sl]
    dW = 1.5 * (np.sum(np.tile(pl.C_f, 2) * v * vd, 1) + np.sum(np.tile(pl.L_l, 2) * il * ild, 1))
    gap = res.dg_p.sum(1) - res.load_p.sum(1) - res.line_losses.sum(1) - dW / pl.pu.s_base
    assert np.max(np.abs(gap)) < 1e-9
    assert np.max(np.abs(dW)) / pl.pu.s_base > 1e-3  # a real transient
    # the branch that carries the stator: r_a and x'' / W_b on the machine's impedance base
    m, k = _rotors(model).units[0].machine.data, int(_rotors(model).at[0])
    z = 3 * pl.pu.v_base**2 / (2 * 4e3)  # S_rated 4 kVA in the test scenario
    assert pl.r_f[k] == pytest.approx(m.r_a * z, rel=1e-14)
    assert pl.L_f[k] == pytest.approx(m.x_d_st * z / (2 * np.pi * 60), rel=1e-14)


def test_the_two_axis_option_follows_the_sixth_order_with_its_transient_data() -> None:
    """``model: two_axis`` in the plant (its stator the DG's branch behind e', its own rotor
    equations) against the sixth order with the same transient data (x'_q = x'_d): they
    differ by the sub-transient circuits only (T''_d0 = 40 ms), so through a load step the
    rotor's speed and angle agree within 2 % of their swing (measured 1.1 %), and so do the
    electromechanical modes (within 1 %; measured 3.922 against 3.928 Hz)."""
    text = genset_text(0.3, STEP)
    machine = "machine: {S_rated: 4 kVA, H: 1.0}"
    six, two = (
        build_model(load_scenario("g3.yaml", text.replace(machine, machine[:-1] + extra)))
        for extra in (", x_q_t: 0.302}", ", x_q_t: 0.302, model: two_axis}")
    )
    X6, _ = propagate_states(six)
    X2, _ = propagate_states(two)
    for name in ("gen_omega", "gen_delta"):
        a = X6[:, six.plant.layout.index(name, "DG3")]
        b = X2[:, two.plant.layout.index(name, "DG3")]
        assert np.max(np.abs(a - b)) < 0.02 * np.ptp(a), name
    modes = [
        next(m for m in spectrum(model, 0.0).modes
             if m.s.imag > 0 and m.participation[0][0].endswith(("gen_omega", "gen_delta")))
        for model in (six, two)
    ]  # fmt: skip
    assert modes[1].frequency_hz == pytest.approx(modes[0].frequency_hz, rel=0.01)
