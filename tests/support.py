"""Shared helpers of the tests (a plain module, not collected by pytest; tests import it as
``support``, since pytest puts tests/ on ``sys.path``): small scenarios, a stand-in secondary
control, an independent right-hand side of eqs (1)-(6) written out component by component, and
bundled scenarios loaded with ``--set`` overrides."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model, build_model
from mgsim.control.base import MeasurementIndex
from mgsim.engine.run import simulate
from mgsim.model.plant import build_plant
from mgsim.results import Results
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
"""The bundled scenario files."""

THREE_DG = """
schema_version: 1
name: t3
base: {{s_base: 10 kVA, v_ll_rms: 380 V, f_nominal: 60 Hz}}
simulation: {{horizon: {horizon} s, T_s: 100 us, output_stride: {stride}}}
dgs:
  - {{id: DG1, bus: B1, P_max: 0.9, filter: {{r: 0.50 ohm, L: 4.21 mH, C: 20 uF}}}}
  - {{id: DG2, bus: B2, P_max: 0.8, filter: {{r: 0.51 ohm, L: 4.20 mH, C: 20 uF}}}}
  - {{id: DG3, bus: B3, P_max: 1.0, filter: {{r: 0.52 ohm, L: 4.215 mH, C: 20 uF}}}}
buses:
  - {{id: B1, load: {{model: {m1}, P: 0.51, Q: {q1}}}}}
  - {{id: B2, load: {{model: {m2}, P: 0.51}}}}
  - {{id: B3, load: {{model: {m3}, P: 0.60, Q: {q3}}}}}
lines:
  - {{id: L12, from: B1, to: B2, r: 0.151 ohm, L: 0.42 mH}}
  - {{id: L23, from: B2, to: B3, r: 0.152 ohm, L: 0.41 mH}}
  - {{id: L31, from: B3, to: B1, r: 0.154 ohm, L: 0.414 mH}}
controller: {controller}
events: {events}
"""

FBL = (
    "{kind: consensus_fbl, a_ij: 0.7, di_ref_dt: backward_difference, consensus_sign: minus, "
    "a_ij_scale: relative_to_K_v}"
)
PI = "{kind: pi}"
ANALYTIC = (
    "{kind: consensus_fbl, a_ij: 0.7, di_ref_dt: analytic, consensus_sign: minus,"
    " a_ij_scale: relative_to_K_v}"
)
"""The FBL law with the analytic d i*/dt (eqs (14)/(17) as written)."""
STEP = "[{kind: load_step, time: 3 ms, bus: B1, P: 0.61}]"
"""A load step at bus B1 at 3 ms (sample 30), 0.51 -> 0.61 pu."""


def scenario(
    controller: str = FBL,
    events: str = "[]",
    horizon: float = 0.01,
    stride: int = 1,
    models: Sequence[str] = ("constant_impedance",) * 3,
    q: Sequence[float] = (0.0, 0.0),
) -> Scenario:
    """The 3-DG scenario of Table I with the given controller, events and load models."""
    text = THREE_DG.format(
        horizon=horizon,
        stride=stride,
        controller=controller,
        events=events,
        m1=models[0],
        m2=models[1],
        m3=models[2],
        q1=q[0],
        q3=q[1],
    )
    return load_scenario("test.yaml", text)


def bundled(name: str, *sets: str) -> Scenario:
    """The bundled scenario ``scenarios/<name>`` with the ``--set`` overrides ``PATH=VALUE``
    ``sets`` applied in order."""
    return load_scenario(SCENARIOS / name, overrides=tuple(parse_override(s) for s in sets))


def simulated(sc: Scenario) -> tuple[Model, Results]:
    """The model of ``sc`` with :func:`fake_secondary`, and its run."""
    model = build_model(sc, secondary=fake_secondary())
    return model, simulate(model)


def fake_secondary(angles: Sequence[float] = (0.01, -0.02, 0.0)) -> Callable[[Scenario], Any]:
    """A stand-in secondary control: fixed references ``V* = V_set`` at the given angles,
    updated at t = 0 and at every event time."""

    def factory(sc: Scenario) -> tuple[Any, list[float]]:
        delta = np.asarray(angles, dtype=float)
        v_set = np.array([dg.V_set for dg in sc.dgs])

        class Fake:
            def update(self, time: float, p_load: Array) -> Any:
                d = delta * (1.0 + time)  # a different reference after each event
                return SimpleNamespace(
                    time=time,
                    apply_time=time,
                    iterations=1,
                    converged=True,
                    K_u=np.full(len(p_load), p_load.sum() / 2.7),
                    P_ref=p_load.copy(),
                    delta=d,
                    v_ref_dq=np.column_stack([v_set * np.cos(d), v_set * np.sin(d)]),
                    consensus_error=0.0,
                )

        times = [0.0]
        for e in sc.events:
            times.extend(sorted(set(e.span())))
        return Fake(), sorted(set(times))

    return factory


STATE_NAMES = ("i_ad", "i_aq", "v_od", "v_oq", "i_ld", "i_lq")
"""The plant quantities (filter currents, bus voltages, line currents; d and q)."""


def addresses(sc: Scenario) -> dict[str, NDArray[np.intp]]:
    """State indices of each plant quantity, one per component in scenario order, asked from
    the model's StateLayout by name (the references below never assume a block order)."""
    lay = build_plant(sc).layout
    return {name: lay.indices(name) for name in STATE_NAMES}


