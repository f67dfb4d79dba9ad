"""The scenario format: strict, immutable pydantic models and a loader with located errors."""

from mgsim.scenario.loader import InputError, Problem, load_scenario
from mgsim.scenario.scenario import SCHEMA_VERSION, Scenario

__all__ = ["SCHEMA_VERSION", "InputError", "Problem", "Scenario", "load_scenario"]
