"""``simulation.model: switching``: PWM bridges on the network, exact between switching
instants.

References written here, independent of the engine: the modulator's formulas written out
per leg (phase references, min-max injection, duty ratios, centred pulses); the plant of
eqs (1)-(6) per component in the dq frame (tests/support.py) driven by the bridge voltage
``exp(-j omega t) V_dc sum_l c_l s_l(t)`` and integrated by ``solve_ivp`` Radau (rtol 1e-12)
restarted at every switching instant; the PI law per DG (tests/support.py); quadrature for
the pulse integrals; closed forms for the ripple and the volt-second identity.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import quad, solve_ivp
from support import PI, THREE_DG, Rhs, fake_secondary, load_current, pi_step, plant_rhs

from mgsim.assembly import Model, build_model
from mgsim.engine.run import simulate
from mgsim.engine.stationary import NotRotationInvariantError, complex_matrix
from mgsim.engine.switching import SwitchingPath, control
from mgsim.physics.pwm import LEG_VECTORS, Modulator, duty_ratios, pulse_integrals
from mgsim.results import Results
from mgsim.scenario.loader import load_scenario
from mgsim.scenario.scenario import Scenario
from mgsim.switching_report import distortion

Array = NDArray[np.float64]
OMEGA = 2 * np.pi * 60.0
T_S = 1e-4
V_DC = 700.0


def switching_text(
    controller: str = PI,
    horizon: float = 0.003,
    switching: str = "{}",
    events: str = "[]",
    models: tuple[str, str, str] = ("constant_impedance",) * 3,
    q: tuple[float, float] = (0.0, 0.0),
) -> str:
    """The text of the 3-DG scenario of tests/support.py at switch level (reactive power
    ``q`` at B1 and B3)."""
    text = THREE_DG.format(
        horizon=horizon, stride=1, controller=controller, events=events,
        m1=models[0], m2=models[1], m3=models[2], q1=q[0], q3=q[1],
    )  # fmt: skip
    settings = f"output_stride: 1, model: switching, switching: {switching}}}"
    return text.replace("output_stride: 1}", settings)


def switching_scenario(**kw: object) -> Scenario:
    """:func:`switching_text` loaded."""
    return load_scenario("test.yaml", switching_text(**kw))  # type: ignore[arg-type]


def reference_edges(u: complex, theta: float, carriers: int) -> tuple[Array, Array]:
    """Leg on/off instants [s] from the sample start, ``(3, carriers)``: min-max
    injection, angle at mid-carrier, the pulse centred in its carrier period."""
    T_c = T_S / carriers
    on, off = np.zeros((3, carriers)), np.zeros((3, carriers))
    for j in range(carriers):
        v = u * np.exp(1j * (theta + OMEGA * (j + 0.5) * T_c))
        phase = abs(v) * np.cos(np.angle(v) - 2 * np.pi * np.arange(3) / 3)
        d = 0.5 + (phase - 0.5 * (phase.max() + phase.min())) / V_DC
        on[:, j] = j * T_c + 0.5 * T_c * (1 - d)
        off[:, j] = j * T_c + 0.5 * T_c * (1 + d)
    return on, off


def bridge_dq(t: float, theta: float, on: Array, off: Array) -> Array:
    """The bridge voltages ``[v_d (n); v_q (n)]`` [V] at time ``t`` inside the sample, legs
    ``(n, 3, carriers)``."""
    legs = ((on <= t) & (t < off)).any(axis=-1).astype(float)  # (n, 3)
    vec = V_DC * (2 / 3) * (legs * np.exp(2j * np.pi * np.arange(3) / 3)).sum(axis=1)
    dq = vec * np.exp(-1j * (theta + OMEGA * t))
    return np.concatenate([dq.real, dq.imag])


Reference = Callable[[Array, Array, Array, Array], tuple[Array, Array]]
"""``(x, v_a, p, q) -> (dx/dt, measured load currents)`` of a reference plant [SI]."""


def plain_reference(sc: Scenario) -> Reference:
    """The plant of eqs (1)-(6) per component with its loads (tests/support.py)."""
    f, n = plant_rhs(sc), len(sc.dgs)

    def rhs(x: Array, va: Array, p: Array, q: Array) -> tuple[Array, Array]:
        i_l = load_current(sc, x, p, np.zeros(n))
        dx: Array = f(x, va, i_l)
        return dx, i_l

    return rhs


def restarted_switching_error(
    model: Model,
    res: Results,
    carriers: int = 1,
    limits: tuple[float, float] = (np.inf, np.inf),
    reference: Reference | None = None,
) -> float:
    """Worst state error [pu] of a switching PI run against Radau restarted at every sample
    and switching instant on the ``reference`` plant (default :func:`plain_reference`), the
    PI law per DG on the sampled dq states (with the current and voltage ``limits`` [pu] of
    tests/support.py's limited PI)."""
    sc, pl, lay = model.scenario, model.plant, model.layout
    nx, n = pl.nx, pl.n
    rhs = reference or plain_reference(sc)
    x = res.x[0].copy()
    zv = res.z[0, lay.indices("pi_v_int_d", "pi_v_int_q") - nx].copy()
    zi = res.z[0, lay.indices("pi_i_int_d", "pi_i_int_q") - nx].copy()
    worst = 0.0
    for k in range(model.n_samples):
        p, q = (a[0] for a in model.loads.powers(np.array([k])))
        ref = model.references(np.array([k]))[0]
        i_meas = rhs(x, np.zeros(2 * n), p, q)[1]
        va, zv, zi = pi_step(sc, x, i_meas, ref, zv, zi, T_S, *limits)
        theta = OMEGA * k * T_S
        edges = [reference_edges(va[i] + 1j * va[n + i], theta, carriers) for i in range(n)]
        on = np.stack([e[0] for e in edges])
        off = np.stack([e[1] for e in edges])
        cuts = np.unique(np.concatenate([[0.0, T_S], on.ravel(), off.ravel()]))
        for a, b in itertools.pairwise(cuts):
            if b - a < 1e-15:
                continue
            middle = 0.5 * (a + b)
            v_mid = bridge_dq(middle, theta, on, off)  # the legs of the interval

            def g(
                t: float, y: Array, m: float = middle, v: Array = v_mid, p: Array = p,
                q: Array = q,
            ) -> Array:  # fmt: skip
                turned = _turned(v, OMEGA * (t - m), n)  # the stationary vector seen at t
                return rhs(y, turned, p, q)[0]

            sol = solve_ivp(g, (a, b), x, method="Radau", rtol=1e-12, atol=1e-10 * pl.scale)
            x = sol.y[:, -1]
        worst = max(worst, float(np.max(np.abs(x - res.x[k + 1]) / pl.scale)))
    return worst


def _turned(v: Array, angle: float, n: int) -> Array:
    """dq vectors ``[d; q]`` turned back by ``angle`` [rad]."""
    c = (v[:n] + 1j * v[n:]) * np.exp(-1j * angle)
    return np.concatenate([c.real, c.imag])


def test_inverter_limits_at_switch_level_against_radau() -> None:
    """``dgs[].limits`` on PWM bridges: a load step drives DG1's current reference into its
    limit; the limited PI of tests/support.py against Radau restarted at every switching
    instant."""
    from mgsim.engine.limited import limiter_flags

    step = "[{kind: load_step, time: 0.5 ms, bus: B1, P: 0.95}]"
    text = switching_text(horizon=0.002, events=step)
    text = text.replace("C: 20 uF}}", "C: 20 uF}, limits: {current: 0.6, voltage: 1.3}}")
    sc = load_scenario("test.yaml", text)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    X = np.hstack([res.x, res.z])
    current, _ = limiter_flags(model, res.sample, X)
    assert current.any()  # the limiter acts
    assert restarted_switching_error(model, res, 1, (0.6, 1.3)) < 1e-9


def test_constant_power_loads_against_radau() -> None:
    """Constant-power loads at B1 and B3 (and a load step): the collocated load currents
    against Radau restarted at every switching instant with the exact load law. Measured:
    4.6e-7 pu with the default 8 sub-intervals (2.6e-5 with 2, 2.3e-8 with 16)."""
    models = ("constant_power", "constant_impedance", "constant_power")
    step = "[{kind: load_step, time: 1 ms, bus: B1, P: 0.61}]"
    sc = switching_scenario(horizon=0.002, models=models, events=step)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    assert restarted_switching_error(model, res, 1) < 1e-6
    sc = switching_scenario(horizon=0.002, models=models, events=step,
                            switching="{load_substeps: 2}")  # fmt: skip
    model = build_model(sc, secondary=fake_secondary())
    assert restarted_switching_error(model, simulate(model), 1) > 1e-5  # the sub-intervals pay


@pytest.mark.parametrize("carriers", [1, pytest.param(3, marks=pytest.mark.slow)])
def test_exact_between_switching_instants(carriers: int) -> None:
    """Measured: 2.9e-11 pu (N_c = 1) and 1.2e-11 pu (N_c = 3) over 20 samples."""
    sc = switching_scenario(switching=f"{{carriers_per_sample: {carriers}}}", horizon=0.002)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    assert res.engine_path == "switching"
    assert restarted_switching_error(model, res, carriers) < 1e-9


def test_pulse_integrals_against_quadrature() -> None:
    lam = np.array([-2.0e4 + 1.9e4j, -125.0, -1e-9 + 0j, 0.0 + 0j, -3e3 - 5e2j])
    on, off, end = np.array([1e-5, 3e-5]), np.array([6e-5, 3.0001e-5]), 8e-5
    got = pulse_integrals(lam, end, on, off)
    for i, la in enumerate(lam):
        for j in range(2):
            re = quad(lambda s, la=la: np.exp(la * (end - s)).real, on[j], off[j], epsabs=1e-18)[0]
            im = quad(lambda s, la=la: np.exp(la * (end - s)).imag, on[j], off[j], epsabs=1e-18)[0]
            assert abs(got[i, j] - (re + 1j * im)) <= 1e-12 * max(abs(re + 1j * im), 1e-9)
    inside = pulse_integrals(lam, 2e-5, on, off)  # clipped at the evaluation instant
    assert inside[1, 1] == 0 and np.isclose(inside[1, 0], (1 - np.exp(-125.0 * 1e-5)) / 125.0)


@pytest.mark.parametrize("modulation", ["min_max", "sine_triangle"])
def test_volt_second_identity(modulation: str) -> None:
    rng = np.random.default_rng(3)
    limit = V_DC / np.sqrt(3) if modulation == "min_max" else V_DC / 2
    v = limit * 0.999 * np.sqrt(rng.uniform(size=200)) * np.exp(2j * np.pi * rng.uniform(size=200))
    d, clipped = duty_ratios(v, V_DC, modulation)
    assert not clipped.any()
    mean = V_DC * (d * LEG_VECTORS).sum(axis=-1)  # the carrier-period mean of the bridge vector
    assert np.abs(mean - v).max() < 1e-12 * V_DC
    beyond = 1.01 * limit * np.exp(1j * np.linspace(0, 2 * np.pi, 50))
    _, over = duty_ratios(beyond, V_DC, modulation)
    assert over.any() and not over.all()  # near the phase axes or between them


def test_modulator_matches_the_written_out_edges() -> None:
    mod = Modulator(4, T_S / 4, OMEGA, 0.5, "min_max")
    u = np.array([300.0 + 20j, 250.0 - 40j])
    on, off, clipped = mod.edges(u, 0.37, np.full(2, V_DC))
    for i in range(2):
        ron, roff = reference_edges(u[i], 0.37, 4)
        assert np.abs(on[i] - ron).max() < 1e-18 and np.abs(off[i] - roff).max() < 1e-18
    assert not clipped.any()


def one_sample(carriers: int) -> tuple[Scenario, Model, Array, Array, Array, Array]:
    """At the averaged steady state, the command and the switching instants of sample 0:
    ``(scenario, model, X0, u, on, off)``, and the modal plant behind ``model``."""
    sc = switching_scenario(switching=f"{{carriers_per_sample: {carriers}}}")
    model = build_model(sc, secondary=fake_secondary())
    X0 = simulate(model).x[0]
    path = SwitchingPath(model)
    u, _ = control(model, path.prepared(0), X0, np.zeros(model.law.nz))
    n = model.plant.n
    on, off, _ = path.modulator.edges(u[:n] + 1j * u[n:], 0.0, path.v_dc)
    return sc, model, X0, u, on, off


def test_open_loop_converges_to_the_averaged_model() -> None:
    """The averaged steady-state command held over one sample: the switching state at the
    sample's end against the averaged (rotating-frame hold) one, for more and more carriers;
    the error falls at least as 1/N_c (the per-carrier angle)."""
    errors = []
    for carriers in (2, 8, 32):
        sc, model, X0, u, on, off = one_sample(carriers)
        plant, n, scale = SwitchingPath(model).prepared(0).plant, model.plant.n, model.plant.scale
        x1 = plant.to_dq(
            plant.advance(plant.to_modal(X0, 0.0), 0.0, on, off, np.full(n, V_DC)), OMEGA * T_S
        )
        f = plant_rhs(sc)
        p = model.loads.powers(np.array([0]))[0][0]

        def g(
            t: float, y: Array, f: Rhs = f, u: Array = u, p: Array = p, sc: Scenario = sc
        ) -> Array:
            return f(y, u, load_current(sc, y, p, np.zeros(len(p))))

        sol = solve_ivp(g, (0, T_S), X0, method="Radau", rtol=1e-12, atol=1e-10 * scale)
        errors.append(float(np.max(np.abs(x1 - sol.y[:, -1]) / scale)))
    order = np.log(errors[0] / errors[2]) / np.log(16)
    assert errors[0] > errors[1] > errors[2] and order > 0.9, (errors, order)


def test_filter_current_ripple_against_its_closed_form() -> None:
    """Inside one carrier period the filter current of phase a rises and falls with the
    bridge phase voltage less the capacitor's: its deviation from the straight line between
    the period's ends is the integral of ``(v_an(t) - mean) / L`` (closed form per
    interval); r_f and the capacitor's own ripple make the rest (< 3 %)."""
    sc, model, X0, _, on, off = one_sample(1)
    plant = SwitchingPath(model).prepared(0).plant
    tau = np.linspace(0.0, T_S, 2001)
    v_dc = np.full(model.plant.n, V_DC)
    s = plant.waveform(plant.to_modal(X0, 0.0), 0.0, on, off, v_dc, tau) @ plant.V.T
    i_a = s[:, 0].real  # DG1's filter current is the first space vector (phase a)
    got = i_a - (i_a[0] + (i_a[-1] - i_a[0]) * tau / T_S)
    legs = np.array([(on[0, leg, 0] <= tau) & (tau < off[0, leg, 0]) for leg in range(3)])
    pole = V_DC * legs.astype(float)
    v_an = pole[0] - pole.mean(axis=0)
    dev = v_an - np.trapezoid(v_an, tau) / T_S
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (dev[1:] + dev[:-1]) * np.diff(tau))])
    expected = integral / sc.dgs[0].filter.L
    expected -= expected[-1] * tau / T_S
    pp = np.ptp(expected)
    assert pp > 0.5  # amperes: a ripple worth measuring
    assert np.abs(got - expected).max() < 0.03 * pp