def plant_rhs(
    sc: Scenario, open_lines: Iterable[str] = (), out_dgs: Iterable[int] = ()
) -> Callable[[Array, Array, Array], Array]:
    """``f(x, v_a, i_L)`` of eqs (1)-(6) written per component (independent of
    ``mgsim.model.components``), states addressed through the plant layout, SI. The lines
    ``open_lines`` and the inverters of the DGs ``out_dgs`` (by index) are out: they carry
    no current and their states do not move."""
    n = len(sc.dgs)
    w = 2 * np.pi * sc.base.f_nominal
    bus = {dg.bus: k for k, dg in enumerate(sc.dgs)}
    at = addresses(sc)
    gone, out = set(open_lines), set(out_dgs)

    def f(x: Array, va: Array, iL: Array) -> Array:
        dx = np.zeros_like(x)
        iad, iaq, vod, voq, ild, ilq = (x[at[name]] for name in STATE_NAMES)
        out_d, out_q = np.zeros(n), np.zeros(n)
        for j, ln in enumerate(sc.lines):
            if ln.id in gone:
                continue  # the breaker is open: i = 0 stays 0
            a, b = bus[ln.from_bus], bus[ln.to]
            out_d[a] += ild[j]
            out_q[a] += ilq[j]
            out_d[b] -= ild[j]
            out_q[b] -= ilq[j]
            dx[at["i_ld"][j]] = (-ln.r * ild[j] + vod[a] - vod[b]) / ln.L + w * ilq[j]
            dx[at["i_lq"][j]] = (-ln.r * ilq[j] + voq[a] - voq[b]) / ln.L - w * ild[j]
        for k, dg in enumerate(sc.dgs):
            r, L, C = dg.filter.r, dg.filter.L, dg.filter.C
            i_d, i_q = (0.0, 0.0) if k in out else (iad[k], iaq[k])
            if k not in out:
                dx[at["i_ad"][k]] = (-r * i_d - vod[k] + va[k]) / L + w * i_q
                dx[at["i_aq"][k]] = (-r * i_q - voq[k] + va[n + k]) / L - w * i_d
            dx[at["v_od"][k]] = (i_d - out_d[k] - iL[k]) / C + w * voq[k]
            dx[at["v_oq"][k]] = (i_q - out_q[k] - iL[n + k]) / C - w * vod[k]
        return dx

    return f


def load_current(sc: Scenario, x: Array, p: Array, q: Array) -> Array:
    """Constant-impedance or constant-power load currents [A], from P = 3/2 v.i directly."""
    n = len(sc.dgs)
    vb2 = (np.sqrt(2.0 / 3.0) * sc.base.v_ll_rms) ** 2
    at = addresses(sc)
    vd, vq = x[at["v_od"]], x[at["v_oq"]]
    out = np.zeros(2 * n)
    for k, b in enumerate(sc.buses):
        sp, sq = p[k] * sc.base.s_base, q[k] * sc.base.s_base
        assert b.load is not None
        if b.load.model == "constant_impedance":
            mag2 = vb2
        elif b.load.model == "constant_power":
            mag2 = vd[k] ** 2 + vq[k] ** 2
        else:
            raise NotImplementedError
        # S = 3/2 v conj(i)  =>  i = (2/3) conj(S) v / |v|^2 at the rated (or actual) |v|
        i = (2.0 / 3.0) * (sp - 1j * sq) * (vd[k] + 1j * vq[k]) / mag2
        out[k], out[n + k] = i.real, i.imag
    return out


