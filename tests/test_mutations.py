"""Random mutations of a valid scenario never crash the validator.

The data of ``scenarios/three_dg.yaml`` is mutated (keys deleted or renamed, values replaced by
random scalars, lists and mappings, list items duplicated or dropped), written back as YAML and
validated: the verdict is a :class:`Scenario` or an :class:`InputError` whose every problem is
located (line and column >= 1) and explained (a non-empty message), never another exception.
"""

from __future__ import annotations

import copy
import re
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mgsim.cli import app
from mgsim.scenario.loader import InputError, load_scenario
from mgsim.scenario.scenario import Scenario
from mgsim.scenario.yaml_source import YamlDocument

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT / "scenarios" / "three_dg.yaml"
BASE: dict[str, Any] = YamlDocument(SOURCE.read_text(encoding="utf-8")).data

T = TypeVar("T")
Draw = Callable[[st.SearchStrategy[T]], T]
Where = tuple[str | int, ...]

runner = CliRunner()


def _all_keys(node: Any) -> set[str]:
    if isinstance(node, dict):
        keys = {str(k) for k in node}
        for value in node.values():
            keys |= _all_keys(value)
        return keys
    if isinstance(node, list):
        return set().union(*(_all_keys(v) for v in node)) if node else set()
    return set()


KEYS = sorted(_all_keys(BASE) | {"kind", "policy", "period", "edges", "from", "to", "source"})
TOP_LEVEL_FIELDS = set(Scenario.model_fields)

# Values users plausibly write: choices, ids, quantities with good and bad units.
WORDS = [
    "",
    " ",
    "auto",
    "pi",
    "consensus_fbl",
    "load_step",
    "load_ramp",
    "periodic",
    "on_events",
    "inverter",
    "synchronous_generator",
    "switching",
    "ac",
    "DG1",
    "DG9",
    "B1",
    "B9",
    "4.2 mX",
    "20 uF",
    "4.21 mH",
    "-1 ohm",
    "0 s",
    "1e-4",
    "1e999 s",
    "100 us",
    "10 kVA",
    "60 Hz",
    "nan",
    "inf",
    "yes",
    "null",
]

# Top-level field names as values once crashed the loader
# (test_broken_corpus.py::test_fixed_validator_bug[missing_field_named_like_a_sibling_value]).
texts = st.one_of(
    st.sampled_from(WORDS), st.sampled_from(sorted(TOP_LEVEL_FIELDS)), st.text(max_size=12)
)
# Integers beyond float range once crashed parse_quantity.
numbers = st.one_of(
    st.integers(min_value=-(10**6), max_value=10**6),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(),
    st.sampled_from([0, -1, -0.0, -1e-9, 1e300, -1e300, 1.7e308, 2**63, 10**300]),
)
scalars = st.one_of(st.none(), st.booleans(), numbers, texts)
# A key with a line break once broke the one-line problem format
# (test_broken_corpus.py::test_fixed_validator_bug[key_with_a_line_break]).
key_texts = st.text(max_size=8)
keys = st.one_of(st.sampled_from(KEYS), key_texts)
values: st.SearchStrategy[Any] = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3),
        st.dictionaries(keys, inner, max_size=3),
    ),
    max_leaves=6,
)


def _places(node: Any, prefix: Where = ()) -> list[Where]:
    """Every path below ``node`` (to mapping entries and list items), depth first."""
    out: list[Where] = []
    if isinstance(node, dict):
        items: list[tuple[str | int, Any]] = list(node.items())
    elif isinstance(node, list):
        items = list(enumerate(node))
    else:
        return out
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_places(value, (*prefix, key)))
    return out


def _container(data: Any, where: Where) -> Any:
    node = data
    for part in where[:-1]:
        node = node[part]
    return node


def _mangle(draw: Draw[Any], key: str) -> str:
    """A misspelling of ``key``, another known key, or random text."""
    how = draw(st.sampled_from(["drop", "double", "swap", "case", "other", "random"]))
    if how == "other":
        return str(draw(st.sampled_from(KEYS)))
    if how == "random" or not key:
        return str(draw(key_texts))
    i = draw(st.integers(min_value=0, max_value=len(key) - 1))
    if how == "drop":
        return key[:i] + key[i + 1 :]
    if how == "double":
        return key[:i] + key[i] + key[i:]
    if how == "swap" and len(key) > 1:
        j = min(i + 1, len(key) - 1)
        i = j - 1
        return key[:i] + key[j] + key[i] + key[j + 1 :]
    return key.swapcase()