def test_distortion_of_known_signals() -> None:
    t = np.arange(0, 0.0507, 1e-6)  # not a whole number of cycles
    base = 10 * np.cos(OMEGA * t + 0.3)
    fifth = 0.5 * np.cos(5 * OMEGA * t)
    thd, ripple = distortion(t, np.stack([base + fifth + 2.0, base], axis=1), OMEGA, 100)
    assert abs(thd[0] - 0.05) < 2e-3 and thd[1] < 1e-9
    saw = ((np.arange(len(t)) % 100) / 99.0 - 0.5) * 0.2  # 0.2 p-p in every period of 100 points
    _, ripple = distortion(t, (base + saw)[:, None], OMEGA, 100)
    assert abs(ripple[0] - 0.2) < 0.01


def test_ripple_and_thd_fall_with_the_carrier_frequency() -> None:
    """Filter-current ripple ~ 1/f_sw and capacitor-voltage ripple ~ 1/f_sw^2 (the exponents
    between 10 and 40 kHz); THD falls."""
    out = {}
    for carriers in (1, 4):
        window = "[{start: 0.02, end: 0.04, points_per_carrier: 40}]"
        settings = f"{{carriers_per_sample: {carriers}, waveforms: {window}}}"
        sc = switching_scenario(horizon=0.04, switching=settings)
        res = simulate(build_model(sc, secondary=fake_secondary()))
        assert res.switching is not None
        out[carriers] = res.switching.waveforms[0]
    current = np.log(out[1].ripple["i_a"] / out[4].ripple["i_a"]) / np.log(4)
    voltage = np.log(out[1].ripple["v_o"] / out[4].ripple["v_o"]) / np.log(4)
    assert np.all(np.abs(current - 1) < 0.15), current
    assert np.all(np.abs(voltage - 2) < 0.3), voltage
    assert np.all(out[4].thd["i_a"] < out[1].thd["i_a"])


