"""A genset's data in a scenario (mgsim/scenario/genset.py): inconsistent machine data, a
genset without its machine, genset data on an inverter, limits the wrong way round and a
stabilizer without an exciter are each one located message and exit 2, and so is each setting
the genset path does not run; consistent data validate."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from mgsim.cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parent.parent
GENSET = """
  - id: DG3
    bus: B3
    filter: {r: 0.52 ohm, L: 4.19 mH, C: 20 uF}
    P_max: 1.0
    V_set: 1.0
"""


def _scenario(tmp_path: Path, dg3: str) -> Path:
    """three_dg with DG3's entry replaced by ``dg3`` (indented as a list item)."""
    text = (ROOT / "scenarios" / "three_dg.yaml").read_text()
    start = text.index("  - id: DG3")
    end = text.index("\n\n", start)
    path = tmp_path / "genset.yaml"
    path.write_text(text[:start] + dg3.strip("\n") + text[end:])
    return path


def _refusal(tmp_path: Path, extra: str) -> str:
    path = _scenario(tmp_path, GENSET + extra)
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    return result.stderr


@pytest.mark.parametrize(
    ("extra", "where", "what"),
    [
        ("    source: synchronous_generator\n    machine: {x_d_st: 0.4}\n",
         "dgs[2].machine.x_d_st", "x''_d = 0.4 must be below x'_d = 0.302"),
        ("    source: synchronous_generator\n    machine: {x_l: 0.3, x_d_st: 0.28, x_q_st: 0.28}\n",
         "dgs[2].machine.x_l", "x_l = 0.3 must be below x''_d = 0.28"),
        ("    source: synchronous_generator\n    machine: {T_d0_st: 9 s}\n",
         "dgs[2].machine.T_d0_st", "T''_d0 = 9.0 s must be below T'_d0 = 8.0 s"),
        ("    source: synchronous_generator\n    machine: {x_q_st: 0.25}\n",
         "dgs[2].machine.x_q_st", "the sixth-order model needs x_q_st = x_d_st"),
        ("    source: synchronous_generator\n",
         "dgs[2].source", "a synchronous generator needs its 'machine' data"),
        ("    machine: {}\n", "dgs[2].machine", "'machine' is for source 'synchronous_generator'"),
        ("    source: synchronous_generator\n    machine: {}\n    exciter: {E_min: 6}\n",
         "dgs[2].exciter.E_min", "E_min must be below E_max"),
        ("    source: synchronous_generator\n    machine: {}\n    pss: {}\n",
         "dgs[2].pss", "a stabilizer acts through the exciter"),
        ("    source: synchronous_generator\n    machine: {}\n"
         "    governor: {model: degov1, T_min: 2}\n",
         "dgs[2].governor.T_min", "T_min must be below T_max"),
        ("    source: synchronous_generator\n    machine: {}\n"
         "    exciter: {model: st1a, V_Rmin: 7}\n",
         "dgs[2].exciter.V_Rmin", "V_Rmin must be below V_Rmax"),
        ("    source: synchronous_generator\n    machine: {}\n    governor: {model: degov9}\n",
         "dgs[2].governor.model", "'degov9' is not a valid choice"),
        ("    source: synchronous_generator\n    machine: {T_q0_t: -1 s}\n",
         "dgs[2].machine.T_q0_t", "greater than 0"),
    ],
)  # fmt: skip
def test_bad_genset_data_is_one_located_message(
    tmp_path: Path, extra: str, where: str, what: str
) -> None:
    message = _refusal(tmp_path, extra)
    line = next(ln for ln in message.splitlines() if where in ln)
    assert str(tmp_path / "genset.yaml") in line and what in line, message


def test_consistent_genset_data_validate(tmp_path: Path) -> None:
    """Good machine, governor, exciter and stabilizer data: the scenario validates."""
    extra = (
        "    source: synchronous_generator\n    machine: {S_rated: 2.5 kVA, H: 1.0}\n"
        "    governor: {}\n    exciter: {}\n    pss: {}\n"
    )
    path = _scenario(tmp_path, GENSET + extra)
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 0, result.output


GOOD = "    source: synchronous_generator\n    machine: {}\n"


@pytest.mark.parametrize(
    ("extra", "sets", "where", "what"),
    [
        ("    source: synchronous_generator\n    machine: {model: two_axis}\n", [],
         "dgs[2].machine.x_q_t", "the two-axis model needs x_q_t = x_d_t"),
        (GOOD + "    limits: {current: 1.5}\n", [],
         "dgs[2].limits", "inverter limits are for inverters"),
        (GOOD, ["buses.0.load.model=constant_power"],
         "buses[0].load.model", "constant-power loads do not run with a genset"),
        (GOOD, ["simulation.control=continuous"],
         "simulation.control", "continuous control does not run with a genset"),
        (GOOD, ["simulation.model=switching"],
         "simulation.model", "the switch-level model does not run with a genset"),
        (GOOD, ["simulation.engine=sparse"],
         "simulation.engine", "gensets run on the dense engine"),
    ],
)  # fmt: skip
def test_what_the_genset_path_does_not_run_is_located(
    tmp_path: Path, extra: str, sets: list[str], where: str, what: str
) -> None:
    path = _scenario(tmp_path, GENSET + extra)
    doc = yaml.safe_load(path.read_text())
    for setting in sets:  # PATH=VALUE, list items by index
        where_, value = setting.split("=")
        *parents, leaf = where_.split(".")
        node = doc
        for key in parents:
            node = node[int(key)] if key.isdigit() else node[key]
        node[leaf] = value
    path.write_text(yaml.safe_dump(doc))
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    line = next((ln for ln in result.stderr.splitlines() if where in ln), "")
    assert what in line, result.stderr


def test_a_genset_in_a_controller_group_is_refused(tmp_path: Path) -> None:
    path = _scenario(tmp_path, GENSET + GOOD)
    path.write_text(path.read_text() + "\ncontrollers:\n  - {name: g, dgs: [DG3], "
                    "controller: {kind: pi}}\n")  # fmt: skip
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    assert "controllers[0].dgs[0]" in result.stderr and "runs no primary controller" in (
        result.stderr
    ), result.stderr
