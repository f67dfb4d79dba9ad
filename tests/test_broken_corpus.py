"""The corpus of broken inputs under ``tests/broken/``, run through the real ``mgsim validate``.

Every ``tests/broken/*.yaml`` is a compact valid scenario with exactly one mistake and a first
line ``# expect: path=<field.path> line=<N> msg=<substring>``: the CLI must exit with code 2
and print, among its problems, ``FILE:N:COL: field.path: message`` with that path, that line, a
column > 0 and the substring in the message (an empty path means a problem of the file itself,
printed as ``FILE:N:COL: message``). ``tests/broken/raw/`` holds inputs that are not scenarios
at all (syntax errors, empty files, other documents, bad bytes), checked against the table
``RAW`` below. Valid files under ``scenarios/`` and ``configs/`` must validate with exit 0.
"""

from __future__ import annotations

import difflib
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

from mgsim.cli import app

ROOT = Path(__file__).resolve().parent.parent
BROKEN = ROOT / "tests" / "broken"
RAW = BROKEN / "raw"
HEADER = re.compile(r"# expect: path=(?P<path>\S*) line=(?P<line>[1-9]\d*) msg=(?P<msg>\S.*)")

runner = CliRunner()


@dataclass(frozen=True)
class Expect:
    """What the validator must report for one broken file."""

    path: str
    line: int | None  # None: any line >= 1 (no meaningful position)
    msg: str


def _corpus() -> list[Path]:
    return sorted(BROKEN.glob("*.yaml"))


def _expect(file: Path) -> Expect:
    first = file.read_text(encoding="utf-8").splitlines()[0]
    match = HEADER.fullmatch(first)
    assert match is not None, f"{file.name}: bad header {first!r}"
    return Expect(match["path"], int(match["line"]), match["msg"])


def _problem_line(file: str) -> re.Pattern[str]:
    """A problem line of ``file``: ``FILE:LINE:COL: rest``."""
    return re.compile(rf"{re.escape(file)}:(?P<line>\d+):(?P<col>\d+): (?P<rest>.+)")


def _check_report(file: str, exit_code: int, stdout: str, stderr: str, expect: Expect) -> None:
    """Exit 2, only located one-line problems on stderr, and the expected one among them."""
    assert "Traceback" not in stdout + stderr, stdout + stderr
    assert exit_code == 2, f"exit {exit_code}\n{stdout}{stderr}"
    assert stdout == "", stdout
    pattern = _problem_line(file)
    lines = stderr.splitlines()
    assert lines, "no problem printed"
    found = []
    for text in lines:
        match = pattern.fullmatch(text)
        assert match is not None, f"not of the form FILE:LINE:COL: ...: {text!r}"
        line, col, rest = int(match["line"]), int(match["col"]), match["rest"]
        assert line >= 1 and col >= 1, text
        prefix = f"{expect.path}: " if expect.path else ""
        if (
            (expect.line is None or line == expect.line)
            and rest.startswith(prefix)
            and expect.msg in rest[len(prefix) :]
        ):
            found.append(text)
    assert found, f"expected {expect} among:\n{stderr}"


def _run_in_process(path: Path) -> Result:
    result = runner.invoke(app, ["validate", str(path)])
    # CliRunner catches exceptions: only a clean exit (typer.Exit -> SystemExit) is allowed.
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    return result


def _run_subprocess(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mgsim", "validate", str(path)],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
        timeout=60,
    )


# --- the corpus ------------------------------------------------------------------------------


def test_corpus_is_large_and_every_file_has_one_header() -> None:
    files = _corpus()
    assert len(files) >= 30
    for file in files:
        text = file.read_text(encoding="utf-8")
        headers = [ln for ln in text.splitlines() if ln.lstrip().startswith("# expect:")]
        assert len(headers) == 1, f"{file.name}: {len(headers)} '# expect:' lines"
        assert text.startswith("# expect: "), f"{file.name}: the header is not the first line"
        expect = _expect(file)
        assert expect.line is not None
        assert expect.line <= len(text.splitlines()), f"{file.name}: line past the end"


def test_corpus_file_names_are_unique_up_to_case() -> None:
    names = [f.name.lower() for f in _corpus()]
    assert len(names) == len(set(names))


@pytest.mark.parametrize("file", _corpus(), ids=lambda p: p.stem)
def test_broken_file_in_process(file: Path) -> None:
    result = _run_in_process(file)
    _check_report(str(file), result.exit_code, result.stdout, result.stderr, _expect(file))


SUBPROCESS_SAMPLE = [
    "unknown_top_key",
    "missing_dg_filter",
    "mismatched_unit",
    "duplicate_yaml_key",
    "line_to_unknown_bus",
    "load_above_pmax_after_step",
]


@pytest.mark.parametrize("name", SUBPROCESS_SAMPLE)
@pytest.mark.slow
def test_broken_file_as_subprocess(name: str) -> None:
    file = BROKEN / f"{name}.yaml"
    proc = _run_subprocess(file)
    _check_report(str(file), proc.returncode, proc.stdout, proc.stderr, _expect(file))