def test_not_rotation_invariant_is_refused() -> None:
    M = np.zeros((4, 4))
    M[0, 0], M[2, 2] = 1.0, 2.0  # d and q rows differ
    pairs = (np.array([0, 1]), np.array([2, 3]))
    with pytest.raises(NotRotationInvariantError):
        complex_matrix(M, pairs, pairs)


@pytest.mark.parametrize(
    ("settings", "extra", "field", "words"),
    [
        ("{}", ", control: continuous", "simulation.model", "continuous control"),
        (
            "{carrier_frequency: 10 kHz, carriers_per_sample: 1}",
            "",
            "carrier_frequency",
            "not both",
        ),
        ("{dead_time: 50 us}", "", "simulation.switching.dead_time", "half a carrier period"),
    ],
)
def test_located_refusals(settings: str, extra: str, field: str, words: str) -> None:
    from mgsim.scenario.errors import InputError

    body = switching_text(horizon=0.01, switching=settings + extra)
    with pytest.raises(InputError) as info:
        load_scenario("bad.yaml", body)
    text = str(info.value)
    assert field in text and words in text, text


def test_periodic_start_repeats_period_by_period() -> None:
    """``start: periodic``: with nothing changing, the run repeats itself every common
    period (500 samples at 10 kHz and 60 Hz) to round-off; the averaged steady state is
    measurably off it (the ripple and the averaging error)."""
    sc = switching_scenario(horizon=0.1, switching="{start: periodic}")
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    assert res.switching is not None and res.switching.period == 500
    scale = model.scale
    X = np.hstack([res.x, res.z]) / scale
    assert np.abs(X[500] - X[0]).max() < 1e-12  # measured 8.9e-15
    assert np.abs(X[1000] - X[500]).max() < 1e-12  # measured 2.0e-14
    assert res.switching.repeat_error < 1e-12
    assert 1e-5 < res.switching.start_distance < 0.1


