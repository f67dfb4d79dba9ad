"""Validate any mgsim input file (scenario, sweep definition or controller preset)."""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from mgsim.scenario.configs import ControllerPreset, SweepConfig
from mgsim.scenario.loader import (
    InputError,
    Override,
    Problem,
    explain,
    format_path,
    read_document,
    scenario_from_document,
    validate_document,
)
from mgsim.scenario.overrides import OverrideError, apply_override, parse_values
from mgsim.scenario.scenario import Scenario
from mgsim.scenario.yaml_source import YamlDocument

CONFIG_KINDS = ("sweep", "controller_preset")


def scenario_summary(sc: Scenario) -> str:
    """One line describing a scenario: DGs, lines, events, horizon, controller."""
    return (
        f"scenario {sc.name!r}: {len(sc.dgs)} DGs, {len(sc.buses)} buses, {len(sc.lines)} lines, "
        f"{len(sc.events)} events, horizon {sc.simulation.horizon:g} s, "
        f"T_s {sc.simulation.T_s:g} s, controller {sc.controller.kind}"
    )


def validate_file(path: str | Path) -> str:
    """Validate one input file and return its one-line summary.

    The kind of file is told by its top-level ``kind`` key: ``sweep`` or ``controller_preset``
    for the files under ``configs/``; a scenario has no ``kind``.

    Raises
    ------
    InputError
        With every problem found, each located in the file.
    """
    path = Path(path)
    doc = read_document(path)
    kind = doc.data.get("kind")
    if kind is None:
        return scenario_summary(scenario_from_document(doc, str(path)))
    if kind == "sweep":
        return _validate_sweep(path, doc)
    if kind == "controller_preset":
        preset = validate_document(ControllerPreset, doc, str(path))
        return f"controller preset {preset.name!r}: {preset.controller.kind}"
    pos = doc.locate(("kind",))
    raise InputError(
        [
            Problem(
                str(path),
                pos.line,
                pos.column,
                "kind",
                f"unknown file kind {kind!r}; a scenario has no 'kind' key, and files under "
                f"configs/ use one of: {', '.join(CONFIG_KINDS)}",
            )
        ]
    )


def _validate_sweep(path: Path, doc: YamlDocument) -> str:
    sweep = validate_document(SweepConfig, doc, str(path))
    file = str(path)
    scenario_path = (path.parent / sweep.scenario).resolve()
    problems: list[Problem] = []

    def problem(loc: tuple[str | int, ...], message: str) -> None:
        pos = doc.locate(loc)
        problems.append(Problem(file, pos.line, pos.column, ".".join(map(str, loc)), message))

    try:
        base_doc = read_document(scenario_path)
        scenario_from_document(base_doc, str(scenario_path))
    except InputError as exc:
        problem(("scenario",), f"the scenario does not validate: {exc.problems[0]}")
        raise InputError(problems) from None

    sizes: list[int] = []
    axes: list[tuple[tuple[str | int, ...], str, str]] = []
    if sweep.aij is not None:
        axes.append((("aij",), "controller.a_ij", sweep.aij))
    axes.extend((("params", key), key, text) for key, text in sweep.params.items())
    if not axes:
        problem(("kind",), "a sweep needs 'aij' or at least one entry in 'params'")
    for loc, field, text in axes:
        try:
            values = parse_values(text)
            for value in (values[0], values[-1]):
                data = apply_override(base_doc.data, field, value)
                Scenario.model_validate(data)
        except OverrideError as exc:
            problem(loc, str(exc))
            continue
        except ValidationError as exc:
            where, message = explain(exc, Scenario, data)[0]
            problem(
                loc,
                f"setting {field} = {value:g} gives an invalid scenario: "
                f"{format_path(where)}: {message}",
            )
            continue
        sizes.append(len(values))
    if problems:
        raise InputError(problems)
    points = 1
    for size in sizes:
        points *= size
    return f"sweep {sweep.name!r}: {points} points over {len(axes)} parameters of {sweep.scenario}"


def preset_override(path: str | Path) -> Override:
    """Read a controller preset (``kind: controller_preset``) as an override of ``controller``.

    Raises
    ------
    InputError
        If the file is not a valid controller preset (located in that file).
    """
    path = Path(path)
    doc = read_document(path)
    if doc.data.get("kind") != "controller_preset":
        pos = doc.locate(("kind",))
        raise InputError(
            [
                Problem(
                    str(path),
                    pos.line,
                    pos.column,
                    "kind",
                    "a controller preset needs 'kind: controller_preset' "
                    "(see configs/controllers/)",
                )
            ]
        )
    validate_document(ControllerPreset, doc, str(path))
    return Override(f"controller from {path}", ("controller",), doc.data["controller"])