def test_all_broken_files_at_once_report_each_file() -> None:
    files = _corpus()
    result = runner.invoke(app, ["validate", *map(str, files)])
    assert result.exit_code == 2
    assert result.stdout == ""
    for file in files:
        assert f"{file}:" in result.stderr, file.name


# --- raw inputs that are not scenarios -------------------------------------------------------

RAW_EXPECT: dict[str, Expect] = {
    "syntax_error.yaml": Expect("", 6, "YAML syntax error"),
    "syntax_unclosed.yaml": Expect("", 5, "YAML syntax error"),
    "empty.yaml": Expect("", 1, "the file is empty"),
    "comments_only.yaml": Expect("", 1, "the file is empty"),
    "list_document.yaml": Expect("", 2, "the document is a list"),
    "scalar_document.yaml": Expect("", 3, "the document is a single value"),
    "two_documents.yaml": Expect("", 3, "expected a single document"),
    # The bad byte is on line 3, but the reader reports no position for it (see the report).
    "not_utf8.yaml": Expect("", None, "not UTF-8"),
}


def test_raw_table_matches_the_folder() -> None:
    assert sorted(p.name for p in RAW.iterdir()) == sorted(RAW_EXPECT)
    assert (RAW / "empty.yaml").stat().st_size == 0
    with pytest.raises(UnicodeDecodeError):
        (RAW / "not_utf8.yaml").read_bytes().decode("utf-8")


@pytest.mark.parametrize("name", sorted(RAW_EXPECT))
def test_raw_file_in_process(name: str) -> None:
    file = RAW / name
    result = _run_in_process(file)
    _check_report(str(file), result.exit_code, result.stdout, result.stderr, RAW_EXPECT[name])


@pytest.mark.parametrize("name", ["syntax_error.yaml", "not_utf8.yaml", "empty.yaml"])
@pytest.mark.slow
def test_raw_file_as_subprocess(name: str) -> None:
    file = RAW / name
    proc = _run_subprocess(file)
    _check_report(str(file), proc.returncode, proc.stdout, proc.stderr, RAW_EXPECT[name])


# --- valid inputs ----------------------------------------------------------------------------


def _valid_inputs() -> list[Path]:
    files = sorted((ROOT / "scenarios").rglob("*.yaml"))
    configs = ROOT / "configs"
    if configs.is_dir():
        files += sorted(configs.rglob("*.yaml"))
    return files


def test_there_are_valid_inputs_to_check() -> None:
    files = _valid_inputs()
    assert any(f.is_relative_to(ROOT / "scenarios") for f in files), "no scenarios/*.yaml"


@pytest.mark.parametrize("file", _valid_inputs(), ids=lambda p: str(p.relative_to(ROOT)))
def test_valid_input_validates(file: Path) -> None:
    result = _run_in_process(file)
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert result.stdout.startswith(f"{file}: ok: "), result.stdout


