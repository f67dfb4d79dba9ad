"""``mgsim run``: simulate one scenario, write the results file, figures and metrics."""

from __future__ import annotations

import shlex
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from mgsim.bundled import resolve_scenario
from mgsim.commands.common import (
    EXIT_FAILED,
    RECONSTRUCTED,
    bad_option,
    invocation,
    report_input_error,
    time_option,
)
from mgsim.commands.common import console as make_console
from mgsim.commands.outputs import check_output_folder, warn_overwrite

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping

    from rich.console import Console
    from rich.progress import Progress, TaskID

    from mgsim.divergence import Verdict
    from mgsim.results_file import Provenance
    from mgsim.scenario.scenario import Scenario

PROGRESS_AFTER_S = 1.0
"""Show a progress bar once a run has taken this long [s]."""
EXIT_INTERRUPTED = 130


class _LazyProgress:
    """A progress bar that appears only if the run lasts longer than PROGRESS_AFTER_S."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled
        self.start = time.perf_counter()
        self.bar: Progress | None = None
        self.task: TaskID | None = None

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            if time.perf_counter() - self.start < PROGRESS_AFTER_S:
                return
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=1.0)
        if self.task is not None:
            self.bar.update(self.task, completed=fraction)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario file (YAML).")],
    out: Annotated[
        Path, typer.Option("-o", "--out", help="Folder for the results file and figures.")
    ] = Path("results"),
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            help="Override a scenario field, PATH=VALUE (repeatable), validated like the "
            "file: --set controller.K_v=300 --set 'dgs[0].filter.L=4.3 mH'.",
        ),
    ] = None,
    controller: Annotated[
        Path | None,
        typer.Option(
            "--controller",
            help="Replace the scenario's primary controller by a preset file "
            "(kind: controller_preset, e.g. configs/controllers/pi_table2.yaml); --set "
            "overrides apply after it.",
        ),
    ] = None,
    t_end_text: Annotated[
        str | None,
        typer.Option(
            "--t-end",
            metavar="TIME",
            help="End the run at this time: seconds, or with a unit ('500 ms'); later events "
            "are dropped, a ramp still running is cut there.",
        ),
    ] = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Write no figures.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")] = False,
    force: Annotated[
        bool,
        typer.Option(
            "--force",
            help="Overwrite an existing OUT/<name>.h5 silently, and run even when the "
            "estimated memory exceeds what the machine has.",
        ),
    ] = False,
    strict: Annotated[
        bool,
        typer.Option(
            "--strict",
            help="Exit with code 3 when the run diverges (an unstable loop at the final "
            "operating point, or a last stretch that still grows); the results are written.",
        ),
    ] = False,
) -> None:
    """Simulate a scenario; write OUT/<name>.h5, its figures (PNG) and print its metrics.

    The results file is written atomically (complete or absent). Invalid input: one
    FILE:LINE:COL line per problem, exit code 2. Numerical failure: says when and in which
    component, writes no file, exit code 1. Ctrl-C (exit code 130) or SIGTERM (143) stops
    cleanly and leaves no partial file; so does a full disk (one line, exit code 1).
    OUT is checked (a folder, or creatable as one, and writable) before the run starts.
    A run whose estimated memory exceeds the machine's is refused (exit code 2; --force runs
    it). A diverging run warns on stderr (exit code 0, or 3 with --strict).
    """
    from mgsim.acting import acted_scenario
    from mgsim.api import Provenance
    from mgsim.atomic import disk_error
    from mgsim.commands.faults import disk_failure, interrupted
    from mgsim.diagnose import eig_hint, stability_note
    from mgsim.engine.run import SimulationError
    from mgsim.engine.steady import SteadyStateError
    from mgsim.interrupts import raise_if_requested
    from mgsim.resources import streams
    from mgsim.results_read import figure_step, read_results_file
    from mgsim.scenario.files import preset_override
    from mgsim.scenario.loader import (
        InputError,
        load_scenario,
        located_problem,
        parse_override,
        read_text,
    )
    from mgsim.schedule.truncate import with_horizon
    from mgsim.secondary.ac_power_flow import PowerFlowError
    from mgsim.text import tidy

    sets = tuple(set_ or ())
    scenario = resolve_scenario(scenario)
    try:
        text = read_text(scenario)  # once: a pipe works, the size is capped
        preset = (preset_override(controller),) if controller is not None else ()
        sc = load_scenario(scenario, text, (*preset, *(parse_override(s) for s in sets)))
    except InputError as exc:
        report_input_error(exc)
    t_end = None if t_end_text is None else time_option("--t-end", t_end_text)
    if t_end is not None:
        try:
            sc = with_horizon(sc, t_end)
        except ValueError as exc:
            bad_option("--t-end", f"{t_end:g} s: {exc}")
    out = tidy(out)  # printed as typed, only tidied: a/../b/ is b
    check_output_folder("-o", out)
    from mgsim.commands.checks import check_run, report_divergence

    check_run(str(scenario), sc, force, quiet)
    warn_overwrite([out / f"{sc.name}.h5"], force)
    console = make_console(quiet)
    from mgsim.commands.progress import StatusLines, stderr_is_terminal

    label = f"simulating {sc.name}"  # a bar on a terminal, else plain lines on stderr
    progress: _LazyProgress | StatusLines = (
        _LazyProgress(label, enabled=not quiet)
        if stderr_is_terminal()
        else StatusLines(label, 1.0, enabled=not quiet)
    )
    provenance = Provenance(
        invocation()  # the real argv; rebuilt (and labelled) only inside Python
        or _command_line(scenario, out, sets, controller, t_end, no_plots, quiet) + RECONSTRUCTED,
        (*([f"controller={controller}"] if controller else []), *sets),
    )
    streamed = streams(sc)
    try:
        try:
            sc, actions = acted_scenario(sc)  # acting relays: their line trips added
            acts = {"protection_actions": "\n".join(a.describe() for a in actions)}
            facts, verdict = _simulate_and_write(
                sc, text, out, provenance, progress, streamed, acts if actions else {}
            )
        finally:
            progress.close()
        step = figure_step(facts.path) if streamed else 1
        stored = read_results_file(facts.path, step)
        figure_paths: list[Path] = []
        notes: list[str] = []
        if not no_plots:
            from mgsim.figure_set import draw_figures, save_figures  # matplotlib: only here

            figures, notes = draw_figures(stored, sc.outputs.figures)
            figure_paths = save_figures(figures, out)
            if step > 1:
                notes.append(f"figures drawn from every {step}th stored sample (a large run)")
        raise_if_requested()  # an interrupt swallowed on the way still stops the run
    except PowerFlowError as exc:  # the scenario's references cannot be met: its input
        loc = ("secondary", "power_flow", "kind")
        overrides = (*preset, *(parse_override(s) for s in sets))
        problem = located_problem(scenario, text, loc, f"{exc}; no results written", overrides)
        report_input_error(InputError([problem]))
    except (SimulationError, SteadyStateError) as exc:
        # the loop in effect when it failed (after a line trip, the network then)
        when = exc.time if isinstance(exc, SimulationError) else 0.0
        note = stability_note(sc, eig_hint(scenario, sets, controller, when), when)
        typer.echo(f"{scenario}: {exc}{note}; no results written", err=True)
        raise typer.Exit(EXIT_FAILED) from None
    except KeyboardInterrupt:
        interrupted(f"{scenario}: interrupted; no partial file left behind")
    except OSError as exc:
        if not disk_error(exc):
            raise
        disk_failure(scenario, exc, "no partial file left behind")
    _print_summary(console, scenario, figure_paths, notes, facts, stored)
    report_divergence(scenario, verdict, sets, controller, strict)


@dataclass(frozen=True)
class RunFacts:
    """What ``mgsim run`` prints of a finished run (held in memory or streamed)."""

    path: Path
    summary: dict[str, Any]
    samples: int
    engine_seconds: float
    dg_ids: tuple[str, ...]
    streamed: bool


def _simulate_and_write(
    sc: Scenario,
    text: str,
    out: Path,
    provenance: Provenance,
    progress: Callable[[float], None],
    streamed: bool,
    attrs: dict[str, str],
) -> tuple[RunFacts, Verdict]:
    """Run the scenario and write its results file (with the extra root ``attrs``): held in
    memory then written, or written while it runs (``outputs.stream``)."""
    from mgsim.api import build_model, simulate
    from mgsim.divergence import check_run as verdict_of
    from mgsim.results import results_metrics
    from mgsim.results_file import write_results

    model = build_model(sc)
    ids = tuple(model.plant.topology.dg_ids)
    if streamed:
        from mgsim.stream.run import stream_run

        run = stream_run(model, out, provenance, scenario_text=text, progress=progress, attrs=attrs)
        facts = RunFacts(run.path, run.summary, run.stored, run.engine_seconds, ids, True)
        return facts, run.verdict
    results = simulate(model, scenario_text=text, progress=progress)
    verdict = verdict_of(results)
    path = write_results(
        results, results_metrics(results), out, provenance, {**verdict.attrs(), **attrs}
    )
    summary = results.summary()
    return RunFacts(path, summary, len(results.time), results.engine_seconds, ids, False), verdict


def _command_line(
    scenario: Path,
    out: Path,
    sets: tuple[str, ...],
    controller: Path | None,
    t_end: float | None,
    no_plots: bool,
    quiet: bool,
) -> str:
    """The ``mgsim run`` command line rebuilt from the options: stored (labelled
    :data:`~mgsim.commands.common.RECONSTRUCTED`) when the real one is not known."""
    args = ["mgsim", "run", str(scenario), "-o", str(out)]
    if controller is not None:
        args += ["--controller", str(controller)]
    for item in sets:
        args += ["--set", item]
    if t_end is not None:
        args += ["--t-end", f"{t_end:g}"]
    args += ["--no-plots"] * no_plots + ["--quiet"] * quiet
    return shlex.join(args)


def _print_summary(
    console: Console,
    scenario: Path,
    figure_paths: list[Path],
    notes: list[str],
    facts: RunFacts,
    stored: object,
) -> None:
    from mgsim.commands.report import print_metrics
    from mgsim.results_read import StoredResults

    assert isinstance(stored, StoredResults)
    s = facts.summary
    how = ", streamed" if facts.streamed else ""
    console.print(
        f"{scenario}: wrote {facts.path} ({facts.samples} samples, "
        f"engine {1e3 * facts.engine_seconds:.1f} ms{how})"
    )
    for fig in figure_paths:
        console.print(f"  figure {fig}")
    for note in notes:
        console.print(f"  {note}")
    console.print(
        f"  peak line current      {s['peak_line_current_pu']:.4f} pu "
        f"({s['peak_line']} at t = {s['peak_line_time_s']:.4f} s; "
        f"initially {s['initial_line_current_pu']:.4f} pu)"
    )
    console.print(
        f"  peak bus-voltage dev.  {s['peak_voltage_deviation_pu']:.4f} pu "
        f"(|v - v*|; magnitude {s['peak_voltage_magnitude_deviation_pu']:.4f} pu)"
    )
    console.print(f"  final P_G / P_G* [pu]  {_sharing_text(facts.dg_ids, s)}")
    print_metrics(stored, console)


COMMANDS = [run]


SHARING_LISTED = 12
"""Up to this many DGs the final generation of each is printed; above, the worst few."""


def _sharing_text(ids: tuple[str, ...], s: Mapping[str, Any]) -> str:
    """``DG P/P*`` of each DG, or of the :data:`SHARING_LISTED` farthest from their
    reference (large networks: the results file holds every one)."""
    import numpy as np

    p, r = np.asarray(s["final_p_pu"]), np.asarray(s["final_p_ref_pu"])
    order = np.arange(len(ids))
    if len(ids) > SHARING_LISTED:
        order = np.sort(np.argsort(-np.abs(p - r), kind="stable")[:SHARING_LISTED])
    text = ", ".join(f"{ids[i]} {p[i]:.4f}/{r[i]:.4f}" for i in order)
    if len(ids) > SHARING_LISTED:
        text += f" (the {SHARING_LISTED} of {len(ids)} DGs farthest from P_G*)"
    return text
