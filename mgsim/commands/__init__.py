"""CLI commands that live in their own modules.

Each module here defines ``COMMANDS``: a list of functions with Typer-annotated parameters
(the docstring is the command's help). :mod:`mgsim.cli` registers every one of them, so a
command module needs no edit of ``cli.py``. Commands exit with 0 on success, 2 on bad input
(printing one located line per problem, see :func:`mgsim.commands.common.report_input_error`)
and 1 on numerical failure.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from typing import Any


def discover() -> list[Callable[..., Any]]:
    """Every function listed in the ``COMMANDS`` of this package's modules, by module name."""
    found: list[Callable[..., Any]] = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        found.extend(getattr(module, "COMMANDS", []))
    return found
