"""Helpers shared by the CLI commands: exit codes and reporting bad input."""

from __future__ import annotations

from typing import NoReturn

import typer
from rich.console import Console

from mgsim.scenario.loader import InputError

EXIT_FAILED = 1
"""Exit code of a numerical failure."""
EXIT_BAD_INPUT = 2
"""Exit code of bad input (files, options)."""


def report_input_error(exc: InputError) -> NoReturn:
    """Print one located line per problem to stderr and exit with :data:`EXIT_BAD_INPUT`."""
    for problem in exc.problems:
        typer.echo(str(problem), err=True)
    raise typer.Exit(EXIT_BAD_INPUT)


def bad_option(option: str, message: str) -> NoReturn:
    """Report a bad command-line option value and exit with :data:`EXIT_BAD_INPUT`."""
    typer.echo(f"{option}: {message}", err=True)
    raise typer.Exit(EXIT_BAD_INPUT)


def console(quiet: bool = False) -> Console:
    """A console for plain output: no markup, and 110 columns when not on a terminal."""
    c = Console(quiet=quiet, highlight=False, markup=False)
    if not c.is_terminal:
        c = Console(quiet=quiet, highlight=False, markup=False, width=110)
    return c
