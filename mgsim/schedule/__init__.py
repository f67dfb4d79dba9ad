"""The run's schedule: events compiled to the sample grid, breakpoints and segments."""

from mgsim.schedule.compile import Change, LoadChange, compile_event, compiles, sample_index
from mgsim.schedule.network import DgSwitch, FaultSwitch, LineSwitch, LinkSwitch, NetworkState
from mgsim.schedule.schedule import Schedule, Segment, StateReset, build_schedule

__all__ = [
    "Change",
    "DgSwitch",
    "FaultSwitch",
    "LineSwitch",
    "LinkSwitch",
    "LoadChange",
    "NetworkState",
    "Schedule",
    "Segment",
    "StateReset",
    "build_schedule",
    "compile_event",
    "compiles",
    "sample_index",
]
