"""``mgsim eig``: modes of the closed loop at an operating point, and their loci over sweeps."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from mgsim.bundled import resolve_scenario
from mgsim.commands.common import bad_option, report_input_error, time_option
from mgsim.commands.outputs import check_output_folder, warn_overwrite

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario

Value = float | str
"""One sweep value: a number, or the text of a categorical value (``minus``)."""


def _text(value: Value) -> str:
    return value if isinstance(value, str) else f"{value:g}"


def _points(
    scenario: Path, aij: str | None, params: tuple[str, ...], sets: tuple[str, ...]
) -> tuple[list[str], list[tuple[tuple[Value, ...], Scenario]]]:
    """Axis names and ``(values, scenario)`` per point; one point without axes.

    A sweep is planned exactly as ``mgsim sweep`` plans it (:func:`mgsim.sweep.plan.make_plan`):
    ``--aij`` sets ``controller.a_ij`` and every link's own ``a_ij``, and every point is
    validated first, its problems reported against the option that caused them.
    """
    from mgsim.scenario.loader import InputError, load_scenario, parse_override
    from mgsim.sweep.plan import make_plan

    try:
        if aij is None and not params:
            sc = load_scenario(scenario, overrides=tuple(parse_override(s) for s in sets))
            return [], [((), sc)]
        plan = make_plan(scenario, aij, params, sets)
    except InputError as exc:
        report_input_error(exc)
    points: list[tuple[tuple[Value, ...], Scenario]] = [
        (tuple(p), sc) for p, sc in zip(plan.points, plan.scenarios, strict=True)
    ]
    return [a.name for a in plan.axes], points


SWITCHING_NOTE = (
    "(the averaged model's modes: the switch-level loop has no linear map; `mgsim compare` "
    "runs it beside the averaged one, docs/switching.md)"
)
"""What ``mgsim eig`` says of a switch-level scenario."""


def _averaged(sc: Scenario) -> Scenario:
    """The scenario on the averaged model (a switch-level loop has no linear map)."""
    if sc.simulation.model == "averaged":
        return sc
    sim = sc.simulation.model_copy(update={"model": "averaged"})
    return sc.model_copy(update={"simulation": sim})


def _hold_text(sc: Scenario) -> str:
    """``simulation.hold`` for the header of the modes; empty for the default hold."""
    sim = sc.simulation
    if sim.hold == "rotating_frame":
        return ""
    comp = "" if sim.hold_compensation == "none" else f", {sim.hold_compensation} angle advance"
    return f", inverter voltage held in the stationary frame{comp}"


def eig(
    scenario: Annotated[Path, typer.Argument(help="Scenario file (YAML).")],
    at_text: Annotated[
        str,
        typer.Option(
            "--at",
            metavar="TIME",
            help="Operating point: the loads and references in effect at this time (seconds, "
            "or with a unit: '500 ms').",
        ),
    ] = "0",
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a scenario field, PATH=VALUE (repeatable)."),
    ] = None,
    aij: Annotated[
        str | None,
        typer.Option("--aij", help="Sweep the consensus weight: 'start:stop:step' or 'a,b,c'."),
    ] = None,
    param: Annotated[
        list[str] | None,
        typer.Option("--param", help="Sweep a field, PATH=VALUES (repeatable; cartesian product)."),
    ] = None,
    modes: Annotated[
        int, typer.Option("--modes", help="Modes to list, slowest first (0: all).")
    ] = 12,
    out: Annotated[
        Path | None,
        typer.Option(
            "-o",
            "--out",
            help="Folder for the loci figure of a sweep (--aij / --param), "
            "OUT/<name>_eig.png (PNG); default results. Without a sweep nothing is written.",
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite an existing loci figure silently.")
    ] = False,
) -> None:
    """Eigenvalues of the closed loop (plant + loads + primary control) at an operating point.

    Prints each mode's |lambda| (sampled map), continuous equivalent s = ln(lambda)/T_s (real
    part, frequency, damping ratio) and the states that participate most, then a stability
    verdict. With --aij or --param, one line per sweep point and a loci figure,
    OUT/<name>_eig.png (OUT is checked before any spectrum is computed). Large networks (the
    sparse engine, simulation.engine): the slowest modes only, from ARPACK in shift-invert
    form about lambda = 1, the map never formed (their largest eigenvector entries stand for
    the participating states). Bad input: exit code 2.
    """
    from mgsim.analysis.eigen import format_rows, mode_table, spectrum
    from mgsim.api import build_model
    from mgsim.text import tidy

    at = time_option("--at", at_text, zero=True)
    if modes < 0:
        bad_option("--modes", "must be >= 0")
    scenario = resolve_scenario(scenario)
    names, points = _points(scenario, aij, tuple(param or ()), tuple(set_ or ()))
    for _, sc in points:
        if at > sc.simulation.horizon:
            bad_option(
                "--at", f"{at:g} s is past the scenario's horizon ({sc.simulation.horizon:g} s)"
            )
    name = points[0][1].name
    if out is not None and not names:
        typer.echo(
            f"-o {out}: not used: mgsim eig writes a file only for a sweep (--aij or --param), "
            "its loci figure; without one it prints the modes and writes nothing",
            err=True,
        )
    out = tidy(out or Path("results"))  # a/../b/ is b in messages
    target = out / f"{name}_eig.png"
    if names:
        check_output_folder("-o", out)
        warn_overwrite([target], force)
    spectra = []
    switching = points[0][1].simulation.model == "switching"
    for values, sc in points:
        try:
            model = build_model(_averaged(sc))
            if model.plant.sparse:  # large networks: this can take a minute
                typer.echo(
                    f"{scenario}: finding the slowest of {model.size} modes (ARPACK in "
                    "shift-invert form; about 20-30 s per 1,000 states)",
                    err=True,
                )
            spec = spectrum(model, at)
        except ValueError as exc:
            bad_option(str(scenario), str(exc))
        except ArithmeticError as exc:  # ARPACK on a large network found no mode
            typer.echo(f"{scenario}: no modes found: {exc}", err=True)
            raise typer.Exit(1) from None
        spectra.append((values, spec))
        if not names:
            typer.echo(
                f"{scenario}: closed-loop modes at t = {at:g} s ({spec.control} control"
                f"{_hold_text(sc)})"
            )
            if switching:
                typer.echo(SWITCHING_NOTE)
            typer.echo(format_rows(mode_table(spec, modes or None)))
            typer.echo(spec.verdict())
    if not names:
        return
    rows = [[*names, "max |lambda|", "slowest Re s [1/s]", "verdict"]]
    for values, spec in spectra:
        rows.append(
            [
                *(_text(v) for v in values),
                f"{spec.radius:.8f}",
                f"{spec.slowest:.5g}",
                "stable" if spec.stable else "UNSTABLE",
            ]
        )
    typer.echo(format_rows(rows))
    from mgsim.analysis import figures as fg

    numeric = len(names) == 1 and not any(isinstance(v[0], str) for v, _ in spectra)
    label = names[0] if numeric else f"sweep point # ({', '.join(names)})"
    pairs = [(float(v[0]) if numeric else float(k), s) for k, (v, s) in enumerate(spectra)]
    fg.save(fg.loci(pairs, label, f"{name}: eigenvalue loci"), target)
    typer.echo(f"loci figure: {target}")


COMMANDS = [eig]
