"""Load and validate YAML files into models, with errors that point into the file.

Every problem becomes one :class:`Problem`: file, line, column, field path and a message that
says what to fix, including "did you mean ...?" for misspelled keys and choices.
"""

from __future__ import annotations

import json
import re
import types
import typing
from dataclasses import dataclass
from difflib import get_close_matches
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from mgsim.scenario.overrides import OverrideError, apply_override, parse_path
from mgsim.scenario.scenario import Loc, Scenario, cross_field_problems
from mgsim.scenario.yaml_source import YamlDocument, YamlSourceError, parse_scalar

M = TypeVar("M", bound=BaseModel)


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input file."""

    file: str
    line: int
    column: int
    path: str
    message: str

    def __str__(self) -> str:
        path = f" {self.path}:" if self.path else ""
        where = f"{self.file}:{self.line}:{self.column}:" if self.line else f"{self.file}:"
        return f"{where}{path} {self.message}"


class InputError(Exception):
    """An input file is invalid; ``problems`` lists every mistake found."""

    def __init__(self, problems: list[Problem]) -> None:
        super().__init__("\n".join(str(p) for p in problems))
        self.problems = problems


_PLAIN_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


def format_path(loc: Loc) -> str:
    """Write a field path as ``dgs[0].filter.L``; unusual keys are quoted: ``["a b"]``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif not isinstance(part, str) or not _PLAIN_KEY.match(part):
            out += f"[{json.dumps(part if isinstance(part, str) else str(part))}]"
        else:
            out += f".{part}" if out else part
    return out


_TAG_KEYS = ("kind", "policy")
"""Keys that tag the unions of the format."""


def _strip_tags(loc: tuple[Any, ...], data: Any) -> Loc:
    """Drop the union-tag entries pydantic inserts in error paths (``controller.pi.K_v``)."""
    out: list[str | int] = []
    node = data
    skipped_tag_of: Any = None
    for part in loc:
        if isinstance(node, dict):
            tags = [node.get(key) for key in _TAG_KEYS]
            if isinstance(part, str) and part in tags and skipped_tag_of is not node:
                skipped_tag_of = node  # the tag pydantic inserts after a tagged union
                continue
            if part in node:
                out.append(part)
                node = node[part]
            else:
                out.append(part)
                node = None
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        else:
            out.append(part)
            node = None
    return tuple(out)