def fbl_reference_current(
    sc: Scenario, x: Array, iL: Array, ref: Array, a: Array, received: Array | None = None
) -> Array:
    """Eq (14) per DG with the '-' consensus sign, written out per component [A].

    ``received[i, j]`` is the error ``(e_d, e_q)`` of DG ``j`` as DG ``i`` has it (a delayed
    link's is old) [V], shape ``(n, n, 2)``; by default every neighbour's current error."""
    n = len(sc.dgs)
    w = 2 * np.pi * sc.base.f_nominal
    ctl = sc.controller
    assert ctl.kind == "consensus_fbl"
    bus = {dg.bus: k for k, dg in enumerate(sc.dgs)}
    at = addresses(sc)
    ild, ilq = x[at["i_ld"]], x[at["i_lq"]]
    out_d, out_q = np.zeros(n), np.zeros(n)
    for j, ln in enumerate(sc.lines):
        out_d[bus[ln.from_bus]] += ild[j]
        out_q[bus[ln.from_bus]] += ilq[j]
        out_d[bus[ln.to]] -= ild[j]
        out_q[bus[ln.to]] -= ilq[j]
    vod, voq = x[at["v_od"]], x[at["v_oq"]]
    ed, eq = vod - ref[:n], voq - ref[n:]
    i_star = np.zeros(2 * n)
    for k, dg in enumerate(sc.dgs):
        C = dg.filter.C
        f_d = (-out_d[k] - iL[k]) / C + w * voq[k]
        f_q = (-out_q[k] - iL[n + k]) / C - w * vod[k]
        got_d = ed if received is None else received[k, :, 0]
        got_q = eq if received is None else received[k, :, 1]
        cons_d = sum(a[k, j] * (ed[k] - got_d[j]) for j in range(n))
        cons_q = sum(a[k, j] * (eq[k] - got_q[j]) for j in range(n))
        i_star[k] = C * (-f_d - ctl.K_v * ed[k] - cons_d)
        i_star[n + k] = C * (-f_q - ctl.K_v * eq[k] - cons_q)
    return i_star


def fbl_continuous_rhs(
    sc: Scenario,
    a: Array,
    loads: Callable[[float], tuple[Array, Array]],
    ref: Callable[[float], Array],
) -> Callable[[float, Array], Array]:
    """``dx/dt`` of eqs (1)-(6) closed by eqs (14)/(17) applied continuously, with the loads
    ``loads(t) = (p, q)`` [pu] and references ``ref(t)`` [V]; ``d i*/dt`` along the model by a
    central difference (exact: ``i*`` is affine in ``x``)."""
    f = plant_rhs(sc)
    n = len(sc.dgs)

    def closed(t: float, x: Array) -> Array:
        p, q = loads(t)
        r = ref(t)
        iL = load_current(sc, x, p, q)
        i_star = fbl_reference_current(sc, x, iL, r, a)
        fx = f(x, np.zeros(2 * n), iL)  # v_a does not enter the rows i* depends on
        h = 1e-6
        xp, xm = x + h * fx, x - h * fx
        dis = (
            fbl_reference_current(sc, xp, load_current(sc, xp, p, q), r, a)
            - fbl_reference_current(sc, xm, load_current(sc, xm, p, q), r, a)
        ) / (2 * h)
        return f(x, fbl_inverter_voltage(sc, x, i_star, dis), iL)

    return closed


def closed_loop_measurements(model: Model, p: Array, q: Array) -> tuple[Array, Array]:
    """``(A_cl, M_y)`` for constant-impedance loads ``p, q`` [pu]: the plant with the loads
    closed in, ``dx/dt = A_cl x + B_u u``, and the measurements ``y = M_y x`` (without the
    references), composed from the model's matrices independently of the engine's code."""
    pl, n, nx = model.plant, model.plant.n, model.plant.nx
    mi = MeasurementIndex(nx, n)
    Y, _ = model.loads.linear_terms(p, q, np.zeros(n))
    S_v = np.zeros((2 * n, nx))
    S_v[np.arange(2 * n), pl.layout.indices("v_od", "v_oq")] = 1.0
    A_cl = pl.net.A + pl.net.B_L @ Y @ S_v
    My = np.zeros((mi.size, nx))
    My[mi.x] = np.eye(nx)
    My[mi.i_load] = Y @ S_v
    My[mi.di_load] = Y @ S_v @ A_cl
    return A_cl, My


