"""Turn validation errors into messages for users: located, with field paths and hints.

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
from typing import Any

from pydantic import BaseModel, ValidationError

from mgsim.scenario.base import Loc

ECHO_LIMIT = 80
"""The most characters of a user's value echoed in a message (then "... (N characters)")."""
_MESSAGE_LIMIT = 1000
_PATH_LIMIT = 200


def echo(value: Any) -> str:
    """``repr(value)`` for a message, cut to :data:`ECHO_LIMIT` characters with its length.

    A string of 52,428,800 characters is echoed as its first 80 characters (quoted) followed
    by ``... (52,428,800 characters)``.
    """
    if isinstance(value, str) and len(value) > ECHO_LIMIT:
        return f"{value[:ECHO_LIMIT]!r}... ({len(value):,} characters)"
    text = repr(value)
    if len(text) > ECHO_LIMIT:
        return f"{text[:ECHO_LIMIT]}... ({len(text):,} characters)"
    return text


def _clip(text: str, limit: int) -> str:
    """``text`` on one line, its middle cut when longer than ``limit`` (a last safeguard)."""
    text = text.replace("\r", " ").replace("\n", " ")
    if len(text) <= limit:
        return text
    return f"{text[: limit // 2]}... ({len(text):,} characters) ...{text[-limit // 4 :]}"


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input file.

    The message and path are kept to one line of bounded length, whatever they echo.
    """

    file: str
    line: int
    column: int
    path: str
    message: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", _clip(self.path, _PATH_LIMIT))
        object.__setattr__(self, "message", _clip(self.message, _MESSAGE_LIMIT))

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


def _close_match(word: str, options: list[str]) -> str | None:
    """The option closest to ``word``, if close enough (none for a very long ``word``)."""
    if len(word) > 4 * ECHO_LIMIT:  # difflib's cost grows with the word's length
        return None
    close = get_close_matches(word, options, n=1, cutoff=0.5)
    return close[0] if close else None


def _message(error: Any, root: type[BaseModel], loc: Loc, data: Any) -> str:
    kind = error["type"]
    msg = str(error["msg"])
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    if kind == "extra_forbidden":
        key = str(loc[-1])
        options = allowed_keys(root, loc[:-1], data)
        close = _close_match(key, options)
        if close:
            return f"unknown field {echo(key)}; did you mean {close!r}?"
        return f"unknown field {echo(key)}; allowed here: {', '.join(options)}"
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
            close = _close_match(given, [c for c in choices if c])
            if close:
                return (
                    f"{echo(given)} is not a valid choice; did you mean {close!r}? "
                    f"(choices: {', '.join(c for c in choices if c)})"
                )
        return f"{echo(given)} is not a valid choice; choices: {', '.join(c for c in choices if c)}"
    msg = msg.replace("a valid tuple", "a list").replace("a valid dictionary", "a mapping")
    msg = re.sub(r" or instance of \w+", "", msg)
    msg = msg.replace("Tuple should have", "List should have").replace(" after validation", "")
    if kind == "string_pattern_mismatch":
        return (
            f"{echo(error.get('input'))} is not allowed here: use letters, digits and _ . - "
            "(starting with a letter or digit)"
        )
    given = error.get("input")
    if not isinstance(given, dict | list | tuple) and kind != "value_error":
        return f"{msg} (got {echo(given)})"
    return msg


def explain(exc: ValidationError, model: type[BaseModel], data: Any) -> list[tuple[Loc, str]]:
    """Turn a pydantic error into ``(field path, message)`` pairs written for users.

    Union tags are dropped from the paths; a misspelled key or choice gets a suggestion.
    """
    out = []
    for error in exc.errors():
        loc = _strip_tags(tuple(error["loc"]), data)
        if error["type"] in ("union_tag_invalid", "union_tag_not_found"):
            tag = str(error.get("ctx", {}).get("discriminator", "kind")).strip("'")
            loc = (*loc, tag.removesuffix("()"))  # a callable discriminator is named "f()"
        out.append((loc, _message(error, model, loc, data)))
    return out


def merge_misspellings(problems: list[Problem]) -> list[Problem]:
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


def sorted_problems(problems: list[Problem]) -> list[Problem]:
    return sorted(problems, key=lambda p: (p.line, p.column, p.path))
