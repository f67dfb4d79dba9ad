"""The ``mgsim`` command line: parse arguments, call the library, print. No math here."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mgsim import __version__
from mgsim.bundled import resolve_scenario
from mgsim.commands import discover
from mgsim.commands.common import EXIT_BAD_INPUT
from mgsim.inputs import validate_input
from mgsim.scenario.docs import json_schema, markdown_reference
from mgsim.scenario.loader import InputError

app = typer.Typer(
    name="mgsim",
    help="Simulate inverter-interfaced AC microgrids and their controllers from YAML scenarios.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts carry units in brackets, e.g. "[s]": print them as is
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
        path = resolve_scenario(path)
        try:
            summary = validate_input(path)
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


for _command in discover():
    app.command()(_command)


def main() -> None:
    """Entry point of the ``mgsim`` console script."""
    app()