def test_dead_time_average_error_per_leg() -> None:
    """With a dead time the carrier-period mean of each pole voltage moves by
    ``-sign(i) V_dc t_d / T_c``, ``i`` the phase current (positive leaving the leg); the
    sign checked here against the current written out from the sampled dq state."""
    t_d = 2e-6
    sc = switching_scenario(switching=f"{{dead_time: {t_d}, carriers_per_sample: 2}}")
    model = build_model(sc, secondary=fake_secondary())
    X0 = simulate(model).x[0]
    path = SwitchingPath(model)
    prep = path.prepared(0)
    u, _ = control(model, prep, X0, np.zeros(model.law.nz))
    theta = 0.8
    zeta = prep.plant.to_modal(X0, theta)
    on, off, _ = path.modulator.edges(u[:3] + 1j * u[3:], theta, path.v_dc)
    on_d, off_d, _ = path.pulses(prep, zeta, theta, u)
    T_c = T_S / 2
    shift = V_DC * ((off_d - on_d) - (off - on)) / T_c  # (dg, leg, carrier) [V]
    lay = model.plant.layout
    i_dq = X0[lay["i_ad"]] + 1j * X0[lay["i_aq"]]
    phase = np.real((np.exp(1j * theta) * i_dq)[:, None] * np.exp(-2j * np.pi * np.arange(3) / 3))
    clear = np.abs(phase) > 0.2 * np.abs(i_dq)[:, None]  # away from a zero crossing
    expected = -np.sign(phase)[:, :, None] * V_DC * t_d / T_c
    assert clear.sum() >= 6
    np.testing.assert_allclose(
        shift[clear], np.broadcast_to(expected, shift.shape)[clear], rtol=1e-12
    )


