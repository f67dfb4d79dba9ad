"""Line trips and recloses: against restarted Radau on a plant written out per component, the
post-trip operating point against the network built without the line, the energy an ideal
breaker discards, the rules of a switching sequence, and the runs a user makes."""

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
    plant_rhs,
    restarted_pi_error,
    scenario,
)
from typer.testing import CliRunner

from mgsim.analysis.eigen import spectrum
from mgsim.api import build_model, simulate
from mgsim.assembly import Model
from mgsim.cli import app
from mgsim.engine.linear import scaled_increment
from mgsim.engine.segments import with_fixed_point
from mgsim.engine.steady import steady_state
from mgsim.results import results_metrics
from mgsim.scenario.errors import InputError
from mgsim.scenario.loader import load_scenario, parse_override

Array = NDArray[np.float64]
ROOT = Path(__file__).resolve().parent.parent
TWO_SAMPLE = "controller.di_ref_dt=two_sample_difference"  # stays stable when a line trips
TRIP = (
    "[{kind: load_step, time: 2 ms, bus: B1, P: 0.61}, {kind: line_trip, time: 4 ms, line: L23},"
    " {kind: line_reclose, time: 7 ms, line: L23}]"
)


@pytest.mark.slow
def test_a_trip_and_reclose_match_restarted_radau() -> None:
    sc = scenario(controller=PI, events=TRIP, horizon=0.01)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    line = addresses(sc)
    j = [ln.id for ln in sc.lines].index("L23")
    intact, tripped = plant_rhs(sc), plant_rhs(sc, open_lines={"L23"})

    def breaker(k: int, x: Array, zv: Array, zi: Array) -> None:
        if k == 40:  # the ideal breaker interrupts the current
            x[line["i_ld"][j]] = x[line["i_lq"][j]] = 0.0

    worst = restarted_pi_error(
        model,
        res,
        lambda k: np.array([0.61 if k >= 20 else 0.51, 0.51, 0.6]),
        lambda k: tripped if 40 <= k < 70 else intact,
        breaker,
    )
    assert worst < 1e-7, worst
    i_ld = res.x[41:70, line["i_ld"][j]]
    assert np.abs(i_ld).max() < 1e-12 * model.plant.scale[line["i_ld"][j]]


def _without(name: str, line: str, *sets: str):  # type: ignore[no-untyped-def]
    """A shipped scenario with ``line`` deleted from its lines (and ``sets`` applied)."""
    sc = bundled(name, *sets)
    data = sc.model_dump(by_alias=True)
    data["lines"] = [ln for ln in data["lines"] if ln["id"] != line]
    data["protection"] = {"relays": []}
    import yaml

    return load_scenario("reduced.yaml", yaml.safe_dump(data))


def test_after_a_trip_the_loop_settles_where_the_network_without_the_line_does() -> None:
    """The fixed point of the post-trip map (lines decoupled, the secondary's power flow on the
    remaining lines) against the continuous-time equilibrium of the scenario built without
    the line: same plant states (but the tripped line's, which is 0), same controller states."""
    sets = ("simulation.horizon=0.4", "events=[{kind: line_trip, time: 0.1, line: L23}]")
    tripped = build_model(bundled("three_dg_pi.yaml", *sets))
    k = 2000
    after = tripped.at(k)
    _phi, xs = with_fixed_point(scaled_increment(after, k, tripped.references(np.array([k]))[0]))
    assert xs is not None
    X_trip = xs * tripped.scale
    reduced = build_model(
        _without("three_dg_pi.yaml", "L23", "simulation.horizon=0.4", "events=[]")
    )
    X_red = steady_state(reduced)
    names_trip = [tripped.layout.describe(i) for i in range(tripped.size)]
    names_red = [reduced.layout.describe(i) for i in range(reduced.size)]
    for i, name in enumerate(names_trip):
        if "L23" in name:
            assert abs(X_trip[i]) < 1e-9 * tripped.scale[i]
            continue
        r = names_red.index(name)
        assert X_trip[i] == pytest.approx(X_red[r], abs=1e-9 * tripped.scale[i]), name


def test_the_breaker_discards_the_lines_magnetic_energy(tmp_path: Path) -> None:
    sets = (
        "simulation.horizon=0.3",
        "events=[{kind: line_trip, time: 0.1, line: L31}, {kind: line_reclose, time: 0.2, "
        "line: L31}]",
    )
    sc = bundled("three_dg_pi.yaml", *sets)
    res = simulate(build_model(sc))
    ((time, what, energy),) = [(d.time, d.what, d.energy) for d in res.discarded]
    k = 1000
    line = next(ln for ln in sc.lines if ln.id == "L31")
    at = addresses(sc)
    j = [ln.id for ln in sc.lines].index("L31")
    (row,) = np.flatnonzero(res.sample == k)  # a stored sample (the stride divides it)
    i_d, i_q = res.x[row, at["i_ld"][j]], res.x[row, at["i_lq"][j]]
    assert time == pytest.approx(0.1)
    assert "L31" in what
    # 3/2 (power-invariant factor of the amplitude-invariant dq) x L i^2 / 2
    assert energy == pytest.approx(0.75 * line.L * (i_d**2 + i_q**2), rel=1e-12)
    assert energy > 0


