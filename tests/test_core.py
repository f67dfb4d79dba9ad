"""The reshaped core: state layout, a controller per DG, the schedule and its segments,
state resets in the engine driver, and the event-kind registry."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pytest
import yaml
from numpy.typing import NDArray

from mgsim.assembly import Model, build_model
from mgsim.control import build_control_law
from mgsim.engine.linear import scaled_map
from mgsim.engine.run import simulate
from mgsim.engine.steady import steady_state
from mgsim.model.layout import StateLayout
from mgsim.scenario.events import (
    EVENT_KINDS,
    BusFault,
    DgJoin,
    DgLeave,
    DgReconnect,
    DgTrip,
    EventBase,
    LineReclose,
    LineTrip,
    LinkFail,
    LinkRestore,
    LoadRamp,
    LoadShed,
    LoadStep,
)
from mgsim.scenario.loader import InputError, load_scenario
from mgsim.scenario.scenario import Scenario
from mgsim.schedule import (
    Change,
    LineSwitch,
    LoadChange,
    StateReset,
    build_schedule,
    compile_event,
    compiles,
)
from mgsim.schedule import compile as compile_module

Array = NDArray[np.float64]
ROOT = Path(__file__).resolve().parent.parent
PI_GAINS: dict[str, Any] = {
    "kind": "pi",
    "voltage": {"kp": 0.5, "ki": 10.0},
    "current": {"kp": 1.0, "ki": 25.0},
    "feedforward": 0.95,
}


def _scenario(tmp_path: Path, edit: dict[str, Any], name: str = "three_dg.yaml") -> Scenario:
    data = yaml.safe_load((ROOT / "scenarios" / name).read_text(encoding="utf-8"))
    data.update(edit)
    path = tmp_path / "edited.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return load_scenario(path)


def _mixed(tmp_path: Path) -> Model:
    group = {"name": "conventional", "dgs": ["DG3"], "controller": PI_GAINS}
    return build_model(_scenario(tmp_path, {"controllers": [group]}))


def test_layout_owns_addresses() -> None:
    lay = StateLayout()
    lay.add("a", "DG", ("x", "y"), base="v")
    lay.add("b", "line", ("l",))
    lay.add("c", "DG", ("x", "y"))
    assert lay.span("a", "b") == slice(0, 3)
    assert lay.index("c", "y") == 4
    assert lay.indices("c", "a").tolist() == [3, 4, 0, 1]
    assert lay.scale(2.0, 5.0).tolist() == [5.0, 5.0, 2.0, 2.0, 2.0]
    with pytest.raises(ValueError, match="not adjacent"):
        lay.span("a", "c")
    with pytest.raises(ValueError, match="duplicate"):
        lay.add("a", "DG", ("z",))


def test_each_group_runs_its_own_law(tmp_path: Path) -> None:
    """DG1-DG2 keep the consensus law (consensus only between them), DG3 runs the PI: its
    rows and states are those of the PI law built on its own."""
    model = _mixed(tmp_path)
    sc, plant, law = model.scenario, model.plant, model.law
    a = plant.topology.a_ij
    assert a[0, 1] == a[1, 0] == pytest.approx(0.7)
    assert a[0, 2] == a[2, 0] == a[1, 2] == a[2, 1] == 0.0
    fbl = build_control_law(plant, sc.controller, model.T_s)
    pi = build_control_law(plant, sc.controllers[0].controller, model.T_s)
    n = plant.n
    rows_fbl, rows_pi = [0, 1, n, n + 1], [2, n + 2]
    assert np.array_equal(law.D[rows_fbl], fbl.D[rows_fbl])
    assert np.array_equal(law.D[rows_pi], pi.D[rows_pi])
    keep = [b * n + 2 for b in range(len(pi.blocks))]  # DG3's PI states
    assert np.array_equal(law.F, pi.F[keep])
    assert np.array_equal(law.F_z, pi.F_z[np.ix_(keep, keep)])
    assert np.array_equal(law.D_z[rows_pi], pi.D_z[np.ix_(rows_pi, keep)])
    assert not law.D_z[rows_fbl].any()
    owners = {model.layout.describe(i) for i in range(plant.nx, model.size)}
    assert owners == {f"DG DG3 {b}[conventional]" for b in pi.blocks}


def test_mixed_controllers_hold_their_operating_point_and_follow_a_step(tmp_path: Path) -> None:
    model = _mixed(tmp_path)
    X0 = steady_state(model)
    phi = scaled_map(model, 0, model.references(np.array([0]))[0])
    x0 = X0 / model.scale
    assert np.max(np.abs(phi[:-1, :-1] @ x0 + phi[:-1, -1] - x0)) < 1e-12
    res = simulate(model)
    assert res.engine_path == "linear"
    # after the step the sampled closed loop still settles: the last samples barely move
    assert np.max(np.abs(np.diff(res.x[-5:], axis=0))) / model.plant.pu.v_base < 1e-2


@pytest.mark.parametrize(
    ("group", "message"),
    [
        ({"name": "g", "dgs": ["DG9"], "controller": PI_GAINS}, "unknown DG 'DG9'"),
        ({"name": "default", "dgs": ["DG1"], "controller": PI_GAINS}, "'default' names"),
    ],
)
def test_bad_groups_are_located(tmp_path: Path, group: dict[str, Any], message: str) -> None:
    with pytest.raises(InputError) as err:
        _scenario(tmp_path, {"controllers": [group]})
    assert any(message in p.message for p in err.value.problems)
    assert all(p.line > 0 for p in err.value.problems)


def test_a_dg_runs_one_controller(tmp_path: Path) -> None:
    groups = [
        {"name": "a", "dgs": ["DG3"], "controller": PI_GAINS},
        {"name": "b", "dgs": ["DG3"], "controller": PI_GAINS},
    ]
    with pytest.raises(InputError) as err:
        _scenario(tmp_path, {"controllers": groups})
    assert any("already in group 'a'" in p.message for p in err.value.problems)


def test_schedule_of_six_dg() -> None:
    sc = load_scenario(ROOT / "scenarios" / "six_dg_inverter.yaml")
    sched = build_schedule(sc)
    T_s = sc.simulation.T_s
    expected = {0, sched.n_samples}
    for e in sc.events:
        expected.update(round(t / T_s) for t in e.span())
    assert set(sched.breakpoints()) == expected
    segs = sched.segments()
    assert [s.first for s in segs[1:]] == [s.last for s in segs[:-1]]
    ramps = [s for s in segs if s.ramp]
    ramp = next(e for e in sc.events if e.kind == "load_ramp")
    assert [(s.first, s.last) for s in ramps] == [
        (round(ramp.span()[0] / T_s), round(ramp.span()[1] / T_s))
    ]


def test_a_state_reset_takes_effect_on_entry(tmp_path: Path) -> None:
    """A reset of line L12's current at sample k: the next stored state is one exact sample
    map applied to the reset state (the driver's segment entry)."""
    model = build_model(load_scenario(ROOT / "scenarios" / "three_dg.yaml"))
    k = 1200
    idx = model.layout.indices("i_ld", "i_lq")[[0, model.plant.m]]
    reset = StateReset(idx, np.zeros(2), "test: line L12 opened and closed")
    sched = dataclasses.replace(model.schedule, resets=((k, reset),), n_samples=k + 3)
    model = dataclasses.replace(model, schedule=sched, stride=1)
    res = simulate(model)
    X = np.concatenate([res.x, res.z], axis=1)
    assert np.max(np.abs(X[k][idx])) > 0.1  # before the reset: the flowing current [A]
    entry = X[k].copy()
    entry[idx] = 0.0
    phi = scaled_map(model, k, model.references(np.array([k]))[0])
    ref = (phi[:-1, :-1] @ (entry / model.scale) + phi[:-1, -1]) * model.scale
    assert np.allclose(X[k + 1], ref, rtol=1e-12, atol=1e-9 * np.abs(ref).max())


def test_every_event_kind_compiles() -> None:
    """Every class of the Event union is registered and has a compile function."""
    kinds = {LoadStep, LoadRamp, LoadShed, BusFault, LineTrip, LineReclose, LinkFail, LinkRestore}
    kinds |= {DgTrip, DgReconnect, DgLeave, DgJoin}
    assert set(EVENT_KINDS) == kinds
    assert set(EVENT_KINDS) <= set(compile_module._COMPILERS)
    trip = LineTrip(kind="line_trip", time=0.30004, line="L12")
    assert compile_event(trip, lambda t: round(t / 1e-4)) == [LineSwitch("L12", 3000, True)]
    step = LoadStep(kind="load_step", time=0.50004, bus="B1", P=0.6)
    assert compile_event(step, lambda t: round(t / 1e-4)) == [
        LoadChange("B1", 5000, 5000, None, 0.6, None)
    ]


def test_a_new_event_kind_is_one_class_and_one_compile_function() -> None:
    class Flicker(EventBase):
        kind: Literal["flicker"]
        at: float
        bus: str

        def span(self) -> tuple[float, float]:
            return self.at, self.at

        def target(self) -> tuple[str, str]:
            return "bus", self.bus

    @compiles(Flicker)
    def _compile(event: Flicker, sample: Any) -> list[Change]:
        k = sample(event.at)
        return [LoadChange(event.bus, k, k, None, 0.0)]

    ev = Flicker(kind="flicker", at=0.25, bus="B2")
    assert compile_event(ev, lambda t: round(t / 1e-3)) == [LoadChange("B2", 250, 250, None, 0.0)]
    assert ev.truncated(0.2) is None and ev.truncated(0.3) is ev
