"""The secondary consensus explicit in time: its rules and each link's delay and loss.

With ``secondary.consensus.iteration_period`` set, an update at ``t`` runs
``floor(secondary.delay / iteration_period)`` iterations and the references apply at
``t + secondary.delay`` with what they reached (:mod:`mgsim.secondary.timed`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING

from mgsim.scenario.base import Loc
from mgsim.scenario.events import link_name
from mgsim.scenario.impairments import Bernoulli, GilbertElliott
from mgsim.scenario.switching import communication_links

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario

MAX_DELAY_ITERATIONS = 10_000
"""Most iterations a link's secondary delay may span (each receiver keeps that much history)."""

LinkSetting = tuple[float, Bernoulli | GilbertElliott | None]
"""A link's transport delay [s] and loss model."""


def iteration_count(sc: Scenario) -> int:
    """Iterations an update runs before its references apply [-] (0 when not explicit)."""
    period = sc.secondary.consensus.iteration_period
    if period is None:
        return 0
    return math.floor(sc.secondary.delay / period + 1e-9)


def delay_iterations(delay: float, period: float) -> int:
    """How many iterations late a message with transport delay ``delay`` [s] is used [-].

    A message sent with iteration ``m`` leaves at ``m T`` and is used by the first iteration
    computed at or after its arrival ``m T + delay``: iteration ``m + 1 + d`` uses it, with
    ``d = ceil(delay / T) - 1`` (0 for a delay up to one period).
    """
    return max(0, math.ceil(delay / period - 1e-9) - 1)


def secondary_links(sc: Scenario) -> dict[str, LinkSetting]:
    """Every communication link's secondary delay [s] and loss model, by link name."""
    cons = sc.secondary.consensus
    out: dict[str, LinkSetting] = dict.fromkeys(
        sorted(communication_links(sc)), (cons.delay, cons.loss)
    )
    for edge in cons.edges:
        name = link_name(edge.from_dg, edge.to)
        delay = cons.delay if edge.delay is None else edge.delay
        out[name] = (delay, cons.loss if edge.loss is None else edge.loss)
    return out


def _without_period(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    cons = sc.secondary.consensus
    given = [
        (name, loc)
        for name, loc, set_ in (
            ("delay", "delay", cons.delay > 0),
            ("loss", "loss", cons.loss is not None),
            ("edges", "edges", bool(cons.edges)),
        )
        if set_
    ]
    for name, loc in given:
        yield (
            ("secondary", "consensus", loc),
            f"secondary.consensus.{name} needs secondary.consensus.iteration_period: without "
            "it the consensus is iterated to convergence at once, with no time for delays or "
            "losses to act",
        )


def timing_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Impairments without an iteration period, no time to iterate, too many iterations,
    per-link settings on links that do not exist or are given twice, delays too long."""
    cons = sc.secondary.consensus
    period = cons.iteration_period
    if period is None:
        yield from _without_period(sc)
        return
    count = iteration_count(sc)
    if count < 1:
        yield (
            ("secondary", "delay"),
            f"the consensus has no time to iterate: secondary.delay ({sc.secondary.delay:g} s) "
            f"must be at least one iteration_period ({period:g} s); the references apply at "
            "the update time plus this delay, with what the iterations reached",
        )
    elif count > cons.max_iterations:
        yield (
            ("secondary", "delay"),
            f"secondary.delay / iteration_period gives {count} iterations, more than "
            f"secondary.consensus.max_iterations ({cons.max_iterations})",
        )
    links, seen = communication_links(sc), set()
    for i, edge in enumerate(cons.edges):
        name = link_name(edge.from_dg, edge.to)
        if name not in links:
            yield (
                ("secondary", "consensus", "edges", i),
                f"link {name} is not a communication link; links: {', '.join(sorted(links))}",
            )
        elif name in seen:
            yield (("secondary", "consensus", "edges", i), f"link {name} is given twice")
        seen.add(name)
    delays: list[tuple[Loc, float | None]] = [(("secondary", "consensus", "delay"), cons.delay)]
    delays += [
        (("secondary", "consensus", "edges", i, "delay"), e.delay) for i, e in enumerate(cons.edges)
    ]
    for loc, delay in delays:
        if delay is not None and delay_iterations(delay, period) > MAX_DELAY_ITERATIONS:
            yield (
                loc,
                f"delay {delay:g} s spans more than {MAX_DELAY_ITERATIONS} iterations of "
                f"{period:g} s",
            )
