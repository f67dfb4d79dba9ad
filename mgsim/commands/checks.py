"""The checks of ``mgsim run`` and ``mgsim sweep`` before and after running.

Before anything is built, the estimate of :mod:`mgsim.resources` (peak memory, run time) is
compared with the memory the machine has: a run that does not fit is refused with exit code 2
and the numbers (estimated against available, and what to change); ``--force`` goes on with a
warning. A long run (over :data:`mgsim.resources.REPORT_SECONDS`) says what to expect.

After a run, the verdict of :mod:`mgsim.divergence` is printed to stderr when the run
diverges; ``mgsim run --strict`` then exits with :data:`EXIT_DIVERGING`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from mgsim.commands.common import EXIT_BAD_INPUT

if TYPE_CHECKING:
    from mgsim.divergence import Verdict
    from mgsim.resources import Estimate
    from mgsim.scenario.scenario import Scenario

EXIT_DIVERGING = 3
"""Exit code of ``mgsim run --strict`` when the run diverges (results are still written)."""


def check_estimate(label: str, est: Estimate, force: bool, quiet: bool) -> None:
    """Refuse (exit 2) an estimate over the available memory unless ``force``; print the
    estimate of a long run to stderr unless ``quiet``.

    Parameters
    ----------
    label
        What is checked, first on the message line (the scenario path).
    est
        From :func:`mgsim.resources.estimate_run` or :func:`mgsim.resources.estimate_sweep`.
    force
        Go on when the estimate does not fit (with a warning).
    quiet
        Print no estimate (a refusal or a forced run is still reported).
    """
    from mgsim import resources

    problem = resources.refusal(est, resources.available_memory())
    if problem is not None and not force:
        typer.echo(f"{label}: {problem}", err=True)
        raise typer.Exit(EXIT_BAD_INPUT)
    if problem is not None:
        typer.echo(
            f"{label}: {problem.replace('; --force runs it anyway', '')}; going on (--force)",
            err=True,
        )
    elif est.seconds > resources.REPORT_SECONDS and not quiet:
        typer.echo(f"{label}: expect {resources.describe(est)}", err=True)


def check_run(label: str, sc: Scenario, force: bool, quiet: bool) -> None:
    """:func:`check_estimate` of one run of ``sc``."""
    from mgsim.resources import estimate_run

    check_estimate(label, estimate_run(sc), force, quiet)


def sweep_precheck(
    label: str, executor: str, workers: int, force: bool, quiet: bool
) -> Callable[[Scenario, int], None]:
    """The ``precheck`` of :func:`mgsim.sweep.plan.make_plan`: the sweep's estimate from its
    base scenario and point count, with the workers the executor would use."""

    def precheck(base: Scenario, points: int) -> None:
        from mgsim.resources import estimate_sweep
        from mgsim.sweep.executors import choose

        chosen = choose(executor, points, workers)  # type: ignore[arg-type]
        used = 1 if chosen == "serial" else workers
        check_estimate(label, estimate_sweep(base, points, used), force, quiet)

    return precheck


def report_divergence(
    scenario: Path,
    verdict: Verdict,
    sets: tuple[str, ...],
    controller: Path | None,
    strict: bool,
) -> None:
    """Warn on stderr when ``verdict`` says the run diverges (what grows, the spectral radius,
    the ``mgsim eig`` command to run); with ``strict`` exit with :data:`EXIT_DIVERGING`."""
    from mgsim.diagnose import eig_hint

    if not verdict.diverging:
        return
    hint = f"{eig_hint(scenario, sets)} --at {verdict.time:g}"
    if controller is not None:
        hint += f" with the controller of {controller}"
    meaning = (
        "The metrics describe an unfinished transient"
        if verdict.growth is not None
        else "Nothing grows because nothing disturbs the unstable operating point (a run at "
        "rest stays there exactly); any disturbance would grow"
    )
    typer.echo(
        f"{scenario}: warning: the run diverges: {verdict.detail()}. {meaning}; see `{hint}`",
        err=True,
    )
    if strict:
        raise typer.Exit(EXIT_DIVERGING)
