"""Read YAML while keeping the line and column of every node, for error messages.

Hostile input is refused with a located problem rather than a hang or a traceback:
collections nested deeper than :data:`MAX_DEPTH` levels, documents of more than
:data:`MAX_VALUES` values with every alias (``*name``) counted as the values it repeats (so
aliases of small values, e.g. one filter shared by several DGs, still work, and a "billion
laughs" document is refused at the alias that crosses the cap, without expanding it), and
aliases that refer to the value they sit in. Tags that are not plain YAML
(``!!python/object:...``) are named, at their own line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import yaml
from yaml.events import AliasEvent, CollectionStartEvent
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from mgsim.scenario.errors import echo

MAX_DEPTH = 100
"""The deepest nesting of lists and mappings read (scenarios need fewer than 10 levels)."""
MAX_VALUES = 50_000
"""The most values (scalars, lists, mappings; aliases expanded) one document may hold.

Scenarios hold a few hundred, the 100-DG grid of ``benchmarks/`` 4,220; PyYAML reads some
25,000 to 50,000 values a second, so a file over the cap is refused within about 2 s."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats such as ``1e-4`` (no dot) as numbers.

    It also bounds the nesting depth and what aliases repeat (see the module docstring).
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._open_anchors: list[str] = []
        self._values = 0
        self._sizes: dict[int, int] = {}

    def compose_node(self, parent: Node | None, index: Any) -> Any:
        """Compose one node, refusing deep nesting and expensive or recursive aliases.

        Returns the node (typed ``Any``: the PyYAML stubs have typed it ``Node | None`` and,
        from types-PyYAML 6.0.12.20261223, ``Node``; this override fits both)."""
        event = self.peek_event()  # type: ignore[no-untyped-call]
        if isinstance(event, AliasEvent):
            self._check_alias(event.anchor or "", event.start_mark)
            return super().compose_node(parent, index)
        self._count(1, f"the document holds more than {MAX_VALUES:,} values", event.start_mark)
        if not isinstance(event, CollectionStartEvent):
            return super().compose_node(parent, index)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            message = f"YAML error: lists and mappings nested deeper than {MAX_DEPTH} levels"
            raise YamlSourceError([SourceProblem(_mark_pos(event.start_mark), message)])
        self._open_anchors.append(event.anchor or "")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1
            self._open_anchors.pop()

    def _check_alias(self, anchor: str, mark: Any) -> None:
        if anchor in self._open_anchors:
            message = f"YAML error: the alias *{anchor} refers to a value that contains it"
            raise YamlSourceError([SourceProblem(_mark_pos(mark), message)])
        node = self.anchors.get(anchor)
        if node is None:
            return  # PyYAML reports the undefined alias
        self._count(
            _size(node, self._sizes),
            f"with the alias *{anchor} the document would hold more than {MAX_VALUES:,} "
            "values (an alias counts as all the values it repeats); write them out instead",
            mark,
        )

    def _count(self, values: int, message: str, mark: Any) -> None:
        self._values += values
        if self._values > MAX_VALUES:
            raise YamlSourceError([SourceProblem(_mark_pos(mark), f"YAML error: {message}")])


def _children(node: Node) -> list[Node]:
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, SequenceNode):
        return list(node.value)
    return []


def _size(node: Node, sizes: dict[int, int]) -> int:
    """How many values ``node`` stands for, aliases expanded (memoized in ``sizes`` by id)."""
    stack: list[tuple[Node, bool]] = [(node, False)]
    while stack:
        item, children_done = stack.pop()
        if id(item) in sizes:
            continue
        children = _children(item)
        if children_done:
            sizes[id(item)] = 1 + sum(sizes[id(c)] for c in children)
        else:
            stack.append((item, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(node)]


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


def _mark_pos(mark: Any) -> Position:
    return Position(mark.line + 1, mark.column + 1) if mark is not None else Position(1, 1)


def _pos(node: Node, end: bool = False) -> Position:
    return _mark_pos(node.end_mark if end else node.start_mark)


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
    for node in _nodes(root):
        if node.tag not in type(loader).yaml_constructors:
            message = (
                f"YAML error: the tag {_tag_name(node.tag)} is not allowed; scenarios hold "
                "plain values, lists and mappings (tags that build objects are refused)"
            )
            raise YamlSourceError([SourceProblem(_pos(node), message)])
        if isinstance(node, ScalarNode):
            try:
                loader.construct_object(node, deep=True)
            except Exception as exc:
                reason = exc.problem if isinstance(exc, yaml.MarkedYAMLError) else str(exc)
                message = (
                    f"YAML error: cannot read {echo(node.value)} as {node.tag.rsplit(':', 1)[-1]}"
                    f" ({' '.join(str(reason).split())[:200]})"
                )
                raise YamlSourceError([SourceProblem(_pos(node), message)]) from None
    message = "YAML error: the document could not be read"
    raise YamlSourceError([SourceProblem(_pos(root), message)])


def _tag_name(tag: str) -> str:
    """``tag:yaml.org,2002:python/object:x`` written as in the file: ``!!python/object:x``."""
    prefix = "tag:yaml.org,2002:"
    return echo("!!" + tag[len(prefix) :] if tag.startswith(prefix) else tag).strip("'\"")


def _nodes(root: Node) -> list[Node]:
    """Every node under ``root`` once, in document order (a node shared by aliases once)."""
    seen: set[int] = set()
    out: list[Node] = []
    stack: list[Node] = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        out.append(node)
        stack.extend(reversed(_children(node)))
    return out


def _duplicate_keys(root: Node) -> list[SourceProblem]:
    problems: list[SourceProblem] = []
    stack: list[tuple[Node, tuple[str | int, ...]]] = [(root, ())]
    visited: set[int] = set()  # a node shared by aliases is checked once
    while stack:
        node, path = stack.pop()
        if id(node) in visited:
            continue
        visited.add(id(node))
        if isinstance(node, MappingNode):
            seen: set[str] = set()
            for k, v in node.value:
                key = k.value if isinstance(k, ScalarNode) else None
                if key is not None:
                    if key in seen:
                        problems.append(
                            SourceProblem(
                                _pos(k),
                                f"duplicate key {echo(key)}: each key may appear once in a mapping",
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
