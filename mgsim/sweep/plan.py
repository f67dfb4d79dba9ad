"""A sweep's plan: its axes, the cartesian grid of points, and every point validated.

The plan comes from a scenario plus ``--aij`` / ``--param`` options, or from a sweep file
(``kind: sweep``, :class:`mgsim.scenario.configs.SweepConfig`) plus the same options. Every
point is validated as a scenario before anything runs; problems are reported against the
option or the sweep-file entry that caused them.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

from mgsim.model.loads import sample_index
from mgsim.scenario.configs import SweepConfig
from mgsim.scenario.loader import (
    InputError,
    Override,
    Problem,
    parse_override,
    read_document,
    scenario_from_document,
    validate_document,
)
from mgsim.scenario.overrides import OverrideError, parse_path, parse_values
from mgsim.scenario.scenario import Scenario
from mgsim.scenario.yaml_source import YamlDocument

MAX_PROBLEMS = 20
"""Problems printed at most (the rest are counted)."""
SERIES_POINTS = 250
"""Default: store about this many samples of each point's time series."""


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its label, the fields it sets, its values, where it was given."""

    name: str
    paths: tuple[str, ...]
    values: tuple[float, ...]
    source: Problem
    """Where the axis was given (``file``, ``line``, ``column``, ``path``), for messages."""


@dataclass(frozen=True)
class SweepPlan:
    """Everything a sweep runs: the validated scenario of every point, in grid order."""

    name: str
    scenario_file: str
    scenario_text: str
    definition: str
    axes: tuple[Axis, ...]
    points: tuple[tuple[float, ...], ...]
    scenarios: tuple[Scenario, ...]
    series_stride: int | None
    """Series stride [control samples]; None when the points do not share one time grid."""

    @property
    def fingerprint(self) -> str:
        """Hash of what determines the results (for ``--resume``)."""
        blob = json.dumps(
            [self.scenario_text, self.definition, self.series_stride]
            + [[a.name, list(a.paths), list(a.values)] for a in self.axes]
        )
        return hashlib.sha256(blob.encode()).hexdigest()


def _option(flag: str, text: str, message: str, path: str = "") -> Problem:
    return Problem(f"{flag} {text}", 0, 0, path, message)


def _number(value: float) -> float | int:
    return int(value) if value.is_integer() and abs(value) < 2**53 else value


def _aij_paths(base: Scenario, source: Problem) -> tuple[str, ...]:
    if base.controller.kind != "consensus_fbl":
        raise InputError(
            [
                Problem(
                    source.file,
                    source.line,
                    source.column,
                    source.path,
                    f"the scenario's controller is {base.controller.kind!r}: a_ij is a weight of "
                    "the consensus_fbl controller only",
                )
            ]
        )
    edges = base.communication.edges or ()
    return ("controller.a_ij", *(f"communication.edges[{i}].a_ij" for i in range(len(edges))))


def _axis_values(text: str, source: Problem) -> tuple[float, ...]:
    try:
        return tuple(parse_values(text))
    except OverrideError as exc:
        raise InputError(
            [Problem(source.file, source.line, source.column, source.path, str(exc))]
        ) from None


def _located(doc: YamlDocument, file: str, loc: tuple[str | int, ...]) -> Problem:
    pos = doc.locate(loc)
    return Problem(file, pos.line, pos.column, ".".join(map(str, loc)), "")


def _series_stride(scenarios: tuple[Scenario, ...], stride: int | None) -> int | None:
    grids = {
        (s.simulation.T_s, sample_index(s.simulation.horizon, s.simulation.T_s)) for s in scenarios
    }
    strides = {s.simulation.output_stride for s in scenarios}
    if stride is not None:
        bad = [o for o in strides if stride % o]
        if bad:
            raise InputError(
                [
                    _option(
                        "--stride",
                        str(stride),
                        f"must be a multiple of the scenario's simulation.output_stride ({bad[0]})",
                    )
                ]
            )
    if len(grids) > 1 or len(strides) > 1:
        return None
    out = strides.pop()
    if stride is not None:
        return stride
    n_stored = math.ceil(grids.pop()[1] / out)
    return out * max(1, math.ceil(n_stored / SERIES_POINTS))


def make_plan(
    target: Path,
    aij: str | None = None,
    params: tuple[str, ...] = (),
    sets: tuple[str, ...] = (),
    stride: int | None = None,
) -> SweepPlan:
    """Read a scenario or sweep file, build the grid and validate every point.

    Parameters
    ----------
    target
        A scenario file, or a sweep file (``kind: sweep``).
    aij
        ``--aij`` values (``start:stop:step`` or ``a,b,c``); replaces the sweep file's.
    params
        ``--param PATH=VALUES`` options; added after the sweep file's parameters.
    sets
        ``--set PATH=VALUE`` fixed overrides applied to every point.
    stride
        Series stride [control samples]; default: about 250 samples per point.

    Raises
    ------
    InputError
        One located problem per mistake, before anything runs.
    """
    doc = read_document(target)
    axes_in: list[tuple[str, str, Problem]] = []  # (name or path, values, source)
    name, definition = "", ""
    scenario_path = target
    if doc.data.get("kind") == "sweep":
        cfg = validate_document(SweepConfig, doc, str(target))
        scenario_path = target.parent / cfg.scenario
        name, definition = cfg.name, target.read_text(encoding="utf-8")
        if cfg.aij is not None and aij is None:
            axes_in.append(("aij", cfg.aij, _located(doc, str(target), ("aij",))))
        axes_in.extend(
            (key, text, _located(doc, str(target), ("params", key)))
            for key, text in cfg.params.items()
        )
        if stride is None:
            stride = cfg.stride
    if aij is not None:
        axes_in.insert(0, ("aij", aij, _option("--aij", aij, "")))
    for text in params:
        path, sep, given = text.partition("=")
        if not sep or not given.strip():
            raise InputError(
                [_option("--param", text, "expected PATH=VALUES, e.g. controller.K_v=100,250")]
            )
        axes_in.append((path.strip(), given, _option("--param", text, "", path.strip())))
    if not axes_in:
        raise InputError(
            [Problem(str(target), 0, 0, "", "nothing to sweep: give --aij or --param")]
        )
    fixed = tuple(parse_override(s) for s in sets)
    try:
        scenario_text = scenario_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        scenario_text = ""
    base_doc = read_document(scenario_path)
    base = scenario_from_document(base_doc, str(scenario_path), fixed)
    axes = []
    for label, text, source in axes_in:
        values = _axis_values(text, source)
        if label == "aij":
            axes.append(Axis("a_ij", _aij_paths(base, source), values, source))
            continue
        try:
            parse_path(label)
        except OverrideError as exc:
            raise InputError(
                [Problem(source.file, source.line, source.column, label, str(exc))]
            ) from None
        axes.append(Axis(label, (label,), values, source))
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        dup = next(a for a in reversed(axes) if names.count(a.name) > 1).source
        raise InputError([Problem(dup.file, dup.line, dup.column, dup.path, "swept twice")])
    points = tuple(itertools.product(*(a.values for a in axes)))
    scenarios = _validate_points(base_doc, str(scenario_path), fixed, tuple(axes), points)
    if not definition:
        opts = [f"--aij {aij}"] if aij is not None else []
        opts += [f"--param {p}" for p in params] + [f"--set {s}" for s in sets]
        definition = f"mgsim sweep {target} " + " ".join(opts)
    return SweepPlan(
        name=name or f"{base.name}_sweep",
        scenario_file=str(scenario_path),
        scenario_text=scenario_text,
        definition=definition + "".join(f"\n# --set {s}" for s in sets if name),
        axes=tuple(axes),
        points=points,
        scenarios=scenarios,
        series_stride=_series_stride(scenarios, stride),
    )


def point_label(axes: tuple[Axis, ...], point: tuple[float, ...]) -> str:
    """``a_ij=0.3, controller.K_v=250``."""
    return ", ".join(f"{a.name}={v:g}" for a, v in zip(axes, point, strict=True))


def _validate_points(
    doc: YamlDocument,
    file: str,
    fixed: tuple[Override, ...],
    axes: tuple[Axis, ...],
    points: tuple[tuple[float, ...], ...],
) -> tuple[Scenario, ...]:
    problems: dict[str, Problem] = {}
    out = []
    for point in points:
        overrides = list(fixed)
        owner: dict[str, tuple[Axis, float]] = {}
        for axis, value in zip(axes, point, strict=True):
            for path in axis.paths:
                ov = Override(f"{path}={value:g}", parse_path(path), _number(value))
                overrides.append(ov)
                owner[f"--set {ov.text}"] = (axis, value)
        try:
            out.append(scenario_from_document(doc, file, tuple(overrides)))
        except InputError as exc:
            for p in exc.problems:
                if p.file in owner:
                    axis, value = owner[p.file]
                    s = axis.source
                    p = Problem(
                        s.file,
                        s.line,
                        s.column,
                        s.path or p.path,
                        f"{axis.name} = {value:g}: "
                        + ("" if p.path in axis.paths else f"{p.path}: ")
                        + p.message,
                    )
                else:
                    p = Problem(
                        p.file,
                        p.line,
                        p.column,
                        p.path,
                        f"{p.message} (at sweep point {point_label(axes, point)})",
                    )
                problems.setdefault(str(p), p)
    if problems:
        listed = list(problems.values())
        if len(listed) > MAX_PROBLEMS:
            more = len(listed) - MAX_PROBLEMS
            listed = [
                *listed[:MAX_PROBLEMS],
                Problem("sweep", 0, 0, "", f"... and {more} more problems"),
            ]
        raise InputError(listed)
    return tuple(out)
