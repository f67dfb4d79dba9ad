"""Shipped scenarios by name: both layouts of :mod:`mgsim.bundled`, and `mgsim scenarios`."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mgsim.analysis.cases import SCENARIOS
from mgsim.bundled import (
    BUNDLE_DIR,
    bundled_names,
    bundled_root,
    bundled_scenarios,
    configs_dir,
    describe,
    resolve_scenario,
)
from mgsim.cli import app

runner = CliRunner()

SHIPPED = [
    "six_dg",
    "six_dg_comm",
    "three_dg",
    "three_dg_fault",
    "three_dg_mixed",
    "three_dg_pi",
    "three_dg_variant",
]


@pytest.fixture
def installed(tmp_path: Path) -> Path:
    """The package folder of a fake installed wheel: ``mgsim/_bundled/scenarios/demo.yaml``."""
    package = tmp_path / "site-packages" / "mgsim"
    folder = package / BUNDLE_DIR / "scenarios"
    folder.mkdir(parents=True)
    (folder / "demo.yaml").write_text("# header\nname: demo\ndescription: A demo.\n")
    (folder / "notes.txt").write_text("not a scenario\n")
    return package


def test_checkout_layout_is_the_repository(root: Path) -> None:
    assert bundled_root() == root
    assert SCENARIOS.samefile(root / "scenarios")  # what mgsim repro runs
    assert configs_dir() == root / "configs"
    assert bundled_names() == sorted(p.stem for p in (root / "scenarios").glob("*.yaml"))
    assert set(SHIPPED) <= set(bundled_names())


def test_installed_layout_is_the_package_data(installed: Path) -> None:
    assert bundled_root(installed) == installed / BUNDLE_DIR
    [demo] = bundled_scenarios(installed)
    assert (demo.name, demo.description) == ("demo", "A demo.")
    assert demo.path == installed / BUNDLE_DIR / "scenarios" / "demo.yaml"
    assert resolve_scenario(Path("demo"), installed) == demo.path


def test_the_wheel_ships_the_folders_the_module_reads(root: Path) -> None:
    wheel = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["hatch"]["build"]
    forced = wheel["targets"]["wheel"]["force-include"]
    assert forced["scenarios"] == f"mgsim/{BUNDLE_DIR}/scenarios"
    for sub in ("controllers", "sweeps"):
        assert forced[f"configs/{sub}"] == f"mgsim/{BUNDLE_DIR}/configs/{sub}"
        assert (root / "configs" / sub).is_dir()


def test_every_shipped_scenario_has_a_one_line_description() -> None:
    for s in bundled_scenarios():
        assert s.description and "\n" not in s.description, s.name
        assert "  " not in s.description


@pytest.mark.parametrize("arg", ["three_dg", "three_dg.yaml"])
def test_a_bare_name_resolves_to_the_shipped_file(
    arg: str, root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "three_dg").mkdir()  # a folder of that name (say, results) does not shadow it
    assert resolve_scenario(Path(arg)) == root / "scenarios" / "three_dg.yaml"


def test_an_existing_file_wins_over_a_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    Path("three_dg.yaml").write_text("name: mine\n")
    assert resolve_scenario(Path("three_dg.yaml")) == Path("three_dg.yaml")


@pytest.mark.parametrize("arg", ["nope", "nope.yaml", "sub/three_dg.yaml", "sub/three_dg"])
def test_anything_else_is_returned_unchanged(
    arg: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_scenario(Path(arg)) == Path(arg)


def test_yml_names_resolve_too(installed: Path) -> None:
    folder = installed / BUNDLE_DIR / "scenarios"
    (folder / "other.yml").write_text("name: other\n")
    assert resolve_scenario(Path("other"), installed) == folder / "other.yml"
    assert resolve_scenario(Path("other.yaml"), installed) == folder / "other.yml"
    assert "other" in bundled_names(installed)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("description: >\n  two\n  lines\n", "two lines"),
        ("# yaml-language-server: $schema=x\n#\n# The header.\nname: a\n", "The header."),
        ("# The header.\nname: [unclosed\n", "The header."),
        ("name: a\ndescription: 3\n", ""),
        ("", ""),
    ],
)
def test_describe(text: str, expected: str, tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    assert describe(path) == expected


def test_describe_an_unreadable_file_is_empty(tmp_path: Path) -> None:
    assert describe(tmp_path / "missing.yaml") == ""
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00")
    assert describe(tmp_path / "bin.yaml") == ""


def test_scenarios_command_lists_names_files_and_folders(root: Path) -> None:
    result = runner.invoke(app, ["scenarios"])
    assert result.exit_code == 0, result.output
    assert str(root / "scenarios") in result.output
    assert str(root / "configs") in result.output
    for name in SHIPPED:
        assert f"{name}.yaml" in result.output
    assert "mgsim run three_dg" in result.output


def test_scenarios_paths_are_existing_files() -> None:
    result = runner.invoke(app, ["scenarios", "--paths"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert [Path(ln).stem for ln in lines] == bundled_names()
    assert all(Path(ln).is_file() for ln in lines)


def test_scenarios_without_any_says_so(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from mgsim.commands import scenarios as command

    monkeypatch.setattr(command, "bundled_scenarios", lambda: [])
    monkeypatch.setattr(command, "scenarios_dir", lambda: tmp_path)
    result = runner.invoke(app, ["scenarios"])
    assert result.exit_code == 1
    assert result.output.strip() == f"no scenarios found in {tmp_path}: mgsim is installed badly"


def test_commands_take_a_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["validate", "three_dg", "six_dg_inverter.yaml"])
    assert result.exit_code == 0, result.output
    assert "scenario 'three_dg'" in result.output
    assert "scenario 'six_dg_inverter'" in result.output
    result = runner.invoke(app, ["run", "three_dg", "-o", "out", "--t-end", "0.01", "--no-plots"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "three_dg.h5").is_file()
    result = runner.invoke(app, ["eig", "three_dg_pi", "--modes", "1"])
    assert result.exit_code == 0, result.output
    assert "stable" in result.output


def test_an_unknown_name_is_a_missing_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for command in ("run", "eig", "sweep", "validate"):
        result = runner.invoke(app, [command, "three_dgg"])
        assert result.exit_code == 2, (command, result.output)
        assert result.output.strip() == "three_dgg:1:1: no such file", command