def mutate_once(draw: Draw[Any], data: dict[str, Any]) -> str:
    """Apply one random mutation to ``data`` in place; return what was done."""
    places = _places(data)
    entries = [w for w in places if isinstance(_container(data, w), dict)]
    items = [w for w in places if isinstance(_container(data, w), list)]
    ops = ["replace"]
    if entries:
        ops += ["delete_key", "rename_key"]
    if items:
        ops += ["duplicate_item", "drop_item"]
    op = draw(st.sampled_from(ops))
    if op in ("delete_key", "rename_key"):
        where = draw(st.sampled_from(entries))
        parent = _container(data, where)
        key = where[-1]
        value = parent.pop(key)
        if op == "delete_key":
            return f"delete {where}"
        new = _mangle(draw, str(key))
        parent[new] = value
        return f"rename {where} -> {new!r}"
    if op in ("duplicate_item", "drop_item"):
        where = draw(st.sampled_from(items))
        parent = _container(data, where)
        index = where[-1]
        assert isinstance(index, int)
        if op == "drop_item":
            del parent[index]
            return f"drop {where}"
        parent.insert(index, copy.deepcopy(parent[index]))
        return f"duplicate {where}"
    target: Where = draw(st.sampled_from([*places, ()])) if places else ()
    new_value = draw(values)
    if not target:
        if isinstance(new_value, dict):
            data.clear()
            data.update(new_value)
        return f"replace the root by {new_value!r}"
    _container(data, target)[target[-1]] = new_value
    return f"replace {target} by {new_value!r}"


@st.composite
def mutated_texts(draw: Draw[Any], max_mutations: int = 3) -> str:
    """YAML text of the scenario after 1 to ``max_mutations`` random mutations."""
    data = copy.deepcopy(BASE)
    count = draw(st.integers(min_value=1, max_value=max_mutations))
    for _ in range(count):
        mutate_once(draw, data)
    return yaml.safe_dump(data, sort_keys=False)


def _check_verdict(file: str, text: str) -> Scenario | InputError:
    try:
        scenario = load_scenario(file, text=text)
    except InputError as exc:
        assert exc.problems, "an InputError without problems"
        for problem in exc.problems:
            assert problem.file == file
            assert problem.line >= 1, problem
            assert problem.column >= 1, problem
            assert problem.message.strip(), problem
            assert "\n" not in str(problem), problem
        return exc
    assert isinstance(scenario, Scenario)
    return scenario


def test_the_unmutated_scenario_round_trips_through_safe_dump() -> None:
    verdict = _check_verdict("three_dg.yaml", yaml.safe_dump(BASE, sort_keys=False))
    assert isinstance(verdict, Scenario)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_texts())
@pytest.mark.slow
def test_mutated_scenario_is_valid_or_cleanly_invalid(text: str) -> None:
    _check_verdict("mutated.yaml", text)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_texts(max_mutations=8))
@pytest.mark.slow
def test_heavily_mutated_scenario_is_valid_or_cleanly_invalid(text: str) -> None:
    _check_verdict("mutated.yaml", text)


@pytest.mark.parametrize("where", _places(BASE), ids=str)
def test_every_single_deletion_is_handled(where: Where) -> None:
    data = copy.deepcopy(BASE)
    del _container(data, where)[where[-1]]
    verdict = _check_verdict("deleted.yaml", yaml.safe_dump(data, sort_keys=False))
    if len(where) == 1 and where[0] in {"schema_version", "name", "base", "dgs", "buses"}:
        assert isinstance(verdict, InputError)
        assert any(p.path == where[0] for p in verdict.problems), verdict


@pytest.mark.parametrize("replacement", [None, [], {}, "", -1, 1e300, "4.2 mX"], ids=repr)
def test_every_top_level_value_replaced_is_handled(replacement: Any) -> None:
    for key in BASE:
        data = copy.deepcopy(BASE)
        data[key] = replacement
        _check_verdict("replaced.yaml", yaml.safe_dump(data, sort_keys=False))


LOCATED = re.compile(r".+:\d+:\d+: .+")


def _check_cli_output(exit_code: int, stdout: str, stderr: str) -> None:
    assert "Traceback" not in stdout + stderr, stdout + stderr
    assert exit_code in (0, 2), f"exit {exit_code}: {stdout}{stderr}"
    if exit_code == 2:
        assert stderr.strip(), "exit 2 without a problem"
        for line in stderr.rstrip("\n").split("\n"):
            assert LOCATED.fullmatch(line), line
    else:
        assert ": ok: " in stdout


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_texts())
def test_mutated_file_through_the_cli(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / "mutated.yaml"
        file.write_text(text, encoding="utf-8")
        result = runner.invoke(app, ["validate", str(file)])
        assert result.exception is None or isinstance(result.exception, SystemExit), repr(
            result.exception
        )
        _check_cli_output(result.exit_code, result.stdout, result.stderr)


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(texts_=st.lists(mutated_texts(), min_size=3, max_size=3))
@pytest.mark.slow
def test_mutated_files_through_the_cli_subprocess(texts_: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        files: list[str] = []
        for i, text in enumerate(texts_):
            path = Path(tmp) / f"mutated_{i}.yaml"
            path.write_text(text, encoding="utf-8")
            files.append(str(path))
        proc = subprocess.run(
            [sys.executable, "-m", "mgsim", "validate", *files],
            capture_output=True,
            text=True,
            check=False,
            cwd=ROOT,
            timeout=60,
        )
        assert "Traceback" not in proc.stdout + proc.stderr, proc.stderr
        assert proc.returncode in (0, 2), proc.stderr
        for line in proc.stderr.rstrip("\n").split("\n") if proc.stderr else []:
            assert LOCATED.fullmatch(line), line
        for file in files:
            assert f"{file}:" in proc.stdout + proc.stderr
