"""Bus faults: restarted Radau on a plant written out per component with the fault branch,
the faulted fixed point against the phasor laws of the modified network, the energy the
clearing discards, the rules, and the runs a user makes."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from numpy.typing import NDArray
from support import (
    PI,
    addresses,
    bundled,
    fake_secondary,
    load_current,
    plant_rhs,
    restarted_pi_error,
    scenario,
)
from typer.testing import CliRunner

from mgsim.api import build_model, simulate
from mgsim.cli import app
from mgsim.engine.linear import scaled_increment
from mgsim.engine.segments import with_fixed_point
from mgsim.scenario.errors import InputError

Array = NDArray[np.float64]
ROOT = Path(__file__).resolve().parent.parent
R_F, X_F = 0.4, 0.3  # [ohm]
FAULT = f"[{{kind: bus_fault, time: 3 ms, clear: 6 ms, bus: B2, R: {R_F}, X: {X_F}}}]"


@pytest.mark.slow
def test_a_fault_and_its_clearing_match_restarted_radau() -> None:
    sc = scenario(controller=PI, events=FAULT, horizon=0.009)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    lay = model.layout
    w = 2 * np.pi * sc.base.f_nominal
    at = addresses(sc)
    fd, fq = lay.index("i_fd", "B2"), lay.index("i_fq", "B2")
    b2, L_f = 1, X_F / w  # bus index of B2; the branch inductance
    C = sc.dgs[b2].filter.C
    plant = plant_rhs(sc)  # the fault branch's states do not move in it

    def faulted(x: Array, va: Array, iL: Array) -> Array:
        """The plant with the branch from B2 to ground, written out here."""
        dx = plant(x, va, iL)
        vd, vq = x[at["v_od"][b2]], x[at["v_oq"][b2]]
        dx[fd] = (vd - R_F * x[fd]) / L_f + w * x[fq]
        dx[fq] = (vq - R_F * x[fq]) / L_f - w * x[fd]
        dx[at["v_od"][b2]] -= x[fd] / C
        dx[at["v_oq"][b2]] -= x[fq] / C
        return dx

    def clearing(k: int, x: Array, zv: Array, zi: Array) -> None:
        if k == 60:  # cleared: the fault current is interrupted
            x[fd] = x[fq] = 0.0

    worst = restarted_pi_error(
        model,
        res,
        lambda k: np.array([0.51, 0.51, 0.6]),
        lambda k: faulted if 30 <= k < 60 else plant,
        clearing,
    )
    assert worst < 1e-7, worst
    assert np.abs(res.x[:31, fd]).max() == 0.0  # off before the fault


def test_the_faulted_operating_point_obeys_the_phasor_laws() -> None:
    """At the fixed point of the faulted segment: the branch carries v / (R + jX), and the
    faulted bus's currents balance as phasors (filter = load + lines + fault + j w C v)."""
    sets = ("simulation.horizon=0.4", f"events=[{{kind: bus_fault, time: 0.1, clear: 0.3, "
            f"bus: B2, R: {R_F}, X: {X_F}}}]")  # fmt: skip
    sc = bundled("three_dg_pi.yaml", *sets)
    model = build_model(sc)
    k = 2000
    faulted = model.at(k)
    _, xs = with_fixed_point(scaled_increment(faulted, k, model.references(np.array([k]))[0]))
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


def test_energy_balance_through_a_fault_its_clearing_and_a_trip() -> None:
    """At every sample, on that sample's network: P_G = P_L + line losses + fault losses
    + d/dt (energy in C_f, the line and the fault inductances); at each reset, the energy
    the ideal breaker discards is the stored energy it removes."""
    events = (
        "[{kind: load_step, time: 1 ms, bus: B1, P: 0.7}, "
        f"{{kind: bus_fault, time: 3 ms, clear: 6 ms, bus: B2, R: {R_F}, X: {X_F}}}, "
        "{kind: line_trip, time: 8 ms, line: L23}, {kind: line_reclose, time: 11 ms, line: L23}]"
    )
    sc = scenario(events=events, horizon=0.014)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    lay, pl = model.layout, model.plant
    w = 2 * np.pi * sc.base.f_nominal
    sv, sl = lay.indices("v_od", "v_oq"), lay.indices("i_ld", "i_lq")
    sf = [lay.index("i_fd", "B2"), lay.index("i_fq", "B2")]
    nx = pl.nx
    resets = {round(d.time / 1e-4) for d in res.discarded}
    gaps, flows = [], []
    for row, k in enumerate(res.sample[:-1]):
        if k in resets:
            continue
        net = model.at(int(k)).plant.net
        x = res.x[row, :nx]
        xdot = net.A @ x + net.B_u @ res.u[row] + net.B_L @ res.i_load[row]
        fault_on = 30 <= k < 60
        dW = 1.5 * np.dot(np.tile(pl.C_f, 2) * x[sv], xdot[sv])
        dW += 1.5 * np.dot(np.tile(pl.L_l, 2) * x[sl], xdot[sl])
        dW += 1.5 * (X_F / w) * np.dot(x[sf], xdot[sf]) if fault_on else 0.0
        fault_loss = 1.5 * R_F * np.sum(x[sf] ** 2) if fault_on else 0.0
        s = pl.pu.s_base
        out = res.load_p[row].sum() + res.line_losses[row].sum() + (fault_loss + dW) / s
        gaps.append(res.dg_p[row].sum() - out)
        flows.append(fault_loss / s)
    assert np.max(np.abs(gaps)) < 1e-9
    assert max(flows) > 0.05  # the fault does draw power
    # each reset discards the stored energy it removes: the fault branch's, the line's
    for d in res.discarded:
        (at,) = np.flatnonzero(res.sample == round(d.time / 1e-4))
        x = res.x[at]
        if "fault" in d.what:
            stored = 0.75 * (X_F / w) * np.sum(x[sf] ** 2)
        else:
            line = lay.indices("i_ld", "i_lq")[[1, 4]]  # L23, d and q
            stored = 0.75 * pl.L_l[1] * np.sum(x[line] ** 2)
        assert d.energy == pytest.approx(stored, rel=1e-12), d.what
    assert {d.what.split(" ")[0] for d in res.discarded} == {"fault", "line"}
