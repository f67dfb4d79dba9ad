"""Hostile inputs: each is refused fast with one located line and exit code 2, no traceback.

Alias bombs, deep nesting, endless or oversized files, Python tags and huge values, run
through the real ``mgsim validate`` (in process with typer's runner, and as a subprocess with
a timeout for the cases that used to hang); ``mgsim run`` for the alias bomb and a pipe.
"""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

from mgsim.cli import app
from mgsim.scenario.loader import MAX_INPUT_BYTES, load_scenario, read_text
from mgsim.scenario.yaml_source import MAX_DEPTH, MAX_VALUES

ROOT = Path(__file__).resolve().parent.parent
THREE_DG = ROOT / "scenarios" / "three_dg.yaml"

runner = CliRunner()


def _bomb(levels: int = 9) -> str:
    """A "billion laughs" document: level k is a list of 9 aliases of level k - 1."""
    names = "abcdefghijklmnop"[:levels]
    lines = [f"{names[0]}: &{names[0]} [" + ",".join(['"x"'] * 9) + "]"]
    for prev, name in itertools.pairwise(names):
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def _invoke(*args: str, stdin: str | None = None) -> Result:
    result = runner.invoke(app, list(args), input=stdin)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    return result


def _subprocess(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mgsim", *args],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
        timeout=20,
        input=stdin,
    )


def _one_problem(file: str, exit_code: int, stderr: str, line: int, message: str) -> str:
    """Exit 2 and exactly one ``FILE:LINE:COL: message`` line of bounded length."""
    assert "Traceback" not in stderr, stderr
    assert exit_code == 2, f"exit {exit_code}\n{stderr}"
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr[:2000]
    match = re.fullmatch(rf"{re.escape(file)}:(\d+):(\d+): (.+)", lines[0])
    assert match is not None, lines[0][:2000]
    assert int(match[1]) == line and int(match[2]) >= 1, lines[0]
    assert message in match[3], lines[0]
    assert len(lines[0]) < 400, lines[0][:2000]
    return match[3]


def test_alias_bomb_is_refused_at_the_alias_within_a_second(tmp_path: Path) -> None:
    file = tmp_path / "bomb.yaml"
    file.write_text(_bomb(), encoding="utf-8")
    assert file.stat().st_size < 400
    start = time.perf_counter()
    result = _invoke("validate", str(file))
    assert time.perf_counter() - start < 1.0
    # Lines 1-4 (a..d) hold some 8,300 values; the aliases *d of line 5 repeat 7,381 each.
    assert MAX_VALUES == 50_000
    _one_problem(str(file), result.exit_code, result.stderr, 5, "with the alias *d")
    proc = _subprocess("run", str(file), "--no-plots", "--quiet", "-o", str(tmp_path))
    _one_problem(str(file), proc.returncode, proc.stderr, 5, f"more than {MAX_VALUES:,}")


def test_a_few_aliases_still_work_and_recursive_ones_do_not(tmp_path: Path) -> None:
    text = THREE_DG.read_text(encoding="utf-8")
    first = "filter: {r: 0.50 ohm, L: 4.21 mH, C: 20 uF}"
    assert first in text
    text = text.replace(first, "filter: &f {r: 0.50 ohm, L: 4.21 mH, C: 20 uF}")
    text = text.replace("filter: {r: 0.51 ohm, L: 4.20 mH, C: 20 uF}", "filter: *f")
    sc = load_scenario("shared.yaml", text)
    assert sc.dgs[0].filter == sc.dgs[1].filter
    file = tmp_path / "recursive.yaml"
    file.write_text("name: x\nloop: &a\n  - 1\n  - *a\n", encoding="utf-8")
    result = _invoke("validate", str(file))
    _one_problem(str(file), result.exit_code, result.stderr, 4, "*a refers to a value")


