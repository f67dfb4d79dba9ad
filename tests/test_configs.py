"""Files under configs/: sweep definitions and controller presets are checked like scenarios."""

from __future__ import annotations

from pathlib import Path

import pytest

from mgsim.inputs import validate_input as validate_file
from mgsim.scenario.loader import InputError


def _write(tmp_path: Path, root: Path, body: str) -> Path:
    path = tmp_path / "sweep.yaml"
    scenario = root / "scenarios" / "three_dg.yaml"
    path.write_text(f"kind: sweep\nname: s\nscenario: {scenario}\n{body}")
    return path


def test_sweep_counts_cartesian_points(tmp_path: Path, root: Path) -> None:
    path = _write(tmp_path, root, 'aij: "0:1:0.5"\nparams:\n  controller.K_v: "100,200"\n')
    assert "6 points over 2 parameters" in validate_file(path)


@pytest.mark.parametrize(
    ("body", "line", "needle"),
    [
        ('params:\n  controller.Kv: "1,2"\n', 5, "did you mean"),
        ('params:\n  controller.K_v: "-1,2"\n', 5, "greater than 0"),
        ('params:\n  dgs[7].P_max: "1"\n', 5, "no item [7]"),
        ('aij: "1:0:0.1"\n', 4, "stop is below start"),
        ("", 0, "nothing to sweep: give 'aij' or 'params'"),
        ("executor: dask\n", 4, "unknown field 'executor'"),
    ],
)
def test_bad_sweeps_point_at_the_entry(
    tmp_path: Path, root: Path, body: str, line: int, needle: str
) -> None:
    path = _write(tmp_path, root, body)
    with pytest.raises(InputError) as info:
        validate_file(path)
    problem = info.value.problems[0]
    assert problem.line == line, str(problem)
    assert needle in problem.message, str(problem)


def test_sweep_of_a_missing_scenario(tmp_path: Path) -> None:
    path = tmp_path / "sweep.yaml"
    path.write_text('kind: sweep\nname: s\nscenario: nowhere.yaml\naij: "0,1"\n')
    with pytest.raises(InputError) as info:
        validate_file(path)
    assert info.value.problems[0].line == 3
    assert "no scenario file" in info.value.problems[0].message


def test_unknown_file_kind(tmp_path: Path) -> None:
    path = tmp_path / "x.yaml"
    path.write_text("kind: sweeep\n")
    with pytest.raises(InputError) as info:
        validate_file(path)
    assert info.value.problems[0].path == "kind"
    assert "sweep, controller_preset" in info.value.problems[0].message


def test_preset_with_a_bad_gain(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        "kind: controller_preset\nname: p\ncontroller:\n  kind: pi\n  voltage: {kp: -1, ki: 1}\n"
    )
    with pytest.raises(InputError) as info:
        validate_file(path)
    problem = info.value.problems[0]
    assert (problem.line, problem.path) == (5, "controller.voltage.kp")