def fbl_inverter_voltage(sc: Scenario, x: Array, i_star: Array, di_star: Array) -> Array:
    """Eq (17) per DG [V]."""
    n = len(sc.dgs)
    w = 2 * np.pi * sc.base.f_nominal
    ctl = sc.controller
    assert ctl.kind == "consensus_fbl"
    out = np.zeros(2 * n)
    at = addresses(sc)
    for k, dg in enumerate(sc.dgs):
        r, L = dg.filter.r, dg.filter.L
        iad, iaq, vod, voq = (x[at[name][k]] for name in STATE_NAMES[:4])
        f_d = (-r * iad - vod) / L + w * iaq - di_star[k]
        f_q = (-r * iaq - voq) / L - w * iad - di_star[n + k]
        out[k] = L * (-f_d - ctl.K_i * (iad - i_star[k]))
        out[n + k] = L * (-f_q - ctl.K_i * (iaq - i_star[n + k]))
    return out


def clip_magnitude(v: Array, limit: float) -> tuple[Array, bool]:
    """``v`` scaled down to the magnitude ``limit``, and whether it was."""
    mag = float(np.hypot(*v))
    return (v * limit / mag, True) if mag > limit else (v, False)


def pi_step(
    sc: Scenario,
    x: Array,
    iL: Array,
    ref: Array,
    zv: Array,
    zi: Array,
    T_s: float,
    i_max: float = np.inf,
    v_max: float = np.inf,
) -> tuple[Array, Array, Array]:
    """One sample of the cascaded PI written out per DG: ``(v_a, z_v next, z_i next)``;
    with limits [pu], the current reference and the voltage are scaled down to them and a
    DG whose reference is limited holds its voltage integrator."""
    n = len(sc.dgs)
    w = 2 * np.pi * sc.base.f_nominal
    ctl = sc.controller
    assert ctl.kind == "pi"
    vb = np.sqrt(2.0 / 3.0) * sc.base.v_ll_rms
    ib = 2.0 * sc.base.s_base / (3.0 * vb)
    bus = {dg.bus: k for k, dg in enumerate(sc.dgs)}
    at = addresses(sc)
    out_l = np.zeros(2 * n)
    for j, ln in enumerate(sc.lines):
        for axis, name in enumerate(("i_ld", "i_lq")):
            out_l[axis * n + bus[ln.from_bus]] += x[at[name][j]]
            out_l[axis * n + bus[ln.to]] -= x[at[name][j]]
    va, zv1, zi1 = np.zeros(2 * n), zv.copy(), zi.copy()
    for k, dg in enumerate(sc.dgs):
        C, L = dg.filter.C, dg.filter.L
        ia = np.array([x[at["i_ad"][k]], x[at["i_aq"][k]]])
        vo = np.array([x[at["v_od"][k]], x[at["v_oq"][k]]])
        ev = np.array([ref[k], ref[n + k]]) - vo
        zvk = np.array([zv[k], zv[n + k]])
        zik = np.array([zi[k], zi[n + k]])
        ff = ctl.feedforward * (np.array([out_l[k], out_l[n + k]]) + np.array([iL[k], iL[n + k]]))
        dec_v = np.array([-w * C * vo[1], w * C * vo[0]])
        i_star, limited = clip_magnitude(
            (ctl.voltage.kp * ev + ctl.voltage.ki * zvk) * ib / vb + ff + dec_v, i_max * ib
        )
        ei = i_star - ia
        dec_i = np.array([-w * L * ia[1], w * L * ia[0]])
        v = (ctl.current.kp * ei + ctl.current.ki * zik) * vb / ib + ctl.feedforward * vo + dec_i
        va[k], va[n + k] = clip_magnitude(v, v_max * vb)[0]
        zv1[k], zv1[n + k] = zvk if limited else zvk + T_s * ev
        zi1[k], zi1[n + k] = zik + T_s * ei
    return va, zv1, zi1


