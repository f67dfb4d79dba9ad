"""Scenario models of the controllers: primary (tagged by ``kind``) and secondary."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from mgsim.scenario.base import Identifier, StrictModel, Time
from mgsim.scenario.impairments import LossModel, SecondaryLink


class ConsensusFBL(StrictModel):
    """The proposed controller, eqs (12)-(17): feedback linearization plus a consensus term.

    The three points the paper leaves open (docs/conventions.md section 4) are explicit options
    here.
    """

    kind: Literal["consensus_fbl"]
    K_v: Annotated[
        float,
        Field(
            gt=0,
            le=1e7,
            description="Voltage-loop gain K_vd = K_vq [1/s] (Table I: 250).",
        ),
    ] = 250.0
    K_i: Annotated[
        float,
        Field(
            gt=0,
            le=1e7,
            description="Current-loop gain K_id = K_iq [1/s] (Table I: 25).",
        ),
    ] = 25.0
    a_ij: Annotated[
        float,
        Field(
            ge=0,
            le=1e6,
            description="Consensus weight a_ij on every communication link that does not set "
            "its own [1/s, before a_ij_scale]. 0 removes the consensus term.",
        ),
    ] = 0.7
    consensus_sign: Annotated[
        Literal["plus", "minus"],
        Field(
            description="Sign of the consensus sum in eq (14). 'minus' (default) is the usual "
            "consensus law: each voltage error is pulled toward its neighbours', which is what "
            "the paper says the term does and is stable for every a_ij >= 0. 'plus' is the "
            "paper as printed: it pushes the errors apart and makes the sampled closed loop "
            "unstable once the Laplacian's largest eigenvalue nears K_v (docs/controllers.md)."
        ),
    ] = "minus"
    di_ref_dt: Annotated[
        Literal["analytic", "backward_difference", "two_sample_difference", "omit"],
        Field(
            description="How the sampled controller obtains d i_a*/dt in eq (17): 'analytic' "
            "(default, the paper's law as written) differentiates eq (14) along the model "
            "(1)-(6); it is stable in every shipped scenario but blind to steps of the "
            "reference and of measured load currents, which the slow current loop "
            "(K_i = 25/s) then tracks slowly. 'backward_difference' uses "
            "(i*_k - i*_(k-1))/T_s: it tracks such steps within one sample, but at "
            "T_s = 1e-4 s it destabilizes networks with short lines (six_dg: a "
            "Nyquist-frequency mode, |lambda| = 1.12). 'two_sample_difference' (NOT from the "
            "paper) uses (i*_k - i*_(k-2))/(2 T_s) and stores the last two i*: it also tracks "
            "steps (half in each of the two samples after one), and its zero at the Nyquist "
            "frequency removes the high-gain path that destabilizes backward_difference on "
            "stiff networks. 'omit' drops the term (docs/controllers.md)."
        ),
    ] = "analytic"
    a_ij_scale: Annotated[
        Literal["absolute", "relative_to_K_v"],
        Field(
            description="How a_ij enters eq (14): 'relative_to_K_v' (default) multiplies it by "
            "K_v, so a_ij is a fraction of the voltage gain and Table III's a_ij = 0.3-1.0 "
            "are comparable to the local feedback; 'absolute' uses it as printed [1/s], "
            "where a_ij <= 1 against K_v = 250 changes the response by under 1 %."
        ),
    ] = "relative_to_K_v"


class PIGains(StrictModel):
    """Proportional and integral gains of one PI loop."""

    kp: Annotated[float, Field(ge=0, le=1e7, description="Proportional gain [see gain_units].")]
    ki: Annotated[float, Field(ge=0, le=1e9, description="Integral gain [see gain_units, /s].")]


class PIControl(StrictModel):
    """The conventional cascaded PI baseline (Table II gains).

    The voltage PI acts on the bus-voltage error and gives the filter-current reference; the
    current PI acts on the filter-current error and gives the inverter voltage.
    """

    kind: Literal["pi"]
    voltage: Annotated[
        PIGains,
        Field(description="Voltage-loop PI: error [V or pu] -> current reference [A or pu]."),
    ] = PIGains(kp=0.5, ki=10.0)
    current: Annotated[
        PIGains,
        Field(description="Current-loop PI: error [A or pu] -> inverter voltage [V or pu]."),
    ] = PIGains(kp=1.0, ki=25.0)
    gain_units: Annotated[
        Literal["pu", "si"],
        Field(
            description="Units of the gains: 'pu' (errors and outputs in per unit of the "
            "scenario base) or 'si' (A/V for the voltage loop, V/A for the current loop)."
        ),
    ] = "pu"
    feedforward: Annotated[
        float,
        Field(
            ge=0,
            le=1,
            description="Factor on the feed-forward of the measured line-plus-load current into "
            "the current reference, and of the bus voltage into the inverter voltage (0: none).",
        ),
    ] = 1.0
    decoupling: Annotated[
        bool,
        Field(description="Cancel the dq cross-coupling terms (omega_n C_f v_o, omega_n L_f i_a)."),
    ] = True


PrimaryControl = Annotated[ConsensusFBL | PIControl, Field(discriminator="kind")]
"""The primary controller, chosen by ``kind``."""


class ControllerGroup(StrictModel):
    """A named group of DGs that run their own primary controller instead of ``controller``.

    The consensus term of ``consensus_fbl`` only couples DGs that run it: a communication
    link with a DG of another kind carries no primary-consensus weight.
    """

    name: Annotated[Identifier, Field(description="Group name (used in state names).")]
    dgs: Annotated[
        tuple[Identifier, ...],
        Field(strict=False, min_length=1, description="DG ids of the group."),
    ]
    controller: Annotated[PrimaryControl, Field(description="The group's primary controller.")]


class ConsensusSettings(StrictModel):
    """Average consensus of the secondary control (utilization level, section III-A)."""

    weights: Annotated[
        Literal["metropolis", "max_degree"],
        Field(
            description="Rule for the consensus weights: 'metropolis' "
            "(1/(1+max(d_i,d_j))) or 'max_degree' (1/(1+max degree))."
        ),
    ] = "metropolis"
    tolerance: Annotated[
        float,
        Field(
            gt=0,
            lt=1,
            description="Stop when every agent's estimates change by less than this [pu].",
        ),
    ] = 1e-10
    max_iterations: Annotated[
        int, Field(ge=1, le=10_000_000, description="Iteration limit of the consensus.")
    ] = 100_000
    step: Annotated[
        float,
        Field(
            gt=0,
            le=1,
            description="Step size of the consensus: the update is x_i += step * sum_j w_ij "
            "(x_j - x_i), i.e. W is replaced by I - step (I - W). Below 1 it converges more "
            "slowly and tolerates longer delays.",
        ),
    ] = 1.0
    iteration_period: Annotated[
        Time | None,
        Field(
            gt=0,
            le=10,
            description="Time between consensus iterations [s]. When set, the consensus runs "
            "explicitly in time: an update at t iterates until t + secondary.delay and the "
            "references apply with whatever the iterations reached (floor(delay / period) "
            "iterations). When omitted, it is iterated to convergence at once (the paper's "
            "idealization).",
        ),
    ] = None
    delay: Annotated[
        Time,
        Field(
            ge=0,
            le=60,
            description="Transport delay of every link's consensus messages [s] (with "
            "iteration_period): an iteration uses the newest message that has arrived.",
        ),
    ] = 0.0
    loss: Annotated[
        LossModel | None,
        Field(
            description="Packet loss of every link's consensus messages (with "
            "iteration_period); draws from communication.seed."
        ),
    ] = None
    on_loss: Annotated[
        Literal["hold", "drop"],
        Field(
            description="What a receiver does when a message is lost: 'hold' the last one "
            "received, or 'drop' the neighbour's term for that iteration.",
        ),
    ] = "hold"
    edges: Annotated[
        tuple[SecondaryLink, ...],
        Field(strict=False, description="Per-link delay and loss that replace the defaults."),
    ] = ()


class PowerFlow(StrictModel):
    """Power flow that turns generation references into bus phase-angle references."""

    kind: Annotated[
        Literal["dc", "ac"],
        Field(
            description="'dc' power flow (the paper's: sin d = d, lossless lines) or 'ac': the "
            "angles that give every DG but the slack exactly its reference with the lines' "
            "resistance and the sines (Newton from the DC angles; every bus holds its V*)."
        ),
    ] = "dc"
    line_model: Annotated[
        Literal["reactance_only", "susceptance"],
        Field(
            description="Branch weight of the DC power flow: 'reactance_only' b = 1/x, or "
            "'susceptance' b = x/(r^2 + x^2)."
        ),
    ] = "susceptance"


class OnEvents(StrictModel):
    """Run the secondary control once at every load change."""

    policy: Literal["on_events"]


class Periodic(StrictModel):
    """Run the secondary control every ``period`` seconds."""

    policy: Literal["periodic"]
    period: Annotated[Time, Field(gt=0, description="Update period [s].")]


UpdatePolicy = Annotated[OnEvents | Periodic, Field(discriminator="policy")]


class SecondaryControl(StrictModel):
    """Secondary control: consensus on a common utilization level, then power flow (eq 7)."""

    consensus: Annotated[ConsensusSettings, Field(description="Average consensus settings.")] = (
        ConsensusSettings()
    )
    power_flow: Annotated[PowerFlow, Field(description="Power flow settings.")] = PowerFlow()
    slack: Annotated[
        Identifier,
        Field(
            description="Slack DG of the power flow: 'auto' (the DG with the largest P_max, "
            "first in file order on a tie) or a DG id."
        ),
    ] = "auto"
    update: Annotated[UpdatePolicy, Field(description="When the secondary control runs.")] = (
        OnEvents(policy="on_events")
    )
    delay: Annotated[
        Time,
        Field(
            ge=0,
            le=10,
            description="Communication and computation delay before new references apply [s].",
        ),
    ] = 0.0
    loss_estimate: Annotated[
        float,
        Field(
            ge=0,
            le=1,
            description="Estimated system losses added to the total demand [pu of s_base].",
        ),
    ] = 0.0
