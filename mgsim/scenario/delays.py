"""Transport delays of the communication links: their rules and their count in samples.

A link's delay (``communication.edges[].delay``, else ``communication.delay``) is a whole
number of control samples: the primary consensus term of eq (14) at DG ``i`` uses
``e_j(k - d_ij)`` (the own error ``e_i(k)`` is current), which the engine models exactly
with shift registers (:mod:`mgsim.control.delays`).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

from mgsim.scenario.base import Loc
from mgsim.scenario.control import ConsensusFBL
from mgsim.scenario.events import link_name
from mgsim.scenario.impairments import Bernoulli, GilbertElliott
from mgsim.scenario.switching import communication_links

if TYPE_CHECKING:
    from mgsim.scenario.scenario import Scenario

MAX_DELAY_SAMPLES = 2000
"""Most samples a link's delay may span: each sample is a shift-register state per message
component, and a whole run's map grows with the square of the states."""


def _samples(delay: float, T_s: float) -> float:
    return delay / T_s


def _check(delay: float, T_s: float, loc: Loc) -> Iterator[tuple[Loc, str]]:
    count = _samples(delay, T_s)
    whole = round(count)
    if abs(count - whole) > 1e-6 * max(1.0, count):
        below, above = int(count) * T_s, (int(count) + 1) * T_s
        yield (
            loc,
            f"delay {delay:g} s is not a whole number of control samples (T_s = {T_s:g} s): "
            f"use {below:g} s or {above:g} s",
        )
    elif whole > MAX_DELAY_SAMPLES:
        yield (
            loc,
            f"delay {delay:g} s spans {whole} control samples; at most {MAX_DELAY_SAMPLES} "
            "are modelled (each is a state of every link)",
        )


def delay_problems(sc: Scenario) -> Iterator[tuple[Loc, str]]:
    """Delays that are not whole samples or too long, and delays with continuous control."""
    T_s = sc.simulation.T_s
    yield from _check(sc.communication.delay, T_s, ("communication", "delay"))
    for i, edge in enumerate(sc.communication.edges or ()):
        if edge.delay is not None:
            yield from _check(edge.delay, T_s, ("communication", "edges", i, "delay"))
    if sc.simulation.control == "continuous" and any(link_delays(sc).values()):
        yield (
            ("simulation", "control"),
            "communication delays are counted in control samples; continuous control has "
            "none: use simulation.control 'sampled'",
        )
    if lossy_directions(sc) and sc.simulation.control == "continuous":
        yield (
            ("communication", "loss"),
            "packet loss draws one message per control sample; continuous control has none: "
            "use simulation.control 'sampled'",
        )


def link_delays(sc: Scenario) -> dict[str, int]:
    """The delay of every communication link in control samples, by link name (``"A-B"``,
    :func:`mgsim.scenario.events.link_name`); links of the default graph (the lines) take
    ``communication.delay``."""
    T_s = sc.simulation.T_s
    default = round(_samples(sc.communication.delay, T_s))
    out = dict.fromkeys(sorted(communication_links(sc)), default)
    for edge in sc.communication.edges or ():
        if edge.delay is not None:
            out[link_name(edge.from_dg, edge.to)] = round(_samples(edge.delay, T_s))
    return out


def lossy_directions(sc: Scenario) -> dict[str, Bernoulli | GilbertElliott]:
    """The loss model of every direction ``"receiver<sender"`` of a link between two DGs
    that run ``consensus_fbl`` (only they exchange primary messages), sorted by name."""
    comm = sc.communication
    models: dict[str, Bernoulli | GilbertElliott | None] = dict.fromkeys(
        communication_links(sc), comm.loss
    )
    for edge in comm.edges or ():
        if edge.loss is not None:
            models[link_name(edge.from_dg, edge.to)] = edge.loss
    if comm.loss is None and not any(e.loss is not None for e in comm.edges or ()):
        return {}
    grouped = {d: g.controller for g in sc.controllers for d in g.dgs}  # unknown ids: no DG
    fbl = {dg.id for dg in sc.dgs
           if isinstance(grouped.get(dg.id, sc.controller), ConsensusFBL)}  # fmt: skip
    out: dict[str, Bernoulli | GilbertElliott] = {}
    for link, model in models.items():
        a, b = link.split("-")
        if model is not None and a in fbl and b in fbl:
            out[f"{a}<{b}"] = out[f"{b}<{a}"] = model
    return dict(sorted(out.items()))