@pytest.mark.parametrize(
    ("events", "message"),
    [
        ("[{kind: line_trip, time: 0.1, line: L99}]", r"events\[0\]\.line.*unknown line 'L99'"),
        ("[{kind: line_reclose, time: 0.1, line: L23}]", r"'L23' is not open"),
        (
            "[{kind: line_trip, time: 0.1, line: L23}, {kind: line_trip, time: 0.2, line: L23}]",
            r"events\[1\]\.line.*already open \(tripped by events\[0\]\)",
        ),
        (
            "[{kind: dg_trip, time: 0.05, dg: DG2}, {kind: line_trip, time: 0.1, line: L23}, "
            "{kind: line_trip, time: 0.2, line: L12}]",
            r"events\[2\]\.line.*island B2 has no DG in service",
        ),
        ("[{kind: line_trip, time: 0.00001, line: L23}]", r"cannot switch on the first sample"),
        ("[{kind: line_trip, time: 9, line: L23}]", r"events\[0\]\.time.*not inside the horizon"),
        (
            "[{kind: line_trip, time: 0.1, line: L23}, {kind: line_reclose, time: 0.1, line: L23}]",
            r"already switches on this sample",
        ),
    ],
)
def test_impossible_switching_is_located(events: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        bundled("three_dg_pi.yaml", f"events={events}")


def test_the_analytic_law_loses_stability_when_a_line_trips_and_the_variant_does_not() -> None:
    """docs/events.md: the analytic d i*/dt differentiates the line currents through the
    controller's model of the whole network, which a trip makes wrong."""
    sets = ("events=[{kind: line_trip, time: 0.6, line: L23}]",)
    analytic = build_model(bundled("three_dg.yaml", *sets))
    variant = build_model(bundled("three_dg_variant.yaml", *sets))
    assert spectrum(analytic, 0.3).stable and not spectrum(analytic, 0.7).stable
    assert spectrum(variant, 0.3).stable and spectrum(variant, 0.7).stable


def test_mgsim_run_reports_the_trip_and_writes_it(tmp_path: Path) -> None:
    events = (
        "events=[{kind: load_step, time: 0.1, bus: B1, P: 0.61}, {kind: line_trip, time: 0.2,"
        " line: L23}, {kind: line_reclose, time: 0.3, line: L23}]"
    )
    args = ["run", str(ROOT / "scenarios" / "three_dg_pi.yaml"), "-o", str(tmp_path)]
    out = CliRunner().invoke(app, [*args, "--no-plots", "--t-end", "0.4", "--set", events])
    assert out.exit_code == 0, out.output
    assert "line L23 tripped" in out.output and "J of stored energy discarded" in out.output
    with h5py.File(tmp_path / "three_dg_pi.h5") as f:
        assert f["resets/time"][()].tolist() == pytest.approx([0.2])
        assert f["resets/energy"].attrs["units"] == "J"
        i = f["line/i_mag"][()]
        j = [n.decode() for n in f["names/line"][()]].index("L23")
        t = f["time"][()]
        inside = (t > 0.2 + 1e-9) & (t < 0.3 - 1e-9)
        assert np.all(i[inside, j] < 1e-12) and i[t > 0.31, j].max() > 1e-3


@pytest.mark.slow
def test_a_sweep_with_a_trip_gives_the_numbers_of_the_single_run(tmp_path: Path) -> None:
    import csv

    events = (
        "events=[{kind: load_step, time: 0.1, bus: B1, P: 0.61}, {kind: line_trip, time: 0.2,"
        " line: L23}]"
    )
    scen = str(ROOT / "scenarios" / "three_dg_pi.yaml")
    sets = ["--set", events, "--set", "simulation.horizon=0.4"]
    swept = CliRunner().invoke(
        app,
        [
            "sweep",
            scen,
            "--param",
            "controller.feedforward=0.9,0.95",
            *sets,
            "-o",
            str(tmp_path / "s"),
        ],
    )
    assert swept.exit_code == 0, swept.output
    with open(tmp_path / "s" / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        ff = row["controller.feedforward"]
        sc = bundled(
            "three_dg_pi.yaml", events, "simulation.horizon=0.4", f"controller.feedforward={ff}"
        )
        single = results_metrics(simulate(build_model(sc))).headline()
        # the same states; the sweep's reduction takes the magnitudes in another order than
        # the run's metrics (an ulp apart at most: tests/test_sweep_reduce.py)
        for key in ("peak_line_current_pu", "peak_voltage_deviation_pu", "max_sharing_error_pu"):
            assert float(row[key]) == pytest.approx(single[key], rel=1e-13, abs=0), key


def _grid(engine: str) -> Model:
    from mgsim.scenario.generate import grid_scenario

    events = (
        "events=[{kind: load_step, time: 0.05, bus: B2_2, P: 0.5}, {kind: line_trip, "
        "time: 0.1, line: L2_2-2_3}, {kind: line_reclose, time: 0.15, line: L2_2-2_3}]"
    )
    sets = (events, "simulation.horizon=0.2", f"simulation.engine={engine}", TWO_SAMPLE)
    return build_model(
        load_scenario("grid.yaml", grid_scenario(3, 3), overrides=tuple(map(parse_override, sets)))
    )


def test_the_sparse_engine_trips_a_line_as_the_dense_one_does() -> None:
    dense, sparse = simulate(_grid("dense")), simulate(_grid("sparse"))
    scale = dense.model.plant.scale
    err = np.max(np.abs(dense.x - sparse.x) / scale)
    assert err < 1e-8, err
    j = dense.model.plant.topology.line_ids.index("L2_2-2_3")
    t = dense.time
    inside = (t > 0.1 + 1e-9) & (t < 0.15 - 1e-9)
    i = dense.line_i_dq[:, j]
    assert np.abs(i[inside]).max() < 1e-12 * scale.max()


def test_constant_power_loads_run_through_a_trip() -> None:
    sets = (
        "buses[0].load.model=constant_power",
        "simulation.horizon=0.3",
        "events=[{kind: line_trip, time: 0.1, line: L23}, {kind: line_reclose, time: 0.2, "
        "line: L23}]",
    )
    res = simulate(build_model(bundled("three_dg_pi.yaml", *sets)))
    assert res.engine_path == "constant_power"
    j = res.model.plant.topology.line_ids.index("L23")
    t = res.time
    inside = (t > 0.1 + 1e-9) & (t < 0.2 - 1e-9)
    assert np.abs(res.line_i_dq[inside, j]).max() < 1e-9
    assert np.abs(res.line_i_dq[t > 0.21, j]).max() > 1e-3


def test_a_load_shed_is_the_step_to_the_share_it_keeps() -> None:
    """Shedding half of B2's load (0.51 pu, Q 0.1 pu) at 0.6 s runs exactly as a step to
    0.255 + j0.05 pu there (halving is exact in binary)."""
    base = ("simulation.horizon=0.8", "buses[1].load.Q=0.1")
    shed = simulate(build_model(bundled(
        "three_dg_pi.yaml", *base,
        "events=[{kind: load_step, time: 0.5, bus: B1, P: 0.61}, "
        "{kind: load_shed, time: 0.6, bus: B2, fraction: 0.5}]",
    )))  # fmt: skip
    step = simulate(build_model(bundled(
        "three_dg_pi.yaml", *base,
        "events=[{kind: load_step, time: 0.5, bus: B1, P: 0.61}, "
        "{kind: load_step, time: 0.6, bus: B2, P: 0.255, Q: 0.05}]",
    )))  # fmt: skip
    np.testing.assert_array_equal(shed.x, step.x)
    np.testing.assert_array_equal(shed.p_set, step.p_set)
    assert shed.q_set[-1, 1] == 0.05 and shed.p_set[-1, 1] == 0.255


def test_shedding_all_of_a_load_and_a_bus_without_load_are_handled() -> None:
    sc = bundled(
        "three_dg_pi.yaml",
        "simulation.horizon=0.4",
        "events=[{kind: load_shed, time: 0.1, bus: B3, fraction: 1.0}]",
    )
    res = simulate(build_model(sc))
    assert res.p_set[-1, 2] == 0.0
    with pytest.raises(InputError, match=r"fraction.*less than or equal to 1"):
        bundled("three_dg_pi.yaml", "events=[{kind: load_shed, time: 0.1, bus: B3, fraction: 2}]")


def test_islands_run_each_with_its_own_secondary_control() -> None:
    """L12 and L23 out: B2 is an island with DG2. Each island shares its own load over its
    own capacity, with its own slack (angle 0): the closed forms of the DC power flow per
    island and of the consensus on each island's agents."""
    events = (
        "events=[{kind: line_trip, time: 0.1, line: L12}, {kind: line_trip, time: 0.1, "
        "line: L23}, {kind: load_step, time: 0.2, bus: B1, P: 0.61}]"
    )
    sc = bundled("three_dg_pi.yaml", events, "simulation.horizon=0.4")
    model = build_model(sc)
    upd = model.updates[-1]
    p_max = np.array([0.9, 0.8, 1.0])
    load = np.array([0.61, 0.51, 0.6])
    main = (load[0] + load[2]) / (p_max[0] + p_max[2])
    assert upd.K_u == pytest.approx([main, load[1] / p_max[1], main], rel=1e-8)
    assert upd.delta[1] == 0.0  # DG2, alone, is its island's slack
    # the other island: the slack DG3 at 0, B1's angle from the one line L31 between them
    assert upd.delta[2] == 0.0 and upd.delta[0] != 0.0
    res = simulate(model)
    assert np.isfinite(res.x).all()
    # island B2 holds its own balance: DG2 carries B2's load (lines to it carry nothing)
    p_dg2 = res.summary()["final_p_pu"][1]
    assert p_dg2 == pytest.approx(res.load_p[-1, 1], rel=1e-3)
