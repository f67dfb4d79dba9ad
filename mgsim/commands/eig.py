"""``mgsim eig``: modes of the closed loop at an operating point, and their loci over sweeps."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Annotated

import typer

from mgsim.commands.common import bad_option, report_input_error
from mgsim.scenario.loader import InputError


def _sweep_axes(aij: str | None, params: list[str]) -> list[tuple[str, list[float]]]:
    from mgsim.scenario.overrides import OverrideError, parse_values

    axes: list[tuple[str, list[float]]] = []
    try:
        if aij is not None:
            axes.append(("controller.a_ij", parse_values(aij)))
        for text in params:
            if "=" not in text:
                bad_option(
                    "--param", f"expected PATH=VALUES, e.g. controller.K_i=10:50:10, got {text!r}"
                )
            path, values = text.split("=", 1)
            axes.append((path.strip(), parse_values(values)))
    except OverrideError as exc:
        bad_option("--aij/--param", str(exc))
    return axes


def eig(
    scenario: Annotated[Path, typer.Argument(help="Scenario file (YAML).")],
    at: Annotated[
        float,
        typer.Option(
            "--at", help="Operating point: the loads and references in effect at this time [s]."
        ),
    ] = 0.0,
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
            "-o", "--out", help="Loci figure (PNG) of a sweep; default results/<name>_eig.png."
        ),
    ] = None,
) -> None:
    """Eigenvalues of the closed loop (plant + loads + primary control) at an operating point.

    Prints each mode's |lambda| (sampled map), continuous equivalent s = ln(lambda)/T_s (real
    part, frequency, damping ratio) and the states that participate most, then a stability
    verdict. With --aij or --param, one line per sweep point and a loci figure. Bad input:
    exit code 2.
    """
    from mgsim.analysis.eigen import format_rows, mode_table, spectrum
    from mgsim.api import build_model
    from mgsim.scenario.loader import load_scenario, parse_override

    if not at >= 0:
        bad_option("--at", f"must be a time >= 0 s, got {at:g}")
    if modes < 0:
        bad_option("--modes", "must be >= 0")
    axes = _sweep_axes(aij, list(param or ()))
    base = tuple(set_ or ())
    points = list(itertools.product(*(v for _, v in axes))) if axes else [()]
    spectra = []
    for values in points:
        sets = base + tuple(f"{p}={v}" for (p, _), v in zip(axes, values, strict=True))
        try:
            sc = load_scenario(scenario, overrides=tuple(parse_override(s) for s in sets))
        except InputError as exc:
            report_input_error(exc)
        try:
            spec = spectrum(build_model(sc), at)
        except ValueError as exc:
            bad_option(str(scenario), str(exc))
        spectra.append((values, spec))
        if not axes:
            typer.echo(f"{scenario}: closed-loop modes at t = {at:g} s ({spec.control} control)")
            typer.echo(format_rows(mode_table(spec, modes or None)))
            typer.echo(spec.verdict())
    if not axes:
        return
    names = [p for p, _ in axes]
    rows = [[*names, "max |lambda|", "slowest Re s [1/s]", "verdict"]]
    for values, spec in spectra:
        rows.append(
            [
                *(f"{v:g}" for v in values),
                f"{spec.radius:.8f}",
                f"{spec.slowest:.5g}",
                "stable" if spec.stable else "UNSTABLE",
            ]
        )
    typer.echo(format_rows(rows))
    from mgsim.analysis import figures as fg

    label = names[0] if len(names) == 1 else f"sweep point ({', '.join(names)})"
    pairs = [(float(v[0]) if len(names) == 1 else float(k), s) for k, (v, s) in enumerate(spectra)]
    target = out or Path("results") / f"{sc.name}_eig.png"
    fg.save(fg.loci(pairs, label, f"{sc.name}: eigenvalue loci"), target)
    typer.echo(f"loci figure: {target}")


COMMANDS = [eig]
