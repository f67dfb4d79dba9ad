"""The ``mgsim`` command line: parse arguments, call the library, print. No math here."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mgsim import __version__
from mgsim.commands import discover
from mgsim.commands.common import EXIT_BAD_INPUT, EXIT_FAILED
from mgsim.scenario.docs import json_schema, markdown_reference
from mgsim.scenario.files import validate_file
from mgsim.scenario.loader import InputError

app = typer.Typer(
    name="mgsim",
    help="Simulate inverter-interfaced AC microgrids and their controllers from YAML scenarios.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"mgsim {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """Simulate inverter-interfaced AC microgrids and their controllers from YAML scenarios."""


@app.command()
def validate(
    files: Annotated[
        list[Path],
        typer.Argument(help="Scenario files, or sweep/preset files under configs/."),
    ],
) -> None:
    """Check input files against the scenario format.

    Prints a one-line summary per valid file. For an invalid file, prints one line per problem
    as FILE:LINE:COL: field.path: message and exits with code 2.
    """
    failed = False
    for path in files:
        try:
            summary = validate_file(path)
        except InputError as exc:
            failed = True
            for problem in exc.problems:
                typer.echo(str(problem), err=True)
            continue
        typer.echo(f"{path}: ok: {summary}")
    if failed:
        raise typer.Exit(EXIT_BAD_INPUT)


@app.command()
def schema(
    markdown: Annotated[
        bool, typer.Option("--markdown", help="Print the field reference as Markdown instead.")
    ] = False,
) -> None:
    """Print the JSON Schema of the scenario format (or its Markdown reference)."""
    typer.echo(markdown_reference() if markdown else json_schema(), nl=False)


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario file (YAML).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the results file.")] = Path(
        "results"
    ),
) -> None:
    """Simulate a scenario and write OUT/<scenario name>.h5.

    Prints a short summary: peak line current, peak bus-voltage deviation, final sharing.
    Invalid input: one FILE:LINE:COL line per problem, exit code 2. Numerical failure: says
    when and in which component, writes no file, exit code 1.
    """
    from mgsim.api import SimulationError, build_model, simulate, write_results
    from mgsim.engine.steady import SteadyStateError
    from mgsim.scenario.loader import load_scenario

    try:
        text = scenario.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        text = None
    try:
        sc = load_scenario(scenario, text)
    except InputError as exc:
        for problem in exc.problems:
            typer.echo(str(problem), err=True)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    try:
        results = simulate(build_model(sc), scenario_text=text)
    except (SimulationError, SteadyStateError) as exc:
        typer.echo(f"{scenario}: {exc}; no results written", err=True)
        raise typer.Exit(EXIT_FAILED) from None
    path = write_results(results, out)
    s = results.summary()
    typer.echo(
        f"{scenario}: wrote {path} ({len(results.time)} samples, "
        f"engine {1e3 * results.engine_seconds:.1f} ms)"
    )
    typer.echo(
        f"  peak line current      {s['peak_line_current_pu']:.4f} pu "
        f"({s['peak_line']} at t = {s['peak_line_time_s']:.4f} s; "
        f"initially {s['initial_line_current_pu']:.4f} pu)"
    )
    typer.echo(
        f"  peak bus-voltage dev.  {s['peak_voltage_deviation_pu']:.4f} pu "
        f"(|v - v*|; magnitude {s['peak_voltage_magnitude_deviation_pu']:.4f} pu)"
    )
    ids = results.model.plant.topology.dg_ids
    sharing = ", ".join(
        f"{d} {p:.4f}/{r:.4f}"
        for d, p, r in zip(ids, s["final_p_pu"], s["final_p_ref_pu"], strict=True)
    )
    typer.echo(f"  final P_G / P_G* [pu]  {sharing}")


for _command in discover():
    app.command()(_command)


def main() -> None:
    """Entry point of the ``mgsim`` console script."""
    app()