def test_dead_time_adds_distortion() -> None:
    thd = []
    for t_d in (0.0, 3e-6):
        window = "[{start: 0.02, end: 0.04}]"
        sc = switching_scenario(
            horizon=0.04, switching=f"{{dead_time: {t_d}, waveforms: {window}}}"
        )
        res = simulate(build_model(sc, secondary=fake_secondary()))
        assert res.switching is not None
        thd.append(res.switching.waveforms[0].thd["i_a"])
    assert np.all(thd[1] > 1.5 * thd[0]), thd


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")  # quad's round-off
def test_basis_responses_against_quadrature() -> None:
    """The modes' responses to the collocation's Lagrange polynomials (phi-functions, on both
    sides of the series/recurrence switch) against ``quad``."""
    from mgsim.engine.switching_cpl import LAGRANGE, basis_responses

    lam = np.array([-2e4 + 1.9e4j, -125.0 + 0j, -3e3 - 5e2j, -1e5 + 0j, 1e-3 + 0j])
    T, taus = 1e-4, np.array([0.3e-4, 1e-4])
    got = basis_responses(lam, T, taus)
    for m, la in enumerate(lam):
        for j in range(5):
            for k, tau in enumerate(taus):

                def f(s: float, la: complex = la, j: int = j, tau: float = tau) -> complex:
                    return complex(np.exp(la * (tau - s)) * np.polyval(LAGRANGE[j][::-1], s / T))

                re = quad(lambda s: f(s).real, 0, tau, epsabs=1e-20, epsrel=1e-12, limit=200)[0]
                im = quad(lambda s: f(s).imag, 0, tau, epsabs=1e-20, epsrel=1e-12, limit=200)[0]
                ref = re + 1j * im
                assert abs(got[m, j, k] - ref) <= 1e-9 * max(abs(ref), 1e-12)


