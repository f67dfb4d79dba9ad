"""Secondary control (section III-A): average consensus on the utilization level, DC power
flow for the phase-angle references, and the dq voltage references of eq (7)."""

from mgsim.secondary.consensus import (
    ConsensusResult,
    WeightRule,
    average_consensus,
    consensus_weights,
)
from mgsim.secondary.controller import (
    SecondaryController,
    SecondaryUpdate,
    slack_index,
    update_times,
)
from mgsim.secondary.power_flow import (
    LineModel,
    branch_susceptance,
    dc_line_flows,
    dc_power_flow,
    voltage_references,
)

__all__ = [
    "ConsensusResult",
    "LineModel",
    "SecondaryController",
    "SecondaryUpdate",
    "WeightRule",
    "average_consensus",
    "branch_susceptance",
    "consensus_weights",
    "dc_line_flows",
    "dc_power_flow",
    "slack_index",
    "update_times",
    "voltage_references",
]
