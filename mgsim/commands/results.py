"""``mgsim inspect`` and ``mgsim plot``: look into a results file without rerunning."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mgsim.commands.common import bad_option
from mgsim.commands.common import console as make_console
from mgsim.commands.h5files import (
    H5_ERRORS,
    HDF5_SIGNATURE,
    damage,
    file_kind,
    inspect_sweep,
    sweep_metrics,
    sweep_scenario,
)
from mgsim.commands.outputs import check_output_folder, warn_overwrite
from mgsim.text import counted, shown, tidy


def _read(path: Path) -> object:
    """A run's results file, read; anything else (a sweep file included) exits 2."""
    from mgsim.results_read import ResultsFileError, read_results_file

    if file_kind(path) == "sweep":
        bad_option(shown(path), "a sweep file, not a run's results file")
    try:
        return read_results_file(path)
    except ResultsFileError as exc:
        cause = exc.__context__
        if isinstance(cause, OSError):
            bad_option(shown(path), damage(cause, path, HDF5_SIGNATURE))
        bad_option(shown(path), str(exc).removeprefix(f"{path}: "))
    except H5_ERRORS as exc:
        bad_option(shown(path), damage(exc, path, HDF5_SIGNATURE))


NOT_RECORDED = "not recorded"
"""What ``inspect`` shows for a value an older results file does not hold."""
SCENARIO_TEXTS = ("effective", "as-read")
"""The scenario texts ``inspect --scenario`` prints."""
DEFAULT_FIGURES = "overview,secondary"
"""The figures ``plot`` draws from a run's results file unless told otherwise."""


def _recorded(attrs: dict[str, object], key: str, unit: str = "") -> str:
    """A root attribute as text (with its unit), or :data:`NOT_RECORDED`."""
    value = attrs.get(key)
    if value is None or value == "":
        return NOT_RECORDED
    import numpy as np

    text = f"{value:g}" if isinstance(value, float | np.floating) else str(value)
    return f"{text} {unit}".rstrip()


def _effective_lines(stored: object) -> list[str]:
    """What ran: horizon, sampling, engine path, controller, overrides."""
    from mgsim.results_read import StoredResults

    assert isinstance(stored, StoredResults)
    a, ov = stored.attrs, stored.overview
    overrides = str(a.get("overrides", "")).splitlines()
    step = f"every {ov.time[1] - ov.time[0]:.3g} s" if len(ov.time) > 1 else "one sample"
    return [
        f"  horizon {float(a.get('horizon_s', ov.time[-1])):g} s, T_s {_recorded(a, 'T_s', 's')}, "
        f"output_stride {_recorded(a, 'output_stride')}, control samples "
        f"{_recorded(a, 'n_samples')}, {counted(len(ov.time), 'stored sample')} ({step})",
        f"  engine path {_recorded(a, 'engine_path')}, controller {a.get('controller', '?')}, "
        f"secondary {a.get('secondary_update', '?')} "
        f"({counted(len(stored.secondary.update_time), 'update')})",
        f"  overrides {'; '.join(overrides) if overrides else '(none)'}",
        "  effective scenario "
        + (
            "recorded (mgsim inspect FILE --scenario effective)"
            if stored.scenario_effective is not None
            else NOT_RECORDED
        ),
    ]


def _print_scenario(file: Path, stored: object, which: str) -> None:
    """Print the effective or as-read scenario text of a results file to stdout."""
    from mgsim.results_read import StoredResults

    assert isinstance(stored, StoredResults)
    if which not in SCENARIO_TEXTS:
        bad_option("--scenario", f"{which!r}: choose from {', '.join(SCENARIO_TEXTS)}")
    text = stored.scenario_effective if which == "effective" else stored.scenario_as_read
    if not text:
        bad_option(str(file), f"the {which} scenario is {NOT_RECORDED} in this file")
    typer.echo(text, nl=not text.endswith("\n"))


