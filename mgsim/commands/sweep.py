"""``mgsim sweep``: run a scenario over a grid of parameter values (docs/sweeps.md)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from mgsim.bundled import resolve_scenario
from mgsim.commands.common import EXIT_BAD_INPUT, EXIT_FAILED, bad_option, report_input_error
from mgsim.commands.outputs import check_output_folder

if TYPE_CHECKING:
    from collections.abc import Callable

    from rich.progress import Progress

    from mgsim.scenario.scenario import Scenario
    from mgsim.sweep.local_pool import Executor, WarmPool

EXIT_INTERRUPTED = 130


def sweep(
    ctx: typer.Context,
    target: Annotated[
        Path, typer.Argument(help="Scenario file, or sweep file (kind: sweep) under configs/.")
    ],
    aij: Annotated[
        str | None,
        typer.Option(
            "--aij",
            help="Consensus weight on every communication link: start:stop:step (stop "
            "included) or a,b,c. consensus_fbl scenarios only.",
        ),
    ] = None,
    param: Annotated[
        list[str] | None,
        typer.Option(
            "--param",
            help="Sweep a field, PATH=VALUES (repeatable; the sweep is the cartesian "
            "product). VALUES: start:stop:step, a,b,c, or a list of texts for a choice field: "
            "--param controller.K_v=100,250,500 --param 'dgs[0].P_max=0.5:1:0.1' "
            "--param controller.di_ref_dt=analytic,two_sample_difference.",
        ),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Fixed override for every point, PATH=VALUE (repeatable)."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("-o", "--out", help="Output folder (default: results/sweeps/NAME)."),
    ] = None,
    stride: Annotated[
        int | None,
        typer.Option(
            "--stride",
            min=1,
            help="Store every n-th control sample of each point's time series (a multiple of "
            "simulation.output_stride; default: about 250 samples per point).",
        ),
    ] = None,
    executor: Annotated[
        str,
        typer.Option(
            "--executor",
            help="serial, process (all cores) or dask; auto: process from 200 points on "
            "with several cores, else serial.",
        ),
    ] = "auto",
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Worker processes (default: all cores)."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="Dask scheduler address, tcp://host:port (implies --executor dask; "
            "default: a LocalCluster on this machine).",
        ),
    ] = None,
    batch_size: Annotated[int, typer.Option("--batch-size", min=1, help="Points per batch.")] = 32,
    resume: Annotated[
        bool, typer.Option("--resume", help="Skip the points already in OUT/sweep.h5.")
    ] = False,
    force: Annotated[
        bool,
        typer.Option(
            "--force",
            help="Start over when OUT/sweep.h5 exists (without --resume), and run even when "
            "the estimated memory exceeds what the machine has.",
        ),
    ] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Write no figures.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")] = False,
) -> None:
    """Run a scenario over a grid of parameter values; write OUT/sweep.h5 and summary.csv.

    Every point is validated before any run starts (bad input: one located line per problem,
    exit code 2, nothing written). A point that fails numerically is recorded as failed and
    the sweep goes on. Ctrl-C (or SIGTERM) keeps the finished points in a valid file (exit
    code 130, or 143), and so does a full disk (one line, exit code 1); --resume then runs
    the rest. A bad or unreachable --scheduler is exit code 2, before anything is written.
    Results are bit-identical whichever executor runs them.
    OUT is checked before any point runs; an existing OUT/sweep.h5 is kept unless --resume
    (finish it) or --force (start over) says what to do with it.
    """
    from mgsim.atomic import disk_error
    from mgsim.commands.faults import disk_failure, interrupted
    from mgsim.commands.progress import StatusLines
    from mgsim.commands.progress import stderr_is_terminal as bar_shown
    from mgsim.scenario.errors import InputError
    from mgsim.sweep.executors import (
        ExecutorUnavailableError,
        SchedulerError,
        check_scheduler,
        choose,
        cpu_count,
        require_dask,
    )
    from mgsim.sweep.plan import make_plan
    from mgsim.sweep.run import ResumeError, run_sweep
    from mgsim.text import counted, tidy

    if executor not in ("auto", "serial", "process", "dask"):
        bad_option("--executor", f"{executor!r} is not one of auto, serial, process, dask")
    if scheduler and executor not in ("dask", "auto"):
        bad_option("--scheduler", "only the dask executor uses a scheduler")
    if scheduler and (problem := check_scheduler(scheduler)) is not None:
        bad_option("--scheduler", problem)
    from mgsim.commands.checks import sweep_precheck

    target = resolve_scenario(target)
    precheck = sweep_precheck(str(target), executor, workers or cpu_count(), force, quiet)
    warm = _Warming(precheck, "serial" if scheduler else executor, workers or cpu_count())
    ctx.call_on_close(warm.close)
    try:
        plan = make_plan(
            target, aij, tuple(param or ()), tuple(set_ or ()), stride, categorical=True,
            precheck=warm.precheck,
        )  # fmt: skip
    except InputError as exc:
        report_input_error(exc)
    n_workers = workers or cpu_count()
    chosen = "dask" if scheduler else choose(executor, len(plan.points), n_workers)  # type: ignore[arg-type]
    if chosen == "dask":
        try:
            require_dask()
        except ExecutorUnavailableError as exc:
            bad_option("--executor", str(exc))
    folder = tidy(out) if out else Path("results") / "sweeps" / plan.name
    _check_folder(folder, resume, force)
    header = f"{target}: {counted(len(plan.points), 'point')} over "
    header += ", ".join(a.name for a in plan.axes)
    bar = _progress(len(plan.points), enabled=not quiet)
    lines = StatusLines("sweep", len(plan.points), "point", enabled=not (quiet or bar_shown()))

    def advance(n: int) -> None:
        bar.advance(task, n)
        lines.advance(n)

    try:
        with bar:
            task = bar.add_task("sweep", total=len(plan.points))
            outcome = run_sweep(
                plan, folder, chosen, n_workers, scheduler, resume, batch_size,
                progress=advance, figures=not no_plots,
                started=None if quiet else lambda ex: typer.echo(_header(header, ex)),
                warm=warm.pool,
            )  # fmt: skip
        lines.close()
        record_command_line(folder / "sweep.h5")
    except ResumeError as exc:
        typer.echo(str(exc), err=True)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except SchedulerError as exc:  # before anything was written
        bad_option("--scheduler", str(exc))
    except KeyboardInterrupt:
        interrupted(
            f"interrupted: the finished points are in {folder / 'sweep.h5'}; "
            "run again with --resume to finish"
            if (folder / "sweep.h5").exists()
            else "interrupted before anything was written"
        )
    except OSError as exc:
        if not disk_error(exc):
            raise
        disk_failure(folder, exc, _kept(folder))
    for index, error in outcome.failures[:10]:
        typer.echo(f"point {index} failed: {error}", err=True)
    if outcome.failed > 10:
        typer.echo(f"... and {counted(outcome.failed - 10, 'more failed point')}", err=True)
    if outcome.diverging:
        shown = ", ".join(str(i) for i in outcome.diverging[:10])
        more = f" and {len(outcome.diverging) - 10} more" if len(outcome.diverging) > 10 else ""
        typer.echo(
            f"warning: {counted(len(outcome.diverging), 'point')} still "
            f"{'grows' if len(outcome.diverging) == 1 else 'grow'} at the horizon "
            f"(diverging = 1 in summary.csv): {shown}{more}; `mgsim run` one of them for the "
            "spectral radius and the growing states",
            err=True,
        )
    if not quiet:
        skipped = f", {outcome.skipped} already done" if outcome.skipped else ""
        typer.echo(
            f"wrote {folder} ({counted(outcome.run, 'point')} run{skipped}, "
            f"{outcome.failed} failed; "
            f"engine {_seconds(outcome.engine_seconds)}, wall {outcome.wall_seconds:.1f} s)"
        )
        for line in outcome.spread:
            typer.echo(line)
        if outcome.phases:
            typer.echo(
                "  phases: " + ", ".join(f"{k} {v:.2f} s" for k, v in outcome.phases.items())
            )
        for path in outcome.files:
            typer.echo(f"  {path}")
    if outcome.run and outcome.failed == outcome.run:
        raise typer.Exit(EXIT_FAILED)


def record_command_line(path: Path) -> None:
    """Add this process's command line to the sweep file's ``command_line`` attribute (one
    line per run that wrote points into it: the first, then each ``--resume``); nothing
    when mgsim was not run from a command line."""
    import h5py

    from mgsim.commands.common import invocation

    line = invocation()
    if line is None or not path.is_file():
        return
    try:
        with h5py.File(path, "a") as f:
            before = f.attrs.get("command_line", "")
            before = before.decode() if isinstance(before, bytes) else str(before)
            f.attrs["command_line"] = f"{before}\n{line}" if before else line
    except OSError as exc:
        typer.echo(f"{path}: the command line was not recorded ({exc.strerror or exc})", err=True)


class _Warming:
    """Starts the ``process`` pool as soon as the point count says ``process`` will run the
    sweep, so its workers import mgsim while this process validates every point (a core
    idles then); :meth:`close` stops it when the command ends, unless the sweep took it."""

    def __init__(self, check: Callable[[Scenario, int], None], executor: str, workers: int):
        self.check, self.executor, self.workers = check, executor, workers
        self.pool: WarmPool | None = None

    def precheck(self, base: Scenario, points: int) -> None:
        """The resource check, then the pool if it will be used."""
        from mgsim.sweep.executors import choose
        from mgsim.sweep.local_pool import WarmPool

        self.check(base, points)
        chosen = choose(self.executor, points, self.workers)  # type: ignore[arg-type]
        if chosen == "process" and self.workers > 1 and self.pool is None:
            self.pool = WarmPool(self.workers)

    def close(self) -> None:
        """Stop the pool unless the sweep took it over."""
        if self.pool is not None:
            self.pool.close()


def _check_folder(folder: Path, resume: bool, force: bool) -> None:
    """Check the output folder; refuse to replace an existing sweep file unasked.

    A sweep file may hold hours of finished points (an interrupted sweep, too), so without
    ``--resume`` or ``--force`` it is kept and the command exits with code 2.
    """
    from mgsim.sweep.store import FILE_NAME

    check_output_folder("-o", folder)
    existing = folder / FILE_NAME
    if existing.exists() and not (resume or force):
        bad_option(
            f"-o {folder}",
            f"{existing} exists; --resume finishes that sweep, --force starts over",
        )


def _header(text: str, ex: Executor) -> str:
    """The first line of a sweep: what it runs and on which executor, with its real workers."""
    if ex.name == "serial":
        return f"{text}; executor serial"
    return f"{text}; executor {ex.name} ({ex.workers} worker{'s' * (ex.workers != 1)})"


def _kept(folder: Path) -> str:
    """What a sweep stopped by its disk leaves: the finished points, resumable."""
    from mgsim.sweep.store import FILE_NAME

    if not (folder / FILE_NAME).exists():
        return "no sweep file written"
    return (
        f"the finished points are in {folder / FILE_NAME}; free some space and run again "
        "with --resume to finish"
    )


def _seconds(value: float) -> str:
    return f"{value * 1e3:.1f} ms" if value < 1 else f"{value:.2f} s"


def _progress(total: int, enabled: bool) -> Progress:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True)
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("points, elapsed"),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
        console=console,
        disable=not enabled or not console.is_terminal,
        transient=False,
    )


COMMANDS = [sweep]