def test_reactive_loads_are_series_branches_against_radau() -> None:
    """Q != 0 at switch level: the inductive load at B1 is a series RL branch, the
    capacitive one at B3 a series RC branch, each with the load's impedance at 60 Hz,
    written out here in dq with their own states; a Q step at B1; Radau restarted at every
    switching instant, the PI law measuring the branch currents."""
    step = "[{kind: load_step, time: 1 ms, bus: B1, P: 0.61, Q: 0.3}]"
    sc = switching_scenario(horizon=0.002, events=step, q=(0.2, -0.15))
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    lay, pl = model.plant.layout, model.plant
    assert "i_rd" in lay and "v_cd" in lay
    n = pl.n
    V = np.sqrt(2 / 3) * 380.0
    f = plant_rhs(sc)
    at = {"B1": 0, "B3": 2}

    def branch(p: Array, q: Array, k: int) -> tuple[float, float]:
        y = (2 / 3) * (p[k] - 1j * q[k]) * 1e4 / V**2  # the load's admittance g - j b
        z = 1 / y
        return z.real, z.imag

    def rhs(x: Array, va: Array, p: Array, q: Array) -> tuple[Array, Array]:
        i_l = load_current(sc, x, p, np.zeros(n))  # conductances (B2's load, Q = 0)
        dx = np.zeros_like(x)
        vd, vq = x[lay.indices("v_od")], x[lay.indices("v_oq")]
        R, X = branch(p, q, at["B1"])
        L = X / OMEGA
        i = x[[lay.index("i_rd", "B1"), lay.index("i_rq", "B1")]]
        dx[lay.index("i_rd", "B1")] = (vd[0] - R * i[0]) / L + OMEGA * i[1]
        dx[lay.index("i_rq", "B1")] = (vq[0] - R * i[1]) / L - OMEGA * i[0]
        i_l[0], i_l[n] = i
        R3, X3 = branch(p, q, at["B3"])
        C3 = -1 / (OMEGA * X3)
        vc = x[[lay.index("v_cd", "B3"), lay.index("v_cq", "B3")]]
        i3 = (np.array([vd[2], vq[2]]) - vc) / R3
        dx[lay.index("v_cd", "B3")] = i3[0] / C3 + OMEGA * vc[1]
        dx[lay.index("v_cq", "B3")] = i3[1] / C3 - OMEGA * vc[0]
        i_l[2], i_l[n + 2] = i3
        out: Array = f(x, va, i_l) + dx
        return out, i_l

    p0, q0 = (a[0] for a in model.loads.powers(np.array([0])))
    start = rhs(res.x[0], np.zeros(2 * n), p0, q0)[0]
    branch_states = lay.indices("i_rd", "i_rq", "v_cd", "v_cq")
    rates = np.abs(start[branch_states]) / pl.scale[branch_states]
    assert rates.max() * T_S < 1e-12  # the branches start at their fundamental steady state
    worst = restarted_switching_error(model, res, reference=rhs)
    assert worst < 1e-9, worst  # measured 3.9e-11