def inspect(
    file: Annotated[
        Path, typer.Argument(help="Results file (.h5) of mgsim run, or a sweep.h5 of mgsim sweep.")
    ],
    scenario: Annotated[
        str | None,
        typer.Option(
            "--scenario",
            help="Print only a scenario text of the file: 'effective' (what ran, after "
            "--set, --controller and --t-end; loads back with mgsim run) or 'as-read' (the "
            "file as given).",
        ),
    ] = None,
) -> None:
    """Show what is in a results file: scenario, what ran, components, metrics, provenance.

    For a sweep file: its axes, points and their status, the smallest and largest value of
    each headline metric over the finished points, provenance.
    """
    from mgsim.commands.report import print_metrics
    from mgsim.results_read import StoredResults

    file = tidy(file)
    if file_kind(file) == "sweep":
        if scenario is not None:
            typer.echo(sweep_scenario(file, scenario), nl=False)
            return
        inspect_sweep(file, make_console())
        return
    stored = _read(file)
    assert isinstance(stored, StoredResults)
    if scenario is not None:
        _print_scenario(file, stored, scenario)
        return
    a, ov = stored.attrs, stored.overview
    console = make_console()
    console.print(f"{shown(file)}: mgsim results of scenario {a['scenario_name']!r}")
    for line in _effective_lines(stored):
        console.print(line)
    console.print(f"  DGs   {', '.join(ov.dg_names)}")
    console.print(f"  buses {', '.join(ov.bus_names)}")
    console.print(f"  lines {', '.join(ov.line_names) or '(none)'}")
    events = ", ".join(f"{t:g} s" for t in ov.event_times) or "(none)"
    console.print(f"  events at {events}")
    print_metrics(stored, console)
    console.print("provenance:")
    for key in (
        "mgsim_version",
        "numpy_version",
        "scipy_version",
        "created",
        "command_line",
        "scenario_sha256",
        "git_commit",
    ):
        value = a.get(key, "")
        console.print(f"  {key:16s} {value if value != '' else '-'}")


def plot(
    file: Annotated[
        Path, typer.Argument(help="Results file (.h5) of mgsim run, or a sweep.h5 of mgsim sweep.")
    ],
    out: Annotated[
        Path | None,
        typer.Option("-o", "--out", help="Folder for the PNG files (default: beside FILE)."),
    ] = None,
    signals: Annotated[
        list[str] | None,
        typer.Option(
            "--signals",
            help="Draw these time series instead, one panel each (group/name, repeatable "
            "or comma-separated), e.g. --signals line/i_mag,dg/p.",
        ),
    ] = None,
    figures: Annotated[
        str, typer.Option("--figures", help="Standard figures to draw (comma-separated).")
    ] = DEFAULT_FIGURES,
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite existing figures silently.")
    ] = False,
) -> None:
    """Redraw figures from a results file alone (no rerun); OUT/<name>_<figure>.png.

    For a sweep file: its figures, one per headline metric (OUT/<metric>.png, as mgsim
    sweep draws them). OUT is checked (a folder, or creatable as one, and writable) before
    anything is drawn.
    """
    from mgsim.figure_set import FIGURE_KINDS, draw_figures, save_figures, signals_figure
    from mgsim.results_read import StoredResults

    file = tidy(file)
    if file_kind(file) == "sweep":
        _plot_sweep(file, tidy(out) if out is not None else file.parent, signals, figures, force)
        return
    stored = _read(file)
    assert isinstance(stored, StoredResults)
    folder = tidy(out) if out is not None else file.parent
    name = str(stored.attrs["scenario_name"])
    wanted = [s.strip() for item in signals or () for s in item.split(",") if s.strip()]
    kinds = ["signals"] if signals else [k.strip() for k in figures.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in FIGURE_KINDS] if not signals else []
    if unknown:
        bad_option("--figures", f"unknown {unknown}; choose from {', '.join(FIGURE_KINDS)}")
    check_output_folder("-o", folder)
    warn_overwrite((folder / f"{name}_{kind}.png" for kind in kinds), force)
    if signals:
        try:
            fig = signals_figure(file, wanted, f"{name}: {', '.join(wanted)}")
        except KeyError as exc:
            bad_option("--signals", str(exc.args[0]))
        except H5_ERRORS as exc:
            bad_option(shown(file), damage(exc, file, HDF5_SIGNATURE))
        paths = save_figures({f"{name}_signals": fig}, folder, stored)
        notes: list[str] = []
    else:
        drawn, notes = draw_figures(stored, kinds)
        paths = save_figures(drawn, folder)
    for path in paths:
        typer.echo(f"wrote {shown(path)}")
    for note in notes:
        typer.echo(note)


def _plot_sweep(
    file: Path, folder: Path, signals: list[str] | None, figures: str, force: bool
) -> None:
    """``mgsim plot sweep.h5``: the sweep's figures, one per headline metric."""
    from mgsim.sweep.report import write_figures

    if signals:
        bad_option(
            "--signals",
            "a sweep file holds a time series per point: open its "
            "series/ groups with xarray (docs/sweeps.md), or mgsim run one point",
        )
    if figures != DEFAULT_FIGURES:
        bad_option("--figures", "a sweep file has one figure per headline metric; leave it out")
    check_output_folder("-o", folder)
    warn_overwrite((folder / f"{key}.png" for key in sweep_metrics(file)), force)
    try:
        paths = write_figures(file, folder)
    except H5_ERRORS as exc:
        bad_option(shown(file), damage(exc, file, HDF5_SIGNATURE))
    for path in paths:
        typer.echo(f"wrote {shown(path)}")


COMMANDS = [inspect, plot]