def radau_interval_max(res: Results, k: int, held: Callable[[Array, float], Array]) -> Array:
    """The reference for the peaks between samples: largest ``|i_l|`` per line, then
    ``|v - v*|`` per bus, inside sample interval ``k`` of a run, from Radau (rtol 1e-11) on
    the plant with the inverter voltage ``held(u_k, tau)`` [V] over the interval, maxima on
    201 points of the dense output polished by a bounded scalar search."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import minimize_scalar

    model, sc = res.model, res.model.scenario
    f = plant_rhs(sc)
    T = model.T_s
    row = int(np.flatnonzero(res.sample == k)[0])
    x0, u, p, q = res.x[row], res.u[row], res.p_set[row], res.q_set[row]
    sol = solve_ivp(
        lambda t, x: f(x, held(u, t), load_current(sc, x, p, q)),
        (0.0, T),
        x0,
        method="Radau",
        rtol=1e-11,
        atol=1e-11 * model.plant.scale,
        dense_output=True,
    )
    assert sol.success
    lay, pu, n = model.plant.layout, model.plant.pu, model.plant.n
    ref = res.v_ref[row] / pu.v_base

    def signals(t: Array) -> Array:
        xs = sol.sol(np.atleast_1d(t)).T
        il = np.hypot(xs[:, lay["i_ld"]], xs[:, lay["i_lq"]]) / pu.i_base
        dv = np.hypot(
            xs[:, lay["v_od"]] / pu.v_base - ref[:n], xs[:, lay["v_oq"]] / pu.v_base - ref[n:]
        )
        out: Array = np.concatenate([il, dv], axis=1)
        return out

    grid = np.linspace(0.0, T, 201)
    vals = signals(grid)
    best: Array = vals.max(axis=0)
    for c, j in enumerate(np.argmax(vals, axis=0)):  # polish each maximum on the dense output
        lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
        opt = minimize_scalar(
            lambda t, c=c: -signals(t)[0, c],
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-13},
        )
        best[c] = max(best[c], -opt.fun)
    return best


Rhs = Callable[[Array, Array, Array], Array]
"""``f(x, v_a, i_L)`` of a plant [SI]."""


def restarted_pi_error(
    model: Model,
    res: Results,
    p_at: Callable[[int], Array],
    rhs_at: Callable[[int], Rhs],
    reset: Callable[[int, Array, Array, Array], None] = lambda k, x, zv, zi: None,
) -> float:
    """Worst state error [pu] of a PI run against Radau (rtol 1e-11) restarted at every
    sample: the PI law per DG (:func:`pi_step`) on the held references, the load settings
    ``p_at(k)`` [pu] and the plant ``rhs_at(k)`` over interval ``k``; ``reset(k, x, zv,
    zi)`` changes the plant and integrator states in place before sample ``k`` (a breaker,
    a restart)."""
    from scipy.integrate import solve_ivp

    sc, pl, lay = model.scenario, model.plant, model.layout
    nx = pl.nx
    x = res.x[0].copy()
    zv = res.z[0, lay.indices("pi_v_int_d", "pi_v_int_q") - nx].copy()
    zi = res.z[0, lay.indices("pi_i_int_d", "pi_i_int_q") - nx].copy()
    q = np.zeros(len(sc.buses))
    worst = 0.0
    for k in range(model.n_samples):
        reset(k, x, zv, zi)
        p = p_at(k)
        ref = model.references(np.array([k]))[0]
        va, zv, zi = pi_step(sc, x, load_current(sc, x, p, q), ref, zv, zi, model.T_s)
        f = rhs_at(k)

        def g(t: float, y: Array, f: Rhs = f, va: Array = va, p: Array = p) -> Array:
            return f(y, va, load_current(sc, y, p, q))

        sol = solve_ivp(g, (0.0, model.T_s), x, method="Radau", rtol=1e-11, atol=1e-11 * pl.scale)
        x = sol.y[:, -1]
        worst = max(worst, float(np.max(np.abs(x - res.x[k + 1]) / pl.scale)))
    return worst


def expm_extended(M: Array) -> NDArray[np.longdouble]:
    """``exp(M)`` in extended precision (``np.longdouble``, 64-bit mantissa): the Taylor
    series to degree 30 of ``M / 2^s`` with ``||M / 2^s||_1 <= 1/4``, squared ``s`` times
    (truncation below 1e-40 of the scaled exponential; independent of mgsim's exponentials)."""
    norm = float(np.abs(M).sum(axis=0).max())
    s = max(0, int(np.ceil(np.log2(max(norm, 1e-300) / 0.25))))
    A = M.astype(np.longdouble) / np.longdouble(2) ** s
    eye = np.eye(len(M), dtype=np.longdouble)
    E = eye.copy()
    for j in range(30, 0, -1):  # Horner: I + A (I + A/2 (I + ...))
        E = eye + (A @ E) / np.longdouble(j)
    for _ in range(s):
        E = E @ E
    return E
