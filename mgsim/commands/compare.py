"""``mgsim compare``: a scenario on the averaged and on the switch-level model, side by side."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from mgsim.bundled import resolve_scenario
from mgsim.commands.common import EXIT_FAILED, bad_option, report_input_error, time_option
from mgsim.commands.common import console as make_console
from mgsim.commands.outputs import check_output_folder, warn_overwrite


def compare(
    scenario: Annotated[Path, typer.Argument(help="Scenario file (YAML).")],
    out: Annotated[
        Path, typer.Option("-o", "--out", help="Folder for the report, its figure and JSON.")
    ] = Path("results"),
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Override a scenario field, PATH=VALUE (repeatable), e.g. --set "
            "simulation.switching.carriers_per_sample=4 --set simulation.switching.V_dc=650.",
        ),
    ] = None,
    t_end_text: Annotated[
        str | None,
        typer.Option("--t-end", metavar="TIME", help="End both runs at this time."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")] = False,
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite existing report files silently.")
    ] = False,
) -> None:
    """Run a scenario on the averaged model and on the switch-level model (PWM bridges,
    simulation.switching) and compare them: per signal the largest difference at the
    control samples, the fundamental of each over the waveform window (the scenario's
    first, else the last 50 ms), the switch-level ripple and THD, and the Table III metrics
    side by side. Writes OUT/<name>_compare.md, .json and .png. Invalid input (including a
    scenario the switch-level model cannot run): located lines, exit code 2; a run that
    stops numerically is reported, and the command exits 1."""
    from mgsim.analysis.compare import compare as run_both
    from mgsim.analysis.compare import summary
    from mgsim.analysis.compare_report import figure, markdown
    from mgsim.analysis.figures import save
    from mgsim.atomic import atomic_path
    from mgsim.scenario.loader import InputError, load_scenario, parse_override, read_text
    from mgsim.schedule.truncate import with_horizon

    scenario = resolve_scenario(scenario)
    sets = (*(set_ or ()), "simulation.model=switching")
    try:
        text = read_text(scenario)
        sc = load_scenario(scenario, text, tuple(parse_override(s) for s in sets))
    except InputError as exc:
        report_input_error(exc)
    if t_end_text is not None:
        t_end = time_option("--t-end", t_end_text)
        try:
            sc = with_horizon(sc, t_end)
        except ValueError as exc:
            bad_option("--t-end", f"{t_end:g} s: {exc}")
    check_output_folder("-o", out)
    stem = out / f"{sc.name}_compare"
    paths = [stem.with_suffix(s) for s in (".md", ".json", ".png")]
    warn_overwrite(paths, force)
    console = make_console(quiet)
    console.print(f"running {sc.name} on the averaged and the switch-level model")
    result = run_both(sc, text)
    report = markdown(result)
    for path, body in ((paths[0], report), (paths[1], json.dumps(summary(result), indent=2))):
        with atomic_path(path) as tmp:
            tmp.write_text(body, encoding="utf-8")
    save(figure(result), paths[2], dpi=110)
    console.print(report, markup=False, soft_wrap=True)
    console.print(f"wrote {paths[0]}, {paths[1].name}, {paths[2].name}")
    if result.averaged.failure or result.switching.failure:
        raise typer.Exit(EXIT_FAILED)


COMMANDS = [compare]
