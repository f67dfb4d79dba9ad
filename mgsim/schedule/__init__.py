"""The run's schedule: events compiled to the sample grid, breakpoints and segments."""

from mgsim.schedule.compile import (
    Change,
    LineSwitch,
    LoadChange,
    compile_event,
    compiles,
    sample_index,
)
from mgsim.schedule.schedule import Schedule, Segment, StateReset, build_schedule

__all__ = [
    "Change",
    "LineSwitch",
    "LoadChange",
    "Schedule",
    "Segment",
    "StateReset",
    "build_schedule",
    "compile_event",
    "compiles",
    "sample_index",
]
