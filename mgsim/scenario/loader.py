"""Load and validate YAML files into models, with errors that point into the file.

Structure first (pydantic), then the cross-field rules (:mod:`mgsim.scenario.rules`); every
problem is reported through :mod:`mgsim.scenario.errors` against the YAML node, or the
``--set`` override, it comes from.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from mgsim.scenario.base import Loc
from mgsim.scenario.errors import (
    ECHO_LIMIT,
    InputError,
    Problem,
    explain,
    format_path,
    merge_misspellings,
    sorted_problems,
)
from mgsim.scenario.overrides import OverrideError, apply_override, parse_path
from mgsim.scenario.rules import cross_field_problems
from mgsim.scenario.scenario import Scenario
from mgsim.scenario.yaml_source import YamlDocument, YamlSourceError, parse_scalar

__all__ = [
    "InputError",
    "Override",
    "Problem",
    "explain",
    "format_path",
    "load_scenario",
    "parse_override",
    "read_document",
    "read_text",
    "scenario_from_document",
    "validate_document",
]
"""Public names; the error types are re-exported from :mod:`mgsim.scenario.errors`."""

M = TypeVar("M", bound=BaseModel)


@dataclass(frozen=True)
class Override:
    """One ``--set PATH=VALUE`` given on the command line."""

    text: str
    loc: Loc
    value: Any


def parse_override(text: str) -> Override:
    """Read ``PATH=VALUE`` (the value as YAML: ``300``, ``1e-4``, ``"4.2 mH"``, ``[a, b]``).

    Raises
    ------
    InputError
        When the text is not of the form ``PATH=VALUE`` or the path or value cannot be read.
    """
    label = _set_label(text)
    if "=" not in text:
        raise InputError([Problem(label, 0, 0, "", "expected PATH=VALUE, e.g. controller.K_v=300")])
    path, raw = text.split("=", 1)
    try:
        loc = parse_path(path.strip())
        value = parse_scalar(raw) if raw.strip() else None
    except (OverrideError, YamlSourceError, yaml.YAMLError) as exc:
        raise InputError([Problem(label, 0, 0, path.strip(), str(exc))]) from None
    return Override(text, loc, value)


def _set_label(text: str) -> str:
    """``--set PATH=VALUE`` naming an override in messages, a long one cut with its length."""
    if len(text) > ECHO_LIMIT:
        return f"--set {text[:ECHO_LIMIT]}... ({len(text):,} characters)"
    return f"--set {text}"


class _SourceMap:
    """Where each field path comes from: a ``--set`` override or a node of the YAML file."""

    def __init__(self, doc: YamlDocument, file: str, overrides: tuple[Override, ...]) -> None:
        self.doc = doc
        self.file = file
        self.overrides = overrides

    def problem(
        self, loc: Loc, message: str, *, key: bool = False, parent: bool = False
    ) -> Problem:
        for override in reversed(self.overrides):
            if loc[: len(override.loc)] == override.loc:
                label = override.text if " from " in override.text else _set_label(override.text)
                return Problem(label, 0, 0, format_path(loc), message)
        pos = self.doc.locate(loc[:-1] if parent else loc, key=key)
        return Problem(self.file, pos.line, pos.column, format_path(loc), message)


def _validate(
    model: type[M], data: Any, source: _SourceMap, context: dict[str, Any] | None = None
) -> M:
    try:
        return model.model_validate(data, context=context)
    except ValidationError as exc:
        problems = []
        for (loc, message), error in zip(explain(exc, model, data), exc.errors(), strict=True):
            kind = error["type"]
            problems.append(
                source.problem(
                    loc,
                    message,
                    key=kind == "extra_forbidden",
                    parent=kind in ("missing", "union_tag_not_found"),
                )
            )
        raise InputError(sorted_problems(merge_misspellings(problems))) from None


def validate_document(
    model: type[M], doc: YamlDocument, file: str, context: dict[str, Any] | None = None
) -> M:
    """Validate a parsed YAML document against ``model``, raising :class:`InputError`."""
    return _validate(model, doc.data, _SourceMap(doc, file, ()), context)


MAX_INPUT_BYTES = 4 * 1024 * 1024
"""The largest input file read: 4 MiB (scenarios are a few kB; PyYAML scans about 4 MiB a
second, so a file at the cap is answered in about a second)."""


def read_text(path: str | Path) -> str:
    """Read an input file once, as bytes up to :data:`MAX_INPUT_BYTES`, and decode it.

    Reading once lets a pipe (``/dev/stdin``) be an input; line ends are read as
    ``path.read_text`` does (``\\r\\n`` and ``\\r`` become ``\\n``).

    Raises
    ------
    InputError
        When the file is missing, a directory, unreadable, over the size cap or not UTF-8.
    """
    file = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)
    except FileNotFoundError:
        raise InputError([Problem(file, 1, 1, "", "no such file")]) from None
    except IsADirectoryError:
        raise InputError([Problem(file, 1, 1, "", "is a directory, not a file")]) from None
    except OSError as exc:
        raise InputError([Problem(file, 1, 1, "", f"cannot read: {exc.strerror}")]) from None
    if len(data) > MAX_INPUT_BYTES:
        message = (
            f"the file is larger than {MAX_INPUT_BYTES // 2**20} MiB, the most mgsim reads "
            "from an input file"
        )
        raise InputError([Problem(file, 1, 1, "", message)])
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        message = f"not UTF-8 text: byte {data[exc.start]:#04x} ({exc.reason})"
        raise InputError([Problem(file, line, column, "", message)]) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def read_document(path: Path, text: str | None = None) -> YamlDocument:
    """Read and parse a YAML file, raising :class:`InputError` for every reading problem.

    With ``text`` given (the file as read by :func:`read_text`), ``path`` only names it.
    """
    file = str(path)
    if text is None:
        text = read_text(path)
    try:
        return YamlDocument(text)
    except YamlSourceError as exc:
        raise InputError(
            [Problem(file, p.position.line, p.position.column, "", p.message) for p in exc.problems]
        ) from None


def scenario_from_document(
    doc: YamlDocument, file: str, overrides: tuple[Override, ...] = ()
) -> Scenario:
    """Validate a parsed document as a :class:`Scenario`, structure first, then cross-field.

    ``overrides`` are applied to the document's data first; problems they cause are reported
    against the ``--set`` that caused them.
    """
    source = _SourceMap(doc, file, overrides)
    data = doc.data
    for override in overrides:
        try:
            data = apply_override(data, format_path(override.loc), override.value)
        except OverrideError as exc:
            raise InputError([source.problem(override.loc, str(exc))]) from None
    scenario = _validate(Scenario, data, source, context={"defer_cross_checks": True})
    problems = [source.problem(loc, message) for loc, message in cross_field_problems(scenario)]
    if problems:
        raise InputError(sorted_problems(problems))
    return scenario


def load_scenario(
    path: str | Path, text: str | None = None, overrides: tuple[Override, ...] = ()
) -> Scenario:
    """Read, parse and validate a scenario file.

    Parameters
    ----------
    path
        The YAML file. With ``text`` given, only names the source in messages.
    text
        The file's contents, when already read.
    overrides
        Field overrides (from ``--set``, see :func:`parse_override`), applied in order.

    Raises
    ------
    InputError
        With one :class:`Problem` per mistake, each pointing at a line and column of the file
        or at the ``--set`` that caused it.
    """
    path = Path(path)
    return scenario_from_document(read_document(path, text), str(path), overrides)


def located_problem(
    path: str | Path, text: str, loc: Loc, message: str, overrides: tuple[Override, ...] = ()
) -> Problem:
    """A problem found after validation (e.g. the AC power flow not converging) at the field
    ``loc`` of the scenario ``path`` read as ``text`` (or of the ``--set`` that gave it)."""
    return _SourceMap(read_document(Path(path), text), str(path), overrides).problem(loc, message)