def test_deep_nesting_gives_a_located_message(tmp_path: Path) -> None:
    file = tmp_path / "deep.yaml"
    file.write_text("name: x\nfoo: " + "[" * 100_000 + "\n", encoding="utf-8")
    result = _invoke("validate", str(file))
    rest = _one_problem(
        str(file), result.exit_code, result.stderr, 2, f"deeper than {MAX_DEPTH} levels"
    )
    assert "RecursionError" not in rest
    proc = _subprocess("validate", str(file))
    _one_problem(str(file), proc.returncode, proc.stderr, 2, "nested deeper than")


def test_endless_and_oversized_files_are_refused_naming_the_cap(tmp_path: Path) -> None:
    cap = f"larger than {MAX_INPUT_BYTES // 2**20} MiB"
    if Path("/dev/zero").exists():
        result = _invoke("validate", "/dev/zero")
        _one_problem("/dev/zero", result.exit_code, result.stderr, 1, cap)
    file = tmp_path / "big.yaml"
    file.write_bytes(b"name: x\n" + b"#" * MAX_INPUT_BYTES)
    result = _invoke("validate", str(file))
    _one_problem(str(file), result.exit_code, result.stderr, 1, cap)


@pytest.mark.skipif(not Path("/dev/stdin").exists(), reason="needs /dev/stdin")
def test_a_piped_scenario_is_read_once() -> None:
    text = THREE_DG.read_text(encoding="utf-8")
    proc = _subprocess("validate", "/dev/stdin", stdin=text)
    assert proc.returncode == 0, proc.stderr
    assert "/dev/stdin: ok: scenario 'three_dg'" in proc.stdout


def test_read_text_reads_bytes_once_and_keeps_line_ends_as_before(tmp_path: Path) -> None:
    file = tmp_path / "crlf.yaml"
    file.write_bytes(b"name: x\r\nfoo: 1\rbar: 2\n")
    assert read_text(file) == file.read_text(encoding="utf-8") == "name: x\nfoo: 1\nbar: 2\n"


def test_python_tags_are_named_at_their_own_line(tmp_path: Path) -> None:
    file = tmp_path / "tag.yaml"
    file.write_text(
        "name: x\n\ndescription: !!python/object/apply:os.system\n  - echo hi\n",
        encoding="utf-8",
    )
    result = _invoke("validate", str(file))
    rest = _one_problem(
        str(file), result.exit_code, result.stderr, 3, "tag !!python/object/apply:os.system"
    )
    assert re.match(r".*:3:14: ", result.stderr), result.stderr
    assert "not allowed" in rest


def test_huge_values_are_echoed_cut_with_their_length(tmp_path: Path) -> None:
    text = THREE_DG.read_text(encoding="utf-8")
    file = tmp_path / "long_name.yaml"
    file.write_text(text.replace("name: three_dg", 'name: "' + "y" * 1_000_000 + '"'), "utf-8")
    result = _invoke("validate", str(file))
    line = text[: text.index("name: three_dg")].count("\n") + 1
    rest = _one_problem(str(file), result.exit_code, result.stderr, line, "(got 'yyyy")
    assert rest.endswith("'... (1,000,000 characters))"), rest
    file = tmp_path / "long_choice.yaml"
    long_choice = "a" * 100_000
    file.write_text(text.replace("kind: consensus_fbl", f"kind: {long_choice}", 1), "utf-8")
    result = _invoke("validate", str(file))
    assert result.exit_code == 2 and "Traceback" not in result.stderr
    assert "... (100,000 characters) is not a valid choice" in result.stderr, result.stderr
    assert max(len(ln) for ln in result.stderr.splitlines()) < 400


@pytest.mark.slow
def test_a_sweep_reads_its_scenario_from_a_pipe_once(tmp_path: Path) -> None:
    """``mgsim sweep /dev/stdin``: the scenario given directly is read once, not twice."""
    text = (Path(__file__).resolve().parent.parent / "scenarios" / "three_dg.yaml").read_text()
    args = ["sweep", "/dev/stdin", "--aij", "0,1", "--set", "simulation.horizon=0.6"]
    proc = subprocess.run(
        [sys.executable, "-m", "mgsim", *args, "-o", str(tmp_path / "sw")],
        input=text,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "sw" / "sweep.h5").is_file()