def _model_options(tp: Any, node: Any) -> list[type[BaseModel]]:
    """The model classes a field annotation can hold, narrowed by the data's tag if any."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _model_options(typing.get_args(tp)[0], node)
    if origin in (typing.Union, types.UnionType):
        found: list[type[BaseModel]] = []
        for arg in typing.get_args(tp):
            found.extend(_model_options(arg, node))
        if isinstance(node, dict) and len(found) > 1:
            tagged = [m for m in found if _tag_matches(m, node)]
            return tagged or found
        return found
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [tp]
    return []


def _tag_matches(model: type[BaseModel], node: dict[str, Any]) -> bool:
    for tag in _TAG_KEYS:
        field = model.model_fields.get(tag)
        if field is not None and tag in node:
            return node[tag] in typing.get_args(field.annotation)
    return False


def _element_type(tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _element_type(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(tp):
            if arg is not type(None):
                return _element_type(arg)
    if origin in (tuple, list):
        return typing.get_args(tp)[0]
    return None


def _field_key(model: type[BaseModel], name: str) -> str:
    return model.model_fields[name].alias or name


def allowed_keys(root: type[BaseModel], loc: Loc, data: Any) -> list[str]:
    """Return the keys the mapping at ``loc`` accepts (empty if it is not a model)."""
    models: list[type[BaseModel]] = [root]
    node = data
    for part in loc:
        if isinstance(part, int):
            node = node[part] if isinstance(node, list) and part < len(node) else None
            continue
        next_models: list[type[BaseModel]] = []
        for model in models:
            for name, field in model.model_fields.items():
                if _field_key(model, name) == part:
                    child = node.get(part) if isinstance(node, dict) else None
                    element = _element_type(field.annotation)
                    if element is not None and isinstance(child, list):
                        next_models.extend(_model_options(element, None))
                    else:
                        next_models.extend(_model_options(field.annotation, child))
        models = next_models
        node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, list):
            continue
    if isinstance(node, dict):
        models = [m for m in models if _tag_matches(m, node)] or models
    keys: list[str] = []
    for model in models:
        keys.extend(_field_key(model, n) for n in model.model_fields)
    return sorted(set(keys))


def _message(error: Any, root: type[BaseModel], loc: Loc, data: Any) -> str:
    kind = error["type"]
    msg = str(error["msg"])
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    if kind == "extra_forbidden":
        key = str(loc[-1])
        options = allowed_keys(root, loc[:-1], data)
        close = get_close_matches(key, options, n=1, cutoff=0.5)
        if close:
            return f"unknown field {key!r}; did you mean {close[0]!r}?"
        return f"unknown field {key!r}; allowed here: {', '.join(options)}"
    if kind in ("missing", "union_tag_not_found"):
        return f"missing required field {str(loc[-1])!r}"
    if kind in ("literal_error", "union_tag_invalid"):
        given = error.get("input")
        if kind == "union_tag_invalid":
            given = error.get("ctx", {}).get("tag")
            expected = error.get("ctx", {}).get("expected_tags", "")
        else:
            expected = error.get("ctx", {}).get("expected", "")
        choices = [c.strip(" '\"") for c in str(expected).replace(" or ", ",").split(",")]
        if isinstance(given, str):
            close = get_close_matches(given, [c for c in choices if c], n=1, cutoff=0.5)
            if close:
                return (
                    f"{given!r} is not a valid choice; did you mean {close[0]!r}? "
                    f"(choices: {', '.join(c for c in choices if c)})"
                )
        return f"{given!r} is not a valid choice; choices: {', '.join(c for c in choices if c)}"
    msg = msg.replace("a valid tuple", "a list").replace("a valid dictionary", "a mapping")
    msg = re.sub(r" or instance of \w+", "", msg)
    msg = msg.replace("Tuple should have", "List should have").replace(" after validation", "")
    if kind == "string_pattern_mismatch":
        return (
            f"{error.get('input')!r} is not allowed here: use letters, digits and _ . - "
            "(starting with a letter or digit)"
        )
    given = error.get("input")
    if not isinstance(given, dict | list | tuple) and kind != "value_error":
        return f"{msg} (got {given!r})"
    return msg


def explain(exc: ValidationError, model: type[BaseModel], data: Any) -> list[tuple[Loc, str]]:
    """Turn a pydantic error into ``(field path, message)`` pairs written for users.

    Union tags are dropped from the paths; a misspelled key or choice gets a suggestion.
    """
    out = []
    for error in exc.errors():
        loc = _strip_tags(tuple(error["loc"]), data)
        if error["type"] in ("union_tag_invalid", "union_tag_not_found"):
            loc = (*loc, str(error.get("ctx", {}).get("discriminator", "kind")).strip("'"))
        out.append((loc, _message(error, model, loc, data)))
    return out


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
    label = f"--set {text}"
    if "=" not in text:
        raise InputError([Problem(label, 0, 0, "", "expected PATH=VALUE, e.g. controller.K_v=300")])
    path, raw = text.split("=", 1)
    try:
        loc = parse_path(path.strip())
        value = parse_scalar(raw) if raw.strip() else None
    except (OverrideError, YamlSourceError, yaml.YAMLError) as exc:
        raise InputError([Problem(label, 0, 0, path.strip(), str(exc))]) from None
    return Override(text, loc, value)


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
                return Problem(f"--set {override.text}", 0, 0, format_path(loc), message)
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
        raise InputError(_sorted(_merge_misspellings(problems))) from None


def validate_document(
    model: type[M], doc: YamlDocument, file: str, context: dict[str, Any] | None = None
) -> M:
    """Validate a parsed YAML document against ``model``, raising :class:`InputError`."""
    return _validate(model, doc.data, _SourceMap(doc, file, ()), context)


def _merge_misspellings(problems: list[Problem]) -> list[Problem]:
    """Drop "missing 'x'" when the same mapping has an unknown key that suggests 'x'."""
    suggested = set()
    for p in problems:
        if "; did you mean " in p.message and p.message.startswith("unknown field"):
            parent = p.path.rsplit(".", 1)[0] if "." in p.path else ""
            name = p.message.split("; did you mean ", 1)[1].strip("'?")
            suggested.add(f"{parent}.{name}" if parent else name)
    return [
        p
        for p in problems
        if not (p.message.startswith("missing required field") and p.path in suggested)
    ]


def _sorted(problems: list[Problem]) -> list[Problem]:
    return sorted(problems, key=lambda p: (p.line, p.column, p.path))


def read_document(path: Path, text: str | None = None) -> YamlDocument:
    """Read and parse a YAML file, raising :class:`InputError` for every reading problem."""
    file = str(path)
    if text is None:
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputError([Problem(file, 1, 1, "", "no such file")]) from None
        except IsADirectoryError:
            raise InputError([Problem(file, 1, 1, "", "is a directory, not a file")]) from None
        except UnicodeDecodeError as exc:
            line = exc.object[: exc.start].count(b"\n") + 1
            column = exc.start - (exc.object.rfind(b"\n", 0, exc.start) + 1) + 1
            message = f"not UTF-8 text: byte {exc.object[exc.start]:#04x} ({exc.reason})"
            raise InputError([Problem(file, line, column, "", message)]) from None
        except OSError as exc:
            raise InputError([Problem(file, 1, 1, "", f"cannot read: {exc.strerror}")]) from None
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
        raise InputError(_sorted(problems))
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
