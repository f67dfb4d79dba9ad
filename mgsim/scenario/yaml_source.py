"""Read YAML while keeping the line and column of every node, for error messages."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``1e-4`` (no dot) as numbers."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
    ),
    list("-+0123456789."),
)
# The resolver above also matches integers; restore the int resolver's precedence.
_Loader.yaml_implicit_resolvers = {
    key: sorted(value, key=lambda tag_re: tag_re[0] != "tag:yaml.org,2002:int")
    for key, value in _Loader.yaml_implicit_resolvers.items()
}


@dataclass(frozen=True)
class Position:
    """A place in a YAML file, 1-based."""

    line: int
    column: int


@dataclass(frozen=True)
class SourceProblem:
    """A problem found while reading the file itself (syntax, duplicate keys, shape)."""

    position: Position
    message: str
    path: tuple[str | int, ...] = ()


class YamlSourceError(Exception):
    """The file could not be read as a YAML mapping; carries every problem found."""

    def __init__(self, problems: list[SourceProblem]) -> None:
        super().__init__("; ".join(p.message for p in problems))
        self.problems = problems


def _pos(node: Node, end: bool = False) -> Position:
    mark = node.end_mark if end else node.start_mark
    return Position(mark.line + 1, mark.column + 1)


class YamlDocument:
    """A parsed YAML mapping together with its node tree, for locating field paths."""

    def __init__(self, text: str) -> None:
        try:
            loader = _Loader(text)  # the reader checks every character here
        except yaml.reader.ReaderError as exc:
            raise _reader_problem(exc, text) from None
        try:
            root = self._compose(loader, text)
            if root is None:
                raise YamlSourceError(
                    [SourceProblem(Position(1, 1), "the file is empty; expected a mapping")]
                )
            problems = _duplicate_keys(root)
            if problems:
                raise YamlSourceError(problems)
            if not isinstance(root, MappingNode):
                kind = "a list" if isinstance(root, SequenceNode) else "a single value"
                message = f"the document is {kind}; expected a mapping of fields (key: value)"
                raise YamlSourceError([SourceProblem(_pos(root), message)])
            data = _construct(loader, root)
        finally:
            loader.dispose()
        self.root: MappingNode = root
        self.data: dict[str, Any] = data

    @staticmethod
    def _compose(loader: _Loader, text: str) -> Node | None:
        try:
            return loader.get_single_node()
        except yaml.reader.ReaderError as exc:
            raise _reader_problem(exc, text) from None
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            where = Position(mark.line + 1, mark.column + 1) if mark else Position(1, 1)
            what = "; ".join(s for s in (exc.context, exc.problem) if s)
            started = exc.context_mark
            if started is not None and mark is not None and started.line != mark.line:
                what += f" (the construct started at line {started.line + 1})"
            raise YamlSourceError([SourceProblem(where, f"YAML syntax error: {what}")]) from None
        except yaml.YAMLError as exc:
            message = f"YAML error: {' '.join(str(exc).split())}"
            raise YamlSourceError([SourceProblem(Position(1, 1), message)]) from None

    def locate(self, loc: tuple[str | int, ...], key: bool = False) -> Position:
        """Return the position of the node at ``loc``, or of its deepest existing ancestor.

        With ``key=True`` and a mapping entry at the end of ``loc``, the position of the key
        rather than of its value.
        """
        node: Node = self.root
        for i, part in enumerate(loc):
            last = i == len(loc) - 1
            if isinstance(node, MappingNode):
                for k, v in node.value:
                    if isinstance(k, ScalarNode) and k.value == str(part):
                        if last and key:
                            return _pos(k)
                        node = v
                        break
                else:
                    continue  # e.g. a union tag in the path: stay on this node
            elif isinstance(node, SequenceNode) and isinstance(part, int):
                if 0 <= part < len(node.value):
                    node = node.value[part]
                else:
                    return _pos(node)
            else:
                break
        return _pos(node)


def _reader_problem(exc: yaml.reader.ReaderError, text: str) -> YamlSourceError:
    line = text[: exc.position].count("\n") + 1
    column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
    message = f"YAML error: unacceptable character {exc.character!r} in YAML text"
    return YamlSourceError([SourceProblem(Position(line, column), message)])


def _construct(loader: _Loader, root: MappingNode) -> dict[str, Any]:
    """Build Python data from the node tree; a value that cannot be built is located."""
    try:
        data: dict[str, Any] = loader.construct_document(root)
        return data
    except Exception:  # PyYAML raises many types here, e.g. for "!!int abc"
        pass
    stack: list[Node] = [root]
    while stack:
        node = stack.pop()
        if isinstance(node, ScalarNode):
            try:
                loader.construct_object(node, deep=True)
            except Exception as exc:
                reason = exc.problem if isinstance(exc, yaml.MarkedYAMLError) else str(exc)
                message = (
                    f"YAML error: cannot read {node.value!r} as {node.tag.rsplit(':', 1)[-1]}"
                    f" ({' '.join(str(reason).split())})"
                )
                raise YamlSourceError([SourceProblem(_pos(node), message)]) from None
        elif isinstance(node, MappingNode):
            stack.extend(v for pair in reversed(node.value) for v in reversed(pair))
        elif isinstance(node, SequenceNode):
            stack.extend(reversed(node.value))
        else:  # pragma: no cover - PyYAML has only these three node kinds
            break
    message = "YAML error: the document could not be read"
    raise YamlSourceError([SourceProblem(_pos(root), message)])


def _duplicate_keys(root: Node) -> list[SourceProblem]:
    problems: list[SourceProblem] = []
    stack: list[tuple[Node, tuple[str | int, ...]]] = [(root, ())]
    while stack:
        node, path = stack.pop()
        if isinstance(node, MappingNode):
            seen: set[str] = set()
            for k, v in node.value:
                key = k.value if isinstance(k, ScalarNode) else None
                if key is not None:
                    if key in seen:
                        problems.append(
                            SourceProblem(
                                _pos(k),
                                f"duplicate key {key!r}: each key may appear once in a mapping",
                                (*path, key),
                            )
                        )
                    seen.add(key)
                stack.append((v, (*path, key) if key is not None else path))
        elif isinstance(node, SequenceNode):
            stack.extend((item, (*path, i)) for i, item in enumerate(node.value))
    return sorted(problems, key=lambda p: (p.position.line, p.position.column))


def parse_scalar(text: str) -> Any:
    """Read one YAML value (as written after ``key:``), with the same number rules as files."""
    return yaml.load(text, Loader=_Loader)  # _Loader derives from SafeLoader
