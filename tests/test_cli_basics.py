"""The CLI's `--version`, `validate` summaries and exit codes, and `schema` output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
from typer.testing import CliRunner

from mgsim import __version__
from mgsim.cli import app
from mgsim.scenario.docs import json_schema, markdown_reference
from mgsim.scenario.yaml_source import YamlDocument

runner = CliRunner()


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"mgsim {__version__}"


def test_validate_prints_one_summary_line_per_file(root: Path) -> None:
    files = [str(root / "scenarios" / n) for n in ("three_dg.yaml", "six_dg_inverter.yaml")]
    result = runner.invoke(app, ["validate", *files])
    assert result.exit_code == 0, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 2
    assert "3 DGs" in lines[0] and "3 lines" in lines[0] and "1 event," in lines[0]
    assert "horizon 2.5 s" in lines[0]
    assert "6 DGs" in lines[1] and "6 lines" in lines[1] and "2 events" in lines[1]


def test_validate_mixed_files_exit_2_and_reports_only_the_bad_one(
    root: Path, tmp_path: Path
) -> None:
    good = root / "scenarios" / "three_dg.yaml"
    bad = tmp_path / "bad.yaml"
    bad.write_text(good.read_text().replace("K_v: 250", "K_v: -1"))
    result = runner.invoke(app, ["validate", str(good), str(bad)])
    assert result.exit_code == 2
    assert f"{good}: ok" in result.output
    bad_lines = [ln for ln in result.output.splitlines() if ln.startswith(str(bad))]
    assert len(bad_lines) == 1
    assert "controller.K_v" in bad_lines[0] and "greater than 0" in bad_lines[0]


@pytest.mark.slow
def test_validate_as_subprocess_exits_2_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    proc = subprocess.run(
        [sys.executable, "-m", "mgsim", "validate", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr + proc.stdout
    assert proc.stderr.startswith(f"{bad}:")
    assert "YAML syntax error" in proc.stderr


def test_no_arguments_shows_help() -> None:
    result = runner.invoke(app, [])
    assert "validate" in result.output and "schema" in result.output


def test_schema_is_json_that_accepts_every_bundled_scenario(root: Path) -> None:
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    jsonschema.Draft202012Validator.check_schema(schema)
    scenarios = sorted((root / "scenarios").glob("*.yaml"))
    assert scenarios
    for path in scenarios:
        jsonschema.validate(YamlDocument(path.read_text()).data, schema)


def test_schema_rejects_an_unknown_key_and_a_bad_choice(root: Path) -> None:
    schema = json.loads(json_schema())
    data = YamlDocument((root / "scenarios" / "three_dg.yaml").read_text()).data
    validator = jsonschema.Draft202012Validator(schema)
    assert not list(validator.iter_errors(data))
    data["simulaton"] = {}
    assert list(validator.iter_errors(data))
    del data["simulaton"]
    data["controller"]["kind"] = "fuzzy"
    assert list(validator.iter_errors(data))


def test_docs_are_up_to_date(root: Path) -> None:
    """docs/scenario.md and docs/scenario.schema.json are what `make docs` generates now."""
    assert (root / "docs" / "scenario.md").read_text() == markdown_reference(), (
        "docs/scenario.md is out of date: run `make docs`"
    )
    assert (root / "docs" / "scenario.schema.json").read_text() == json_schema(), (
        "docs/scenario.schema.json is out of date: run `make docs`"
    )


def test_reference_lists_every_field_with_its_unit() -> None:
    text = markdown_reference()
    for needle in (
        "| `T_s` | quantity | s |",
        "| `L` | quantity | H |",
        "| `P_max` |",
        "| `consensus_sign` |",
        "| `line_model` |",
        "| `P_from` |",
        "| `aij` |",
    ):
        assert needle in text, needle
