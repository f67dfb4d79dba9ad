"""Output folders of the CLI commands: checked before any work, existing results announced.

Every command that writes takes ``-o FOLDER`` and names the files inside itself.
:func:`check_output_folder` runs before the simulation (or any other expensive work), so a
bad ``-o`` costs nothing: one line naming the option, the path and what is wrong, exit code
2 (:data:`mgsim.commands.common.EXIT_BAD_INPUT`), nothing written.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import NoReturn

import typer

from mgsim.commands.common import bad_option


def _fail(option: str, path: Path, problem: str) -> NoReturn:
    bad_option(f"{option} {path}", f"{problem}; {option} takes a folder")


def _check_ancestors(option: str, path: Path) -> list[Path]:
    """Fail if ``path`` lies under a file or a dangling symlink; return its missing folders.

    The missing folders come deepest first (``path`` itself first if it is missing).
    """
    missing: list[Path] = []
    for folder in (path, *path.parents):
        if folder.is_symlink() and not folder.exists():
            where = "is" if folder == path else f"is under {folder}, which is"
            _fail(option, path, f"{where} a dangling symlink (to {os.readlink(folder)})")
        if folder.exists():
            if not folder.is_dir():
                where = "is a file" if folder == path else f"is under {folder}, which is a file"
                _fail(option, path, where)
            break
        missing.append(folder)
    return missing


def _probe(folder: Path) -> None:
    """Create and remove a temporary file in ``folder``; raise OSError if that fails."""
    fd, name = tempfile.mkstemp(prefix=".mgsim-write-check-", suffix=".tmp", dir=folder)
    os.close(fd)
    os.unlink(name)


def check_output_folder(option: str, path: Path) -> Path:
    """Make sure ``path`` is a folder the command can write into; create it if missing.

    Parameters
    ----------
    option
        The option that named the folder (``-o``), for the message.
    path
        The folder.

    Returns
    -------
    Path
        ``path``, now an existing, writable folder.

    Raises
    ------
    typer.Exit
        With :data:`~mgsim.commands.common.EXIT_BAD_INPUT` after one line on stderr if
        ``path`` is a file, lies under a file, is (or lies under) a dangling symlink, cannot
        be created or is not writable. Folders it created are removed again then.
    """
    missing = _check_ancestors(option, path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _fail(option, path, f"cannot be created ({exc.strerror or exc})")
    try:
        _probe(path)
    except OSError as exc:
        for folder in missing:
            try:
                folder.rmdir()
            except OSError:
                break
        _fail(option, path, f"is not writable ({exc.strerror or exc})")
    return path


def warn_overwrite(paths: Iterable[Path], force: bool) -> None:
    """Say on stderr which of ``paths`` exist and will be overwritten, unless ``force``.

    Parameters
    ----------
    paths
        The files the command is about to write.
    force
        ``--force`` was given: overwrite silently.
    """
    if force:
        return
    for path in paths:
        if path.exists():
            typer.echo(f"overwriting {path} (use --force to overwrite silently)", err=True)
