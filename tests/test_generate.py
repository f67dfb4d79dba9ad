"""`mgsim generate`: generated grids and feeders validate, have the shape they claim (checked
here independently of the generator), run at their steady state, and bad options are one
line, exit 2."""

from __future__ import annotations

import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mgsim.assembly import build_model
from mgsim.cli import app
from mgsim.engine.run import simulate
from mgsim.scenario import generate
from mgsim.scenario.events import LoadStep
from mgsim.scenario.generate import (
    FILTERS,
    LINES,
    GenerateError,
    Settings,
    feeder_scenario,
    grid_scenario,
)
from mgsim.scenario.loader import load_scenario
from mgsim.scenario.scenario import Scenario
from mgsim.scenario.yaml_source import MAX_VALUES, _Loader

runner = CliRunner()


def _graph(sc: Scenario) -> dict[str, set[str]]:
    adj: dict[str, set[str]] = defaultdict(set)
    for ln in sc.lines:
        adj[ln.from_bus].add(ln.to)
        adj[ln.to].add(ln.from_bus)
    return adj


def _reached(sc: Scenario) -> set[str]:
    adj, seen, todo = _graph(sc), {sc.buses[0].id}, [sc.buses[0].id]
    while todo:
        for nxt in adj[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    return seen


def _table_i(sc: Scenario) -> None:
    """Every filter and line is one of Table I's (as scenarios/three_dg.yaml has them)."""
    three = load_scenario(Path(__file__).parent.parent / "scenarios" / "three_dg.yaml")
    filters = {(d.filter.r, d.filter.L, d.filter.C) for d in three.dgs}
    lines = {(ln.r, ln.L) for ln in three.lines}
    assert {(d.filter.r, d.filter.L, d.filter.C) for d in sc.dgs} == filters
    assert {(ln.r, ln.L) for ln in sc.lines} <= lines
    assert sc.controller.kind == "consensus_fbl" and sc.controller.a_ij == 0.7
    assert sc.secondary.update.policy == "on_events" and sc.secondary.slack == "auto"
    assert sc.simulation.T_s == three.simulation.T_s and sc.base == three.base


@pytest.mark.parametrize(("rows", "cols"), [(1, 2), (2, 2), (3, 4), (5, 1), (7, 6)])
def test_a_grid_has_r_times_c_dgs_and_its_neighbour_lines(rows: int, cols: int) -> None:
    sc = load_scenario("g.yaml", grid_scenario(rows, cols))
    n = rows * cols
    assert len(sc.dgs) == len(sc.buses) == n
    assert len(sc.lines) == rows * (cols - 1) + cols * (rows - 1)
    assert sorted(d.bus for d in sc.dgs) == sorted(b.id for b in sc.buses)  # one DG per bus
    pos = {}
    for b in sc.buses:
        m = re.fullmatch(r"B(\d+)_(\d+)", b.id)
        assert m, b.id
        pos[b.id] = (int(m[1]), int(m[2]))
    assert set(pos.values()) == {(r, c) for r in range(1, rows + 1) for c in range(1, cols + 1)}
    pairs = {frozenset((ln.from_bus, ln.to)) for ln in sc.lines}
    assert len(pairs) == len(sc.lines)  # no parallel lines
    for ln in sc.lines:  # only horizontal and vertical neighbours
        (r1, c1), (r2, c2) = pos[ln.from_bus], pos[ln.to]
        assert abs(r1 - r2) + abs(c1 - c2) == 1
    assert _reached(sc) == set(pos)
    assert all(b.load is not None and b.load.P == 0.5 for b in sc.buses)
    [event] = sc.events
    assert isinstance(event, LoadStep) and event.bus == "B1_1"
    assert event.P == pytest.approx(0.6)  # noqa: SIM300
    assert sc.name == f"grid{rows}x{cols}"
    if n >= 3:
        _table_i(sc)


@pytest.mark.parametrize(("buses", "lateral"), [(2, 0), (10, 0), (10, 2), (9, 2), (12, 11)])
def test_a_feeder_is_a_tree_with_laterals(buses: int, lateral: int) -> None:
    sc = load_scenario("f.yaml", feeder_scenario(buses, lateral))
    assert len(sc.dgs) == len(sc.buses) == buses
    assert len(sc.lines) == buses - 1
    assert _reached(sc) == {b.id for b in sc.buses}  # connected with N - 1 lines: a tree
    adj = _graph(sc)
    degree = sorted(len(adj[b.id]) for b in sc.buses)
    if lateral == 0:  # a chain: two ends, the rest in the middle
        assert degree == [1, 1] + [2] * (buses - 2)
    assert max(degree) <= 3  # a trunk bus: the trunk on both sides and its lateral
    assert sc.events[0].target() == ("bus", f"B{buses}")


def test_feeder_laterals_hang_from_the_trunk() -> None:
    sc = load_scenario("f.yaml", feeder_scenario(9, 2))
    pairs = {(ln.from_bus, ln.to) for ln in sc.lines}
    assert pairs == {
        ("B1", "B2"), ("B2", "B3"), ("B1", "B4"),
        ("B4", "B5"), ("B5", "B6"), ("B4", "B7"),
        ("B7", "B8"), ("B8", "B9"),
    }  # fmt: skip
    _table_i(sc)


def test_the_file_flags_what_is_not_from_the_paper() -> None:
    text = grid_scenario(3, 3)
    assert "# NOT from the paper (flagged):" in text
    assert text.count("NOT from the paper") >= 6
    for f in FILTERS:
        assert f in text
    for ln in LINES:
        assert ln in text


def test_settings_reach_the_file() -> None:
    s = Settings(name="big-one", horizon=1.2, load=0.3, step=-0.2, step_time=0.25)
    sc = load_scenario("g.yaml", grid_scenario(2, 3, s))
    assert sc.name == "big-one" and sc.simulation.horizon == 1.2
    assert all(b.load is not None and b.load.P == 0.3 for b in sc.buses)
    [event] = sc.events
    assert isinstance(event, LoadStep) and event.time == 0.25
    assert event.P == pytest.approx(0.1)  # noqa: SIM300


@pytest.mark.parametrize(
    ("call", "option"),
    [
        (lambda: grid_scenario(0, 3), "--rows"),
        (lambda: grid_scenario(3, -1), "--cols"),
        (lambda: grid_scenario(1, 1), "--rows/--cols"),
        (lambda: grid_scenario(34, 34), "--rows/--cols"),
        (lambda: grid_scenario(10**9, 10**9), "--rows"),
        (lambda: feeder_scenario(1), "--buses"),
        (lambda: feeder_scenario(1514), "--buses"),
        (lambda: feeder_scenario(5, 5), "--lateral-length"),
        (lambda: feeder_scenario(5, 0, Settings(name="a b")), "--name"),
        (lambda: feeder_scenario(5, 0, Settings(horizon=5000)), "--horizon"),
        (lambda: feeder_scenario(5, 0, Settings(step_time=2.5)), "--step-time"),
        (lambda: feeder_scenario(5, 0, Settings(load=0.95)), "--load"),
        (lambda: feeder_scenario(5, 0, Settings(step=-0.6)), "--step"),
    ],
)
def test_out_of_range_options_name_the_option(call: object, option: str) -> None:
    with pytest.raises(GenerateError) as info:
        call()  # type: ignore[operator]
    assert info.value.option == option


def test_the_value_count_is_the_loaders() -> None:
    assert generate.LOADER_VALUES == MAX_VALUES
    for net in (generate.grid_network(3, 5), generate.feeder_network(11, 3)):
        loader = _Loader(generate.scenario_text(net, Settings(name="x"), "d"))
        loader.get_single_node()
        assert loader._values == generate.value_count(len(net.buses), len(net.lines))


@pytest.mark.slow
def test_the_largest_accepted_sizes_validate() -> None:
    sc = load_scenario("g.yaml", grid_scenario(33, 33))
    assert len(sc.dgs) == 1089 and len(sc.lines) == 2 * 33 * 32
    sc = load_scenario("f.yaml", feeder_scenario(1513, 7))
    assert len(sc.dgs) == 1513


def test_a_small_grid_rests_at_its_steady_state_until_the_step() -> None:
    s = Settings(horizon=0.1, step_time=0.05)
    sc = load_scenario("g.yaml", grid_scenario(2, 2, s))
    res = simulate(build_model(sc))
    scale = res.model.plant.scale
    t = res.sample * res.model.T_s
    before, after = res.x[t < 0.05 - 1e-9], res.x[t > 0.05 + 1e-9]
    assert len(before) >= 40
    assert np.max(np.abs(before - res.x[0]) / scale) < 1e-9
    assert np.max(np.abs(after - res.x[0]) / scale) > 1e-3  # the step moves it
    assert np.all(np.isfinite(res.x))


def test_the_command_writes_a_file_and_refuses_to_overwrite_it(tmp_path: Path) -> None:
    out = tmp_path / "g.yaml"
    args = ["generate", "grid", "--rows", "2", "--cols", "3", "-o", str(out)]
    assert runner.invoke(app, args).exit_code == 0
    sc = load_scenario(out)
    assert len(sc.dgs) == 6 and len(sc.lines) == 7
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert result.stderr.strip() == f"-o {out}: exists; --force overwrites it"
    feeder = ["generate", "feeder", "--buses", "5", "--name", "f5", "-o", str(out), "--force"]
    assert runner.invoke(app, feeder).exit_code == 0
    assert load_scenario(out).name == "f5"


def test_without_o_the_yaml_goes_to_stdout() -> None:
    result = runner.invoke(app, ["generate", "feeder", "--buses", "4", "--horizon", "1 s"])
    assert result.exit_code == 0
    sc = load_scenario("stdout.yaml", result.stdout)
    assert len(sc.dgs) == 4 and sc.simulation.horizon == 1.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["grid", "--rows", "0", "--cols", "3"], "--rows: must be a whole number from 1 to"),
        (["grid", "--rows", "-2", "--cols", "3"], "--rows: must be a whole number from 1 to"),
        (["grid", "--rows", "2.5", "--cols", "3"], "--rows: must be a whole number, got '2.5'"),
        (["grid", "--rows", "x", "--cols", "3"], "--rows: must be a whole number, got 'x'"),
        (["grid", "--rows", "40", "--cols", "40"], "--rows/--cols: a 40 x 40 grid would hold"),
        (["grid", "--cols", "3"], "--rows: is required"),
        (["grid", "--rows", "2", "--cols", "2", "--buses", "3"], "--buses: is for 'feeder'"),
        (["feeder", "--buses", "3", "--rows", "2"], "--rows: is for 'grid'"),
        (["feeder", "--buses", "5000"], "--buses: a feeder of 5000 buses would hold"),
        (["tree", "--buses", "3"], "SHAPE: 'tree' is not one of grid, feeder"),
        (["feeder", "--buses", "3", "--load", "nan"], "--load: must be a finite number"),
        (["feeder", "--buses", "3", "--load", "2"], "--load: the total load"),
        (["feeder", "--buses", "3", "--horizon", "0"], "--horizon: must be a time > 0"),
        (["feeder", "--buses", "3", "--horizon", "3 V"], "--horizon: '3 V' is a voltage"),
        (["feeder", "--buses", "3", "--step-time", "9"], "--step-time: must be inside"),
        (["feeder", "--buses", "3", "--name", "a/b"], "--name: 'a/b': use letters"),
    ],
)
def test_a_bad_option_is_one_line_and_exit_2(args: list[str], message: str) -> None:
    result = runner.invoke(app, ["generate", *args])
    assert result.exit_code == 2, result.output
    [line] = result.stderr.splitlines()
    assert line.startswith(message), line
    assert result.stdout == ""


def test_o_to_a_folder_is_refused(tmp_path: Path) -> None:
    result = runner.invoke(app, ["generate", "feeder", "--buses", "3", "-o", str(tmp_path)])
    assert result.exit_code == 2
    assert "is a folder" in result.stderr


def test_the_output_pipes_into_validate() -> None:
    gen = [sys.executable, "-m", "mgsim", "generate", "grid", "--rows", "2", "--cols", "2"]
    check = [sys.executable, "-m", "mgsim", "validate", "/dev/stdin"]
    with subprocess.Popen(gen, stdout=subprocess.PIPE) as first:
        assert first.stdout is not None
        out = subprocess.run(check, stdin=first.stdout, capture_output=True, text=True)
        first.stdout.close()
        assert first.wait() == 0
    assert out.returncode == 0, out.stderr
    assert "ok: scenario 'grid2x2': 4 DGs, 4 buses, 4 lines" in out.stdout