@pytest.mark.parametrize(
    ("q1", "event", "words"),
    [
        (0.2, "{kind: load_step, time: 1 ms, bus: B1, P: 0.5, Q: -0.1}", "keep its sign"),
        (-0.2, "{kind: load_step, time: 1 ms, bus: B1, P: 0.0, Q: -0.1}", "purely capacitive"),
    ],
)
def test_reactive_loads_refused_where_no_branch_fits(q1: float, event: str, words: str) -> None:
    from mgsim.scenario.errors import InputError

    text = switching_text(horizon=0.01, events=f"[{event}]", q=(q1, 0.0))
    with pytest.raises(InputError) as info:
        load_scenario("bad.yaml", text)
    assert "buses[0].load.Q" in str(info.value) and words in str(info.value), str(info.value)
    averaged = text.replace(", model: switching, switching: {}", "")
    load_scenario("fine.yaml", averaged)  # the averaged model takes it


def test_common_period() -> None:
    from mgsim.engine.periodic import PeriodicStartError, common_period

    assert common_period(60.0, 1e-4) == 500  # three cycles, 500 samples
    assert common_period(50.0, 1e-4) == 200  # one cycle
    with pytest.raises(PeriodicStartError, match="no common period"):
        common_period(60.0, 1.2345678e-4)
