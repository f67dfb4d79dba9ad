"""Scenario models of communication impairments: packet-loss models and the per-link settings
of the secondary consensus when it runs explicitly in time (``secondary.consensus``)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from mgsim.scenario.base import Identifier, StrictModel, Time


class Bernoulli(StrictModel):
    """Every packet is lost independently with probability ``p``."""

    model: Literal["bernoulli"]
    p: Annotated[float, Field(ge=0, le=1, description="Probability that a packet is lost [-].")]


class GilbertElliott(StrictModel):
    """Bursts of losses: a two-state Markov chain per directed link, advanced once per packet.

    In the good state a packet is lost with probability ``loss_good``, in the bad state with
    ``loss_bad``; the chain goes from good to bad with ``p_gb`` and back with ``p_bg``. The
    long-run loss rate is ``(p_bg loss_good + p_gb loss_bad) / (p_gb + p_bg)``; with the
    defaults a burst lasts ``1 / p_bg`` packets on average.
    """

    model: Literal["gilbert_elliott"]
    p_gb: Annotated[
        float, Field(ge=0, le=1, description="Probability of going from good to bad [-].")
    ]
    p_bg: Annotated[
        float, Field(gt=0, le=1, description="Probability of going from bad to good [-].")
    ]
    loss_good: Annotated[
        float, Field(ge=0, le=1, description="Loss probability in the good state [-].")
    ] = 0.0
    loss_bad: Annotated[
        float, Field(ge=0, le=1, description="Loss probability in the bad state [-].")
    ] = 1.0


LossModel = Annotated[Bernoulli | GilbertElliott, Field(discriminator="model")]
"""A packet-loss model, tagged by ``model``."""


class SecondaryLink(StrictModel):
    """The secondary consensus's impairments on one communication link (both directions)."""

    from_dg: Annotated[Identifier, Field(alias="from", description="One end (a DG id).")]
    to: Annotated[Identifier, Field(description="The other end (a DG id).")]
    delay: Annotated[
        Time | None,
        Field(
            ge=0,
            le=60,
            description="Transport delay of this link's consensus messages [s]; when omitted, "
            "`secondary.consensus.delay` applies.",
        ),
    ] = None
    loss: Annotated[
        LossModel | None,
        Field(description="Packet loss of this link; when omitted, `secondary.consensus.loss`."),
    ] = None


def chain_parameters(model: Bernoulli | GilbertElliott | None) -> tuple[float, float, float, float]:
    """``(p_gb, p_bg, loss_good, loss_bad)`` of the two-state chain of a loss model
    (:class:`mgsim.physics.packet_loss.LossChains`): Bernoulli loss is the chain that stays
    good and loses with ``p``; no model loses nothing."""
    if model is None:
        return (0.0, 1.0, 0.0, 0.0)
    if isinstance(model, Bernoulli):
        return (0.0, 1.0, model.p, model.p)
    return (model.p_gb, model.p_bg, model.loss_good, model.loss_bad)
