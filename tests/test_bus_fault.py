"""Bus faults: restarted Radau on a plant written out per component with the fault branch,
the faulted fixed point against the phasor laws of the modified network, the energy the
clearing discards, the rules, and the runs a user makes."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from support import PI, addresses, bundled, fake_secondary, load_current, pi_step, scenario
from typer.testing import CliRunner

from mgsim.api import build_model, simulate
from mgsim.cli import app
from mgsim.engine.linear import scaled_map
from mgsim.engine.segments import with_fixed_point
from mgsim.scenario.errors import InputError
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]
ROOT = Path(__file__).resolve().parent.parent
R_F, X_F = 0.4, 0.3  # [ohm]
FAULT = f"[{{kind: bus_fault, time: 3 ms, clear: 6 ms, bus: B2, R: {R_F}, X: {X_F}}}]"


@pytest.mark.slow
def test_a_fault_and_its_clearing_match_restarted_radau() -> None:
    sc = scenario(controller=PI, events=FAULT, horizon=0.009)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    pl, lay = model.plant, model.layout
    nx, n = pl.nx, 3
    w = 2 * np.pi * sc.base.f_nominal
    at = addresses(sc)
    fd, fq = lay.index("i_fd", "B2"), lay.index("i_fq", "B2")
    b2 = 1  # bus index of B2
    x = res.x[0].copy()
    zv = res.z[0, lay.indices("pi_v_int_d", "pi_v_int_q") - nx].copy()
    zi = res.z[0, lay.indices("pi_i_int_d", "pi_i_int_q") - nx].copy()
    L_f = X_F / w
    worst = 0.0
    for k in range(model.n_samples):
        on = 30 <= k < 60
        if k == 60:  # cleared: the fault current is interrupted
            x[fd] = x[fq] = 0.0
        p = np.array([0.51, 0.51, 0.6])
        ref = model.references(np.array([k]))[0]
        iL = load_current(sc, x, p, np.zeros(3))
        va, zv, zi = pi_step(sc, x, iL, ref, zv, zi, model.T_s)

        def f(t: float, y: Array, va: Array = va, on: bool = on, p: Array = p) -> Array:
            dx = _plant(sc, at, y, va, load_current(sc, y, p, np.zeros(3)), w, n)
            if on:  # the branch from B2 to ground, written out here
                vd, vq = y[at["v_od"][b2]], y[at["v_oq"][b2]]
                dx[fd] = (vd - R_F * y[fd]) / L_f + w * y[fq]
                dx[fq] = (vq - R_F * y[fq]) / L_f - w * y[fd]
                C = sc.dgs[b2].filter.C
                dx[at["v_od"][b2]] -= y[fd] / C
                dx[at["v_oq"][b2]] -= y[fq] / C
            return dx

        sol = solve_ivp(f, (0.0, model.T_s), x, method="Radau", rtol=1e-11,
                        atol=1e-11 * pl.scale)  # fmt: skip
        x = sol.y[:, -1]
        worst = max(worst, float(np.max(np.abs(x - res.x[k + 1]) / pl.scale)))
    assert worst < 1e-7, worst
    assert np.abs(res.x[:31, fd]).max() == 0.0  # off before the fault


def _plant(
    sc: Scenario, at: dict[str, NDArray[np.intp]], x: Array, va: Array, iL: Array, w: float, n: int
) -> Array:
    """Eqs (1)-(6) per component (the fault branch's states untouched: zero derivative)."""
    dx = np.zeros_like(x)
    bus = {dg.bus: k for k, dg in enumerate(sc.dgs)}
    out_d, out_q = np.zeros(n), np.zeros(n)
    vd, vq = x[at["v_od"]], x[at["v_oq"]]
    for j, ln in enumerate(sc.lines):
        ild, ilq = x[at["i_ld"][j]], x[at["i_lq"][j]]
        a, b = bus[ln.from_bus], bus[ln.to]
        out_d[a] += ild
        out_q[a] += ilq
        out_d[b] -= ild
        out_q[b] -= ilq
        dx[at["i_ld"][j]] = (-ln.r * ild + vd[a] - vd[b]) / ln.L + w * ilq
        dx[at["i_lq"][j]] = (-ln.r * ilq + vq[a] - vq[b]) / ln.L - w * ild
    for k, dg in enumerate(sc.dgs):
        r, L, C = dg.filter.r, dg.filter.L, dg.filter.C
        iad, iaq = x[at["i_ad"][k]], x[at["i_aq"][k]]
        dx[at["i_ad"][k]] = (-r * iad - vd[k] + va[k]) / L + w * iaq
        dx[at["i_aq"][k]] = (-r * iaq - vq[k] + va[n + k]) / L - w * iad
        dx[at["v_od"][k]] = (iad - out_d[k] - iL[k]) / C + w * vq[k]
        dx[at["v_oq"][k]] = (iaq - out_q[k] - iL[n + k]) / C - w * vd[k]
    return dx


def test_the_faulted_operating_point_obeys_the_phasor_laws() -> None:
    """At the fixed point of the faulted segment: the branch carries v / (R + jX), and the
    faulted bus's currents balance as phasors (filter = load + lines + fault + j w C v)."""
    sets = ("simulation.horizon=0.4", f"events=[{{kind: bus_fault, time: 0.1, clear: 0.3, "
            f"bus: B2, R: {R_F}, X: {X_F}}}]")  # fmt: skip
    sc = bundled("three_dg_pi.yaml", *sets)
    model = build_model(sc)
    k = 2000
    faulted = model.at(k)
    _, xs = with_fixed_point(scaled_map(faulted, k, model.references(np.array([k]))[0]))
    assert xs is not None
    X = xs * model.scale
    lay = model.layout
    v = X[lay.index("v_od", "B2")] + 1j * X[lay.index("v_oq", "B2")]
    i_f = X[lay.index("i_fd", "B2")] + 1j * X[lay.index("i_fq", "B2")]
    assert abs(i_f) > 10.0  # a real fault current [A]
    assert i_f == pytest.approx(v / (R_F + 1j * X_F), rel=1e-9)
    w = 2 * np.pi * sc.base.f_nominal
    i_a = X[lay.index("i_ad", "DG2")] + 1j * X[lay.index("i_aq", "DG2")]
    lines = 0j
    for ln in sc.lines:
        i = X[lay.index("i_ld", ln.id)] + 1j * X[lay.index("i_lq", ln.id)]
        lines += i if ln.from_bus == "B2" else -i if ln.to == "B2" else 0
    p = model.loads.powers(np.array([k]))[0][0]
    x_plant = X[: model.plant.nx]
    iL = load_current(sc, x_plant, p, np.zeros(3))
    i_load = iL[1] + 1j * iL[4]
    C = sc.dgs[1].filter.C
    balance = i_a - (i_load + lines + i_f + 1j * w * C * v)
    assert abs(balance) < 1e-9 * abs(i_f)


def test_clearing_discards_the_branch_energy() -> None:
    sets = ("simulation.horizon=0.4", f"events=[{{kind: bus_fault, time: 0.1, clear: 0.2, "
            f"bus: B3, R: {R_F}, X: {X_F}}}]")  # fmt: skip
    sc = bundled("three_dg_pi.yaml", *sets)
    res = simulate(build_model(sc))
    (d,) = res.discarded
    assert d.time == pytest.approx(0.2) and "fault at B3 cleared" in d.what
    (row,) = np.flatnonzero(res.sample == 2000)
    lay = res.model.layout
    i2 = res.x[row, lay.index("i_fd", "B3")] ** 2 + res.x[row, lay.index("i_fq", "B3")] ** 2
    w = 2 * np.pi * sc.base.f_nominal
    assert d.energy == pytest.approx(0.75 * (X_F / w) * i2, rel=1e-12)
    i_f = res.fault_i_dq
    assert i_f is not None
    t = res.time
    assert np.abs(i_f[(t > 0.2 + 1e-9), 0]).max() < 1e-12


@pytest.mark.parametrize(
    ("events", "message"),
    [
        (
            "[{kind: bus_fault, time: 0.2, clear: 0.1, bus: B2, R: 0, X: 0.1}]",
            r"clear.*not at least",
        ),
        ("[{kind: bus_fault, time: 0.1, clear: 0.3, bus: B9, R: 0, X: 0.1}]", r"unknown bus 'B9'"),
        (
            "[{kind: bus_fault, time: 0.1, clear: 0.3, bus: B2, R: 0, X: 0.1}, "
            "{kind: bus_fault, time: 0.2, clear: 0.4, bus: B2, R: 0, X: 0.1}]",
            r"two faults on one bus cannot overlap",
        ),
        ("[{kind: bus_fault, time: 0.1, clear: 0.3, bus: B2, R: 0, X: 0}]", r"X.*greater than 0"),
        ("[{kind: bus_fault, time: 0.1, clear: 9, bus: B2, R: 0, X: 0.1}]", r"past the horizon"),
    ],
)
def test_bad_faults_are_located(events: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        bundled("three_dg_pi.yaml", f"events={events}")


def test_mgsim_run_writes_the_fault_current(tmp_path: Path) -> None:
    events = "events=[{kind: bus_fault, time: 0.1, clear: 0.15, bus: B2, R: 0.5, X: 0.5}]"
    args = ["run", str(ROOT / "scenarios" / "three_dg_pi.yaml"), "-o", str(tmp_path)]
    out = CliRunner().invoke(app, [*args, "--no-plots", "--t-end", "0.3", "--set", events])
    assert out.exit_code == 0, out.output
    assert "fault at B2 cleared" in out.output
    with h5py.File(tmp_path / "three_dg_pi.h5") as f:
        i = f["fault/i_mag"][()]
        t = f["time"][()]
        assert f["fault/fault"][()].tolist() == [b"B2"]
        assert i[(t > 0.11) & (t < 0.149), 0].min() > 1.0 and i[t > 0.16, 0].max() < 1e-12


def test_the_shipped_fault_scenario_runs_its_story(tmp_path: Path) -> None:
    """scenarios/three_dg_fault.yaml: the fault, the acting relays opening the three lines
    a breaker time after they operate (B2 islanded first, then every bus), the recloses 0.3 s
    later."""
    from mgsim.acting import acted_scenario

    sc = bundled("three_dg_fault.yaml", "simulation.horizon=1.0")
    acted, actions = acted_scenario(sc)
    opened = [a for a in actions if a.opens is not None]
    assert [a.device for a in opened] == ["line L23", "line L12", "line L31"]
    for a in opened:  # each opens a breaker time after its relay, recloses 0.3 s later
        assert a.opens is not None and a.opens == pytest.approx(a.operated + 0.05)
        assert a.closes == pytest.approx(a.opens + 0.3)
    kinds = [e.kind for e in acted.events]
    assert kinds.count("line_trip") == 3 and kinds.count("line_reclose") == 3
    args = ["run", str(ROOT / "scenarios" / "three_dg_fault.yaml"), "-o", str(tmp_path)]
    out = CliRunner().invoke(app, [*args, "--t-end", "1.0"])
    assert out.exit_code == 0, out.output
    assert (tmp_path / "three_dg_fault_protection.png").stat().st_size > 10_000
    assert "opened line L23" in out.output and "reclosed at" in out.output


def test_a_fault_cut_by_the_end_of_the_run_is_still_on_there() -> None:
    from mgsim.schedule.truncate import with_horizon

    events = "events=[{kind: bus_fault, time: 0.1, clear: 0.3, bus: B2, R: 0.5, X: 0.5}]"
    sc = with_horizon(bundled("three_dg_pi.yaml", events), 0.15)
    res = simulate(build_model(sc))
    assert res.discarded == ()  # no clearing inside the run
    i_f = res.fault_i_dq
    assert i_f is not None and np.hypot(*i_f[-1, 0]) > 1.0