@pytest.mark.slow
def test_valid_inputs_as_one_subprocess() -> None:
    files = _valid_inputs()
    proc = subprocess.run(
        [sys.executable, "-m", "mgsim", "validate", *map(str, files)],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count(": ok: ") == len(files)


# --- known validator bugs (see the report); each test states the behaviour wanted ------------

# The compact valid scenario every corpus file was made from (header line not included).
TEMPLATE = """\
schema_version: 1
name: broken
base: {s_base: 10 kVA, v_ll_rms: 380 V}
simulation: {horizon: 1 s, T_s: 100 us}
dgs:
  - {id: DG1, bus: B1, P_max: 0.9, filter: {r: 0.5 ohm, L: 4.21 mH, C: 20 uF}}
  - {id: DG2, bus: B2, P_max: 0.8, filter: {r: 0.51 ohm, L: 4.2 mH, C: 20 uF}}
  - {id: DG3, bus: B3, P_max: 1.0, filter: {r: 0.52 ohm, L: 4.215 mH, C: 20 uF}}
buses:
  - {id: B1, load: {P: 0.51}}
  - {id: B2, load: {P: 0.51}}
  - {id: B3, load: {P: 0.6}}
lines:
  - {id: L12, from: B1, to: B2, r: 0.151 ohm, L: 0.42 mH}
  - {id: L23, from: B2, to: B3, r: 0.152 ohm, L: 0.41 mH}
  - {id: L31, from: B3, to: B1, r: 0.154 ohm, L: 0.414 mH}
controller: {kind: consensus_fbl, K_v: 250, K_i: 25, a_ij: 0.7}
secondary: {update: {policy: on_events}, slack: auto}
events:
  - {kind: load_step, time: 0.5 s, bus: B1, P: 0.61}
"""


def test_template_is_valid(tmp_path: Path) -> None:
    file = tmp_path / "template.yaml"
    file.write_text(TEMPLATE, encoding="utf-8")
    result = _run_in_process(file)
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("file", _corpus(), ids=lambda p: p.stem)
def test_corpus_file_is_the_template_with_one_edit(file: Path) -> None:
    body = file.read_text(encoding="utf-8").split("\n", 1)[1]
    matcher = difflib.SequenceMatcher(a=TEMPLATE.splitlines(), b=body.splitlines())
    edits = [op for op in matcher.get_opcodes() if op[0] != "equal"]
    assert len(edits) == 1, f"{file.name}: {len(edits)} separate edits of the template"


def _from_template(old: str, new: str) -> str:
    """The template with ``old`` replaced by ``new`` once."""
    assert old in TEMPLATE, old
    return TEMPLATE.replace(old, new, 1)


@dataclass(frozen=True)
class KnownBug:
    """A broken input the validator once mishandled (kept as a regression test)."""

    id: str
    text: str
    expect: Expect
    reason: str


FIXED_BUGS = [
    KnownBug(
        "missing_field_named_like_a_sibling_value",
        _from_template("base: {s_base: 10 kVA, v_ll_rms: 380 V}\n", "").replace(
            "name: broken", "name: base"
        ),
        Expect("base", 1, "missing required field 'base'"),
        "loader._strip_tags drops a path part that equals a value of the same mapping: "
        "'name: base' with no base key -> IndexError in loader._message (traceback, exit 1)",
    ),
    KnownBug(
        "missing_dg_field_named_like_its_id",
        _from_template(
            "{id: DG1, bus: B1, P_max: 0.9, filter: {r: 0.5 ohm, L: 4.21 mH, C: 20 uF}}",
            "{id: filter, bus: B1, P_max: 0.9}",
        ),
        Expect("dgs[0].filter", 6, "missing required field 'filter'"),
        "loader._strip_tags: DG with id 'filter' and no filter is reported as "
        "\"dgs[0]: missing required field '0'\"",
    ),
    KnownBug(
        "unknown_key_named_like_the_tag",
        _from_template("{kind: consensus_fbl,", "{kind: consensus_fbl, consensus_fbl: 3,"),
        Expect("controller.consensus_fbl", 17, "unknown field 'consensus_fbl'"),
        "loader._strip_tags keeps the union tag when the mapping has a key named like it: "
        "path 'controller.consensus_fbl.consensus_fbl', message ends 'allowed here: ' (empty)",
    ),
    KnownBug(
        "int_tag_on_text",
        _from_template("schema_version: 1", "schema_version: !!int abc"),
        Expect("", 1, "YAML error"),
        "yaml_source.YamlDocument catches only yaml.YAMLError; SafeConstructor raises "
        "ValueError for '!!int abc' (traceback, exit 1)",
    ),
    KnownBug(
        "float_tag_on_text",
        _from_template("P_max: 0.9", "P_max: !!float abc"),
        Expect("", 6, "YAML error"),
        "'!!float abc' -> ValueError from SafeConstructor (traceback, exit 1)",
    ),
    KnownBug(
        "bool_tag_on_text",
        _from_template("slack: auto", "slack: !!bool abc"),
        Expect("", 18, "YAML error"),
        "'!!bool abc' -> KeyError from SafeConstructor (traceback, exit 1)",
    ),
    KnownBug(
        "timestamp_tag_on_text",
        _from_template("name: broken", "name: !!timestamp abc"),
        Expect("", 2, "YAML error"),
        "'!!timestamp abc' -> AttributeError from SafeConstructor (traceback, exit 1)",
    ),
    KnownBug(
        "integer_quantity_beyond_float_range",
        _from_template("horizon: 1 s", "horizon: 1" + "0" * 400),
        Expect("simulation.horizon", 4, "finite"),
        "units.parse_quantity: float(10**400) raises OverflowError, which pydantic does not "
        "turn into a validation error (traceback, exit 1)",
    ),
    KnownBug(
        "control_character",
        _from_template("name: broken", "name: bro\x07ken"),
        Expect("", 2, "unacceptable character"),
        "yaml_source: a yaml.ReaderError is reported at 1:1 and its message spans two lines "
        "('  in \"<unicode string>\", position N'), breaking one problem per line",
    ),
    KnownBug(
        "key_with_a_line_break",
        _from_template("slack: auto}\n", 'slack: auto}\n"bad\\nkey": 1\n'),
        Expect("", 19, "unknown field"),
        "loader.format_path writes keys raw: the path of the unknown key 'bad\\nkey' puts a "
        "line break into the problem line",
    ),
]


@pytest.mark.parametrize(
    "bug",
    [pytest.param(b, id=b.id) for b in FIXED_BUGS],
)
def test_fixed_validator_bug(bug: KnownBug, tmp_path: Path) -> None:
    file = tmp_path / f"{bug.id}.yaml"
    file.write_text(bug.text, encoding="utf-8")
    result = runner.invoke(app, ["validate", str(file)])
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    _check_report(str(file), result.exit_code, result.stdout, result.stderr, bug.expect)
